"""Torque saturation at the URDF's effort, in the loop (`[control] limits`), and the reports of a run
against its joints' velocity and effort limits.

Truths: Franka's datasheet limits (12 N m on the Panda's joints 5-7, asserted in test_limits); the
plant's forward dynamics under the clamped law integrated here by scipy, apart from vmscap's loop
and its one-pass fast path; conservation of the total momentum (joint torques are internal); the
thesis's post-impact rates (§4.1.1); and, with limits the run never reaches, the unbounded loop's
own numbers, bit for bit.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from conftest import ROOT, SCENARIOS, assert_one_line_error
from scipy.integrate import solve_ivp

import vmscap
from vmscap.cli import main
from vmscap.config import ControlSpec


def controlled(sc, **changes) -> ControlSpec:
    return replace(sc.spec.control or ControlSpec(), **changes)


@pytest.fixture(scope="module")
def panda_runs(panda):
    """The shipped Panda case (its controller guesses 300 kg of the 460), unbounded and saturated."""
    return {mode: panda.simulate(control=controlled(panda, limits=mode)) for mode in ("ignore", "saturate")}


def test_saturate_never_exceeds_effort_and_keeps_momentum(panda, panda_runs):
    effort = panda.vms.joint_limits().effort
    free, clamped = panda_runs["ignore"].torque, panda_runs["saturate"].torque
    assert np.any(np.abs(free) > effort), "the unbounded law must exceed the Panda's 12 N m for this test to bite"
    assert np.all(np.abs(clamped) <= effort)
    spans = panda_runs["saturate"].saturation
    assert spans["panda_joint6"] and spans["panda_joint7"] and not spans["panda_joint1"]
    traj = panda_runs["saturate"]
    assert traj.t[-1] == 10.0
    for momentum in (traj.linear_momentum, traj.angular_momentum):
        scale = np.linalg.norm(momentum[0])
        assert np.max(np.linalg.norm(momentum - momentum[0], axis=1)) <= 1e-9 * scale


@pytest.mark.parametrize("guess, duration", [(None, 0.3), (300.0, 1.0)], ids=["exact", "guessed"])
def test_saturated_loop_is_the_plant_under_the_clamped_law(panda, guess, duration):
    """While the clamps switch: the plant's forward dynamics under clip(u, -effort, effort),
    integrated by scipy from the same post-impact state. With the exact model the loop's one pass
    gives the commanded accelerations, which a clamp makes wrong; with a guess, u is the other
    model's. (The exact model's saturated hold runs away at t = 4.3 s: the law cancels couplings
    with torques the wrist no longer has.)"""
    spec = controlled(panda, guess_mass=guess)
    runs = {mode: panda.run(control=replace(spec, limits=mode), duration=duration, rtol=1e-12, atol=1e-14)
            for mode in ("ignore", "saturate")}
    run = runs["saturate"]
    plant, loop = run.model, run.loop
    effort = panda.vms.joint_limits().effort
    n = plant.nq
    index = [plant.joint_index(name)[1] for name in loop.actuated]

    def rhs(t, x):
        q, v = x[:n], x[n:]
        tau = np.zeros(plant.nv)
        tau[index] = np.clip(loop.law(t, q, v), -effort, effort)
        return np.concatenate([plant.configuration_rate(q, v), plant.forward_dynamics(q, v, tau)])

    q0, v0 = plant.initial_state(run.impact)
    ref = solve_ivp(rhs, (0.0, duration), np.concatenate([q0, v0]), method="DOP853", t_eval=run.t, rtol=1e-12,
                    atol=1e-14)
    assert ref.success
    assert np.max(np.abs(ref.y[n:].T - run.v)) < 1e-8
    assert np.max(np.abs(ref.y[n:].T - runs["ignore"].v)) > 1e-3  # the clamps change the motion


def planar_urdf(tmp_path, effort=None, velocity=None, lower=None):
    """The shipped planar VMS with other effort, velocity and lower position limits on every joint."""
    text = (ROOT / "models" / "vms_planar.urdf").read_text()
    if lower is not None:
        text = text.replace('lower="-1e6"', f'lower="{lower!r}"')
    if effort is not None:
        text = text.replace('effort="1e9"', f'effort="{effort!r}"')
    if velocity is not None:
        text = text.replace('velocity="1e6"', f'velocity="{velocity!r}"')
    path = tmp_path / "vms_limited.urdf"
    path.write_text(text)
    return path


@pytest.mark.parametrize("capture, guess", [("weld", None), ("pinv", 2000.0), ("weld", 2000.0)],
                         ids=["exact", "paired", "other-model"])
def test_loose_limits_change_nothing_in_the_plane(tmp_path, write_scenario, capture, guess):
    """1e8 N m on every joint, never reached: the saturating loop is the unbounded one, bit for bit
    (the exact model's one-pass loop, pinv's shared pass, and the plant under another model)."""
    sc = vmscap.Scenario.load(write_scenario(vms=planar_urdf(tmp_path, effort=1e8), capture=capture))
    assert list(sc.vms.joint_limits().effort) == [1e8, 1e8]
    spec = ControlSpec(actuated=("theta0", "q1", "q2"), guess_mass=guess)
    runs = [sc.simulate(control=replace(spec, limits=mode), duration=4.0) for mode in ("ignore", "saturate")]
    assert np.array_equal(runs[0].q, runs[1].q) and np.array_equal(runs[0].v, runs[1].v)
    assert np.array_equal(runs[0].torque, runs[1].torque)
    assert runs[1].saturation == {"theta0": [], "q1": [], "q2": []}


def test_loose_limits_change_nothing_in_space(ur5):
    """The UR5's 150 / 28 N m, above what holding its satellite takes (12.4 N m at most)."""
    assert np.all(np.isfinite(ur5.vms.joint_limits().effort))
    runs = [ur5.simulate(control=controlled(ur5, limits=mode), duration=3.0) for mode in ("ignore", "saturate")]
    assert np.array_equal(runs[0].q, runs[1].q) and np.array_equal(runs[0].v, runs[1].v)
    assert np.array_equal(runs[0].torque, runs[1].torque)


def test_warn_names_the_rate_and_the_position_beyond_their_limits(tmp_path, write_scenario, capsys):
    """0.1 rad/s and a lower limit of -0.05 rad on every joint: after the thesis's pinv impact q1 and
    q2 turn at 0.157864 rad/s (§4.1.1), which the hold then slows: the peak rate is the impact's, at
    t = 0; the exact hold's error obeys (4.31) with K_p = 1, xi = 1, e(t) = e-dot0 t exp(-t), so q1
    reaches -0.157864 / e = -0.0580748 rad at t = 1 s."""
    path = write_scenario(vms=planar_urdf(tmp_path, velocity=0.1, lower=-0.05), capture="pinv",
                          extra='[control]\nactuated = ["theta0", "q1", "q2"]\nlimits = "warn"\n')
    code = main(["simulate", str(path), "--duration", "2", "--json"])
    out, err = capsys.readouterr()
    assert code == 0
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vmscap: warning: joint limits exceeded: q1 position in [-0.05807")
    assert "beyond [-0.05, inf] (position limits)" in lines[0] and "q1 rate 0.1579 > 0.1 (velocity limit) at t = 0 s" in lines[0]
    result = json.loads(out)
    assert result["control"]["limits"] == "warn" and "saturation" not in result
    peak = result["velocity_limits"]["q1"]
    assert abs(peak["peak"] - 0.157864) < 5e-7 and peak["time"] == 0.0 and peak["limit"] == 0.1 and peak["exceeded"]
    span = result["position_limits"]["q1"]
    assert abs(span["min"] + 0.157864 / np.e) < 2e-7 and span["max"] == 0.0 and span["lower"] == -0.05
    assert span["exceeded"] and not result["position_limits"]["q2"]["exceeded"]


def test_cli_saturate_reports_intervals(capsys):
    code = main(["simulate", str(SCENARIOS / "panda_capture.toml"), "--limits", "saturate", "--duration", "1", "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    result = json.loads(out)
    assert result["control"]["limits"] == "saturate"
    assert all(result["effort_limits"][f"panda_joint{j}"]["peak"] <= 12.0 for j in (5, 6, 7))
    assert result["saturation"]["panda_joint6"] and result["saturation"]["panda_joint6"][0][0] == 0.0
    assert result["velocity_limits"]["panda_joint1"]["limit"] == 2.175


def test_a_bad_limits_value_is_one_line(write_scenario, capsys):
    path = write_scenario(extra='[control]\nlimits = "clamp"\n')
    code = main(["simulate", str(path)])
    assert_one_line_error(code, *capsys.readouterr(), [str(path), "control.limits = 'clamp'", "'saturate'"])
    code = main(["simulate", "--limits", "clamp"])
    assert_one_line_error(code, *capsys.readouterr(), ["--limits", "clamp"])
