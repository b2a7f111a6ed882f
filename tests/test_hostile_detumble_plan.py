"""Hostile inputs to `vmscap detumble` and `vmscap plan` (and `Scenario.detumble`, `plan_capture`):
each case found to break (a traceback, a hang, a wrong exit code, a message naming the wrong key)
and fixed, kept as a cheap regression: refusals come before any integration, so each is
milliseconds."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SCENARIOS

from vmscap import Scenario
from vmscap.cli import main
from vmscap.errors import UserError
from vmscap.rk import dop853, dop853_rows

VYAS = SCENARIOS / "vyas_detumble.toml"
SPACE = SCENARIOS / "space_robot_capture.toml"


def test_an_integration_over_a_span_of_round_off_returns_its_start():
    """2.2 -> 2.2000000000000006 (two sums of the same instant, the plan's search asks it): no step
    fits in the span; it was a StepFailure, an internal error of `vmscap plan --window 1,3`. The
    exact solution of x' = -x moves x by 6e-16 relative: the start state is it to round-off."""
    times = np.array([2.2, 2.2000000000000006])
    x = dop853(lambda t, x: -x, np.ones(2), times, 1e-12, 1e-14)
    assert np.allclose(x[-1], np.exp(-(times[1] - times[0])), rtol=1e-15, atol=0)
    rows = dop853_rows(lambda t, x: -x, np.ones((3, 2)), times, 1e-12, 1e-14)
    assert rows.shape == (2, 3, 2) and np.allclose(rows[-1], np.exp(-(times[1] - times[0])), rtol=1e-15, atol=0)


# --- detumble ------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def vyas():
    return Scenario.load(VYAS)


def _cli(capsys, *args) -> tuple[int, str]:
    code = main([str(a) for a in args])
    err = capsys.readouterr().err.strip()
    assert "internal error" not in err and len(err.splitlines()) <= 1, err
    return code, err


@pytest.mark.parametrize("limit, words", [
    ("1e-300", "the limits are too small"),  # the default horizon was 1e300 s: a loop without end
    ("1e-6", "longer than the longest run"),  # 1.2e6 s, 1e8 control steps: hours
])
def test_a_tiny_joint_torque_limit_is_refused_before_the_run(capsys, limit, words):
    code, err = _cli(capsys, "detumble", VYAS, "--actuation", "none", "--joint-torque-limit", limit)
    assert code == 2 and words in err and "joint-momentum estimate" in err


@pytest.mark.parametrize("options, words", [
    ({"horizon": 1e300}, "longer than the longest run"),  # ran for ever when the law never settled
    ({"control_step": 1e300}, "longer than the default horizon"),  # one step of 1e300 s: for ever
    ({"control_step": 1e-300}, "a longer control step"),
    ({"control_step": 100.0, "horizon": 1.0}, "longer than the horizon"),
    ({"joint_torque_limit": True}, "expected a number > 0"),  # was a limit of 1 N m
])
def test_run_lengths_beyond_the_caps_are_refused(vyas, options, words):
    with pytest.raises(UserError, match=words):
        vyas.detumble("qp", actuation="none", **options)


@pytest.mark.parametrize("options, key", [
    ({"kp": float("nan")}, "kp"), ({"kp": -1.0}, "kp"), ({"kp": "x"}, "kp"),  # NaN, -1: hung; "x": ValueError
    ({"damping_ratio": -1.0}, "damping_ratio"), ({"damping_ratio": float("nan")}, "damping_ratio"),
    ({"kp": [1.0, 2.0]}, "kp"),  # two gains for three joints: numpy's broadcast error
])
def test_the_hold_laws_gains_are_checked(vyas, options, key):
    with pytest.raises(UserError, match=key):
        vyas.detumble("hold", actuation="none", **options)
