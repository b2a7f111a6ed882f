"""The optimal law bringing the space robot to rest with reaction wheels, held against what the solver
does not compute.

- A wheel is a symmetric rotor on the base's axis: its axial angular momentum h_w = J (omega_b . a +
  rotor rate) changes by its motor torque alone, from zero at the capture (the rotors start still in
  inertial space), so |h_w,i(T)| <= tau_w T. At rest (arm and base rotation stopped) the wheels hold the
  stack's whole angular momentum about its centre of mass, in base axes h_w(T) = R_b(T)^T h_G: hence
  T >= ||h_w(T)||_inf / tau_w for a plan ending at that attitude, and T >= |h_G| / (sqrt(3) tau_w) for any
  (the best attitude spreads h_G evenly over the three axes). A plan within 1 % of the first bound is the
  minimum for the attitude it ends at: its busiest wheel saturated throughout.
- The qp law's time to rest is a feasible control's: the minimum is no longer (the search is seeded with it).
- Body + wheels conserve angular momentum (no external moment) to 1e-9 in the re-simulation, the plan
  and its re-simulation agree to 1e-4 of the state's scale, every torque inside its box.

The case: the shipped space robot with wheels of 20 N m and joints of +-20 N m (the shipped +-5 N m
and 2 N m wheels take minutes to plan: scripts/bench_detumble.py has that row).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from conftest import SCENARIOS

import vmscap
from vmscap.config.actuation import ActuationSpec
from vmscap.detumble.stack import Stack

WHEEL_TORQUE, JOINT_TORQUE, TOLERANCE = 20.0, 20.0, 1e-3


@pytest.fixture(scope="module")
def runs():
    sc = vmscap.Scenario.load(SCENARIOS / "space_robot_wheels.toml")
    spec = ActuationSpec("wheels", wheel_torque=(WHEEL_TORQUE,) * 3, wheel_capacity=(60.0,) * 3, wheel_inertia=0.05)
    sc = dataclasses.replace(sc, spec=dataclasses.replace(sc.spec, actuation=spec))
    runs = {law: sc.detumble(law, joint_torque_limit=JOINT_TORQUE) for law in ("qp", "optimal")}
    return runs, Stack(sc.captured("weld"), sc.vms, spec)


def test_optimal_with_wheels_rests_faster_than_qp_at_the_wheels_bound(runs):
    (runs, stack) = runs
    opt, qp = runs["optimal"], runs["qp"]
    assert opt.target == "rest"
    assert opt.time_to_rest is not None and qp.time_to_rest is not None
    assert opt.time_to_rest <= qp.time_to_rest
    # the end: every target rate (the arm's, the base's rotation) within tolerance, the wheels holding h
    assert np.abs(opt.v[-1, opt.target_v]).max() <= 1.01 * TOLERANCE
    T = float(opt.plan_horizon)
    h_w = np.abs(opt.wheel_momentum[int(np.argmin(np.abs(opt.t - T)))])
    bound = float(h_w.max()) / WHEEL_TORQUE
    assert bound <= T * (1 + 1e-6)  # no torque outside the box moved a wheel
    assert T <= 1.01 * bound  # the busiest wheel saturated: the minimum for this end attitude
    # about the centre of mass (Pinocchio's centroidal momentum of the stack's tree, wheels included)
    model = stack.pinocchio_model
    h_G = np.linalg.norm(pin.computeCentroidalMomentum(model, model.createData(), opt.q[0], opt.v[0]).angular)
    assert h_G > 10.0 and T >= h_G / (np.sqrt(3) * WHEEL_TORQUE)
    # and the result reports that attitude-free bound, for either law
    for result in (opt, qp):
        assert result.bound == pytest.approx(h_G / (np.sqrt(3) * WHEEL_TORQUE), rel=1e-9)
        assert result.time_to_rest >= result.bound


def test_optimal_with_wheels_conserves_momentum_and_keeps_its_plan(runs):
    opt = runs[0]["optimal"]
    h = opt.angular_momentum  # body + wheels, about the world origin
    assert np.abs(h - h[0]).max() <= 1e-9 * np.linalg.norm(h[0])
    assert opt.resimulation_gap is not None and opt.resimulation_gap <= 1e-4
    assert np.all(np.abs(opt.u[:, opt.arm_v]) <= JOINT_TORQUE * (1 + 1e-9))
    assert np.all(np.abs(opt.u[:, -3:]) <= WHEEL_TORQUE * (1 + 1e-9))
    assert np.all(np.abs(opt.wheel_momentum) <= 60.0 * 1.01)
