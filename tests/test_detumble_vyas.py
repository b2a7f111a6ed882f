"""Vyas et al. 2022's detumbling problem from their own post-capture state (`vyas_post_capture.toml`).

Independent truth: their published solution (asr-trajopt-trajstab, `asr_paper_system/detumbleTraj.pkl`):
its first node is the state written here (their axes, mapped into vmscap's plane as
`models/vyas_planar.urdf` says), and it is a control, within the same limits, that ends with every rate
within 1e-3 after 4.095 s. So the minimum time to bring every rate within 1e-3 can be no longer than
theirs (up to the 0.1 N m s joint damping their model has and vmscap's does not, a few per cent of the
0.5 N m the joints may apply).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SCENARIOS

import vmscap

#: Their node 0: base angular and linear velocity, joint rates, in their (x, y, z); their time to rest.
THEIR_OMEGA, THEIR_V = np.array([0.0, 0.0042, 0.0]), np.array([-0.0124, 0.0, -0.0052])
THEIR_RATES = np.array([0.0635, -0.1353, 0.1669])
THEIR_TIME = 100 * 0.04095046720067808


def _to_plane(a):
    """Their (x, y, z) is (x, z, -y) here."""
    return np.array([a[0], a[2], -a[1]])


@pytest.fixture(scope="module")
def scenario():
    return vmscap.Scenario.load(SCENARIOS / "vyas_post_capture.toml")


def test_the_capture_leaves_the_stack_in_their_state(scenario):
    hit = scenario.impact("weld")
    assert np.max(np.abs(hit.impulse)) < 1e-12  # the target already moves with the end-effector
    theirs = np.concatenate([_to_plane(THEIR_V)[:2], [_to_plane(THEIR_OMEGA)[2]], -THEIR_RATES])
    np.testing.assert_allclose(hit.vms_velocity, theirs, rtol=0, atol=1e-12)


def test_the_minimum_time_is_no_longer_than_their_solution(scenario):
    result = scenario.detumble("optimal", tolerance=1e-3)
    d = result.to_dict()
    assert d["time_to_rest"] <= THEIR_TIME
    assert max(abs(r) for r in d["final_joint_rates"].values()) <= 1e-3
    assert d["resimulation_gap"] <= 1e-4
    assert all(abs(t) <= 0.5 * (1 + 1e-9) for t in d["peak_joint_torque"].values())


@pytest.mark.parametrize("guess", [25.0, 100.0])
def test_an_optimal_plan_for_a_wrong_satellite_mass_still_brings_the_plant_to_rest(vyas, guess):
    """The plan is made for half or twice the true 50 kg (vyas_detumble.toml, free-floating); the plant,
    with the true mass, ends the plan's horizon short of rest and the qp law finishes: the joints come
    within tolerance, the plant's momentum is conserved (the model's error is no external force), the
    torques stay within 0.5 N m. With the true mass the plan alone reaches it."""
    exact = vyas.detumble("optimal", actuation="none")
    assert exact.time_to_rest <= exact.plan_horizon + 1e-9
    result = vyas.detumble("optimal", actuation="none", guess_mass=guess)
    assert result.time_to_rest is not None and result.plan_horizon is not None
    assert np.abs(result.v[-1, result.target_v]).max() <= 1e-3
    h = result.angular_momentum
    assert np.abs(h - h[0]).max() <= 1e-9 * np.linalg.norm(h[0])
    assert result.peak_joint_torque.max() <= 0.5 * (1 + 1e-9)


def test_the_optimal_plan_is_made_for_the_guessed_mass(vyas, monkeypatch):
    import vmscap.detumble.optimal as optimal

    seen = {}

    class Stop(Exception):
        pass

    def fake(model, q0, v0, lower, upper, **kw):
        seen.update(kw)
        raise Stop

    monkeypatch.setattr(optimal, "plan_min_time", fake)
    with pytest.raises(Stop):
        vyas.detumble("optimal", actuation="none", guess_mass=80.0)
    assert seen["grasp_inertia"].mass == pytest.approx(80.0)


def test_an_optimal_plan_the_wheels_cannot_hold_is_refused(vyas, monkeypatch):
    """The optimal law boxes the wheels' torques, not their momentum: a re-simulated plan whose wheel
    momentum passes base.wheel_capacity is no plan (exit 3), never a silent one. Here the wheel is made
    to report twice its capacity; with its own momentum the same plan stands."""
    import dataclasses

    from vmscap.config.actuation import ActuationSpec
    from vmscap.detumble.stack import Stack
    from vmscap.errors import NotConverged

    wheels = ActuationSpec(kind="wheels", wheel_torque=(2.5,), wheel_capacity=(0.3,), wheel_inertia=0.05)
    sc = dataclasses.replace(vyas, spec=dataclasses.replace(vyas.spec, actuation=wheels))
    result = sc.detumble("optimal")
    assert np.abs(result.wheel_momentum).max() <= 0.3
    monkeypatch.setattr(Stack, "wheel_momentum", lambda self, q, v: np.array([0.6]))
    with pytest.raises(NotConverged, match="wheel_capacity"):
        sc.detumble("optimal")
