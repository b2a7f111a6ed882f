"""Fits run together (`vmscap.identify.together`, `rk.dop853_rows`): a batch gives each case the
numbers its own run gives, whatever it is batched with."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vmscap import sweep
from vmscap.identify import together
from vmscap.rk import dop853, dop853_rows
from vmscap.workers import Pool

RANDOM = sweep.load_sweep(sweep.Path(__file__).resolve().parents[1] / "models" / "sweeps" / "random_captures.toml")


def _oscillators(t, x):
    """x = (position, velocity) of damped oscillators whose frequency is each row's third column."""
    w = x[..., 2]
    return np.stack([x[..., 1], -w**2 * x[..., 0] - 0.1 * x[..., 1], np.zeros_like(w)], axis=-1)


def test_rows_with_their_own_steps_are_each_rows_own_integration():
    """Rows of very different speeds (1 to 50 rad/s) in one batch: each row equals its integration
    alone (the plain loop, one state: <= 1e-12) and the exact damped oscillation (<= 1e-8), at every
    output time."""
    w = np.array([1.0, 7.0, 50.0, 3.0])
    x0 = np.column_stack([np.ones(4), np.zeros(4), w])
    times = np.linspace(0.0, 5.0, 201)
    batch = dop853_rows(_oscillators, x0, times, 1e-10, 1e-12)
    for i in range(4):
        alone = dop853(lambda t, x: _oscillators(t, x), x0[i], times, 1e-10, 1e-12)
        assert np.abs(batch[:, i] - alone).max() <= 1e-12 * max(1.0, np.abs(alone).max())
        wd = math.sqrt(w[i] ** 2 - 0.05**2)
        exact = np.exp(-0.05 * times) * (np.cos(wd * times) + 0.05 / wd * np.sin(wd * times))
        assert np.abs(batch[:, i, 0] - exact).max() <= 1e-8


def _rows(items, **kw):
    return sorted(sweep.run_cases_together(str(RANDOM.scenario), items, RANDOM.method, RANDOM.noise, RANDOM.fit, **kw),
                  key=lambda r: r["case"])


ESTIMATES = ("mass_estimate", "mass_std", "x_O_dot_estimate", "y_O_dot_estimate")


@pytest.fixture(scope="module")
def alone():
    """The shipped random sweep's first cases (weld and hinge), each identified alone."""
    items = [(i, RANDOM.case(i)) for i in (0, 1, 2, 3, 4, 6)]
    return items, [sweep.run_case(str(RANDOM.scenario), i, c, RANDOM.method, RANDOM.noise, RANDOM.fit)
                   for i, c in items]


def test_fits_run_together_equal_each_fit_alone_and_share_batches(alone, monkeypatch):
    """Six cases' fits in threads, their simulations in shared batches: every estimate and standard
    deviation as the fit alone gives it, <= 1e-10 relative; fewer batches than simulations."""
    items, single = alone
    asked, batches = [], []
    real_ask, real_run = together.Gathering.ask, together.Gathering._run
    monkeypatch.setattr(together.Gathering, "ask", lambda self, *a: (asked.append(1), real_ask(self, *a))[1])
    monkeypatch.setattr(together.Gathering, "_run", lambda self, m, rs: (batches.append(len(rs)), real_run(self, m, rs))[1])
    rows = _rows(items)
    assert len(asked) > len(batches) and max(batches) == 3  # the weld cases in one batch, the hinge ones in another
    for got, ref in zip(rows, single):
        _same(got, ref)


def test_a_batch_that_outruns_its_cap_splits_and_changes_nothing(alone, monkeypatch):
    """With a cap no batch meets, every request falls back to its case alone: the same numbers."""
    items, single = alone
    monkeypatch.setattr(together, "BATCH_EVALUATIONS", 30)
    rows = _rows(items[:3])
    for got, ref in zip(rows, single[:3]):
        _same(got, ref)


def _parts(n):
    yield from range(n)


def _same(got, ref):
    """The same estimates: the mass <= 1e-10 relative, velocities <= 1e-10 m/s; the mass's standard
    deviation <= 1e-9 relative: it comes from the sensitivities at the solution, whose last bits
    differ between a batch's matrix products and one case's and grow along 10 s of a hinge's
    closed loop (measured: 1.8e-10 on case 6), where the estimate's own round-off does not."""
    assert got["status"] == ref["status"] == "ok", (got["status"], ref["status"])
    for key in ESTIMATES:
        if ref[key] is None:  # not observable: no number either way
            assert got[key] is None, (got["case"], key)
        else:
            scale = abs(ref[key]) if key.startswith("mass") else 1.0
            tolerance = 1e-9 if key.endswith("_std") else 1e-10
            assert abs(got[key] - ref[key]) <= tolerance * scale, (got["case"], key)


def test_a_pool_task_that_yields_reports_each_part_then_its_end():
    with Pool(1) as pool:
        seen = list(pool.run([("a", _parts, (3,))]))
    assert seen == [("a", None, 0), ("a", None, 1), ("a", None, 2), ("a", True, None)]


def test_a_chunk_run_twice_writes_the_same_numbers_to_the_bit(alone):
    """The batches list their rows in the tasks' order, whichever thread asks first: the same rows."""
    items = alone[0][:4]
    first, second = _rows(items), _rows(items)
    differ = [(a["case"], k, a[k], b[k]) for a, b in zip(first, second) for k in a if k != "wall_s" and a[k] != b[k]]
    assert not differ
