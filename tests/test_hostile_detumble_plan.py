"""Hostile inputs to `vmscap detumble` and `vmscap plan` (and `Scenario.detumble`, `plan_capture`):
each case found to break (a traceback, a hang, a wrong exit code, a message naming the wrong key)
and fixed, kept as a cheap regression: refusals come before any integration, so each is
milliseconds."""

from __future__ import annotations

import numpy as np

from vmscap.rk import dop853, dop853_rows


def test_an_integration_over_a_span_of_round_off_returns_its_start():
    """2.2 -> 2.2000000000000006 (two sums of the same instant, the plan's search asks it): no step
    fits in the span; it was a StepFailure, an internal error of `vmscap plan --window 1,3`. The
    exact solution of x' = -x moves x by 6e-16 relative: the start state is it to round-off."""
    times = np.array([2.2, 2.2000000000000006])
    x = dop853(lambda t, x: -x, np.ones(2), times, 1e-12, 1e-14)
    assert np.allclose(x[-1], np.exp(-(times[1] - times[0])), rtol=1e-15, atol=0)
    rows = dop853_rows(lambda t, x: -x, np.ones((3, 2)), times, 1e-12, 1e-14)
    assert rows.shape == (2, 3, 2) and np.allclose(rows[-1], np.exp(-(times[1] - times[0])), rtol=1e-15, atol=0)
