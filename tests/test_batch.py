"""The fast paths: the DOP853 loop, the M^-1 form of the computed torque, batched cases.

Each is checked against an independent computation: scipy's DOP853 and a closed-form solution,
the Schur complement (4.25) from CRBA and RNEA, and the same cases simulated one by one.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vmscap.batch import Cases, run_cases
from vmscap.engine import reduced_dynamics
from vmscap.errors import UserError
from vmscap.rk import dop853


def test_dop853_matches_the_closed_form_of_a_damped_oscillator_and_scipy():
    """x'' + 0.4 x' + 4 x = 0 and a nonlinear pendulum: every sample, a batch of two initial states."""
    w, c = 2.0, 0.4
    wd = np.sqrt(w**2 - (c / 2) ** 2)
    t = np.linspace(0.0, 10.0, 501)

    def f(_, X):
        return np.stack([X[..., 1], -c * X[..., 1] - w**2 * X[..., 0]], axis=-1)

    x0 = np.array([[1.0, 0.0], [0.0, 1.0]])
    X = dop853(f, x0, t, 1e-12, 1e-14)
    exact0 = np.exp(-c / 2 * t) * (np.cos(wd * t) + c / 2 / wd * np.sin(wd * t))
    exact1 = np.exp(-c / 2 * t) * np.sin(wd * t) / wd
    assert np.max(np.abs(X[:, 0, 0] - exact0)) < 1e-11
    assert np.max(np.abs(X[:, 1, 0] - exact1)) < 1e-11

    def pendulum(_, x):
        return np.array([x[1], -np.sin(x[0])])

    ours = dop853(pendulum, np.array([2.5, 0.0]), t, 1e-12, 1e-14)
    ref = solve_ivp(pendulum, (0, 10), [2.5, 0.0], method="DOP853", t_eval=t, rtol=1e-13, atol=1e-15).y.T
    assert np.max(np.abs(ours - ref)) < 1e-10


def test_dop853_ends_an_interval_whose_last_step_falls_an_ulp_short():
    """t + (t_end - t) can round below t_end when t < t_end / 2 (a step longer than the half of the
    interval left): the integrator then had an ulp left and failed it as a step too small. These ends
    from 0 did (an optimal plan's first node is one); one state and a batch."""
    from vmscap.rk import dop853_rows

    def f(_, x):
        return np.stack([x[..., 1], -x[..., 0]], axis=-1)

    for t_end in (0.04805062059431151, 0.052381889687418186, 0.04658881579079829):
        t = np.linspace(0.0, t_end, 5)
        x = dop853(f, np.array([1.0, 0.0]), t, 1e-11, 1e-13)
        assert np.max(np.abs(x[:, 0] - np.cos(t))) < 1e-12
        rows = dop853_rows(f, np.array([[1.0, 0.0], [0.0, 1.0]]), t, 1e-11, 1e-13)
        assert np.max(np.abs(rows[:, 0, 0] - np.cos(t))) < 1e-12


@pytest.mark.parametrize("capture", ["weld", "hinge", "pinv"])
def test_actuated_inverse_dynamics_is_the_schur_complement(sim1, capture):
    """u = M~ q_r-ddot + C~ (4.24)-(4.25) from CRBA/RNEA = the M^-1 form, any order of the actuated set."""
    dyn = sim1.captured(capture)
    rng = np.random.default_rng(3)
    for actuated in [(2, 3, 4), (4, 3), (3, 4, 2), (0, 4)]:
        q = np.concatenate([sim1.p0, [0.2]])[: dyn.nv] + 0.05 * rng.normal(size=dyn.nv)
        v = 0.1 * rng.normal(size=dyn.nv)
        qdd = rng.normal(size=len(actuated))
        M, C = dyn.mass_matrix(q), dyn.bias(q, v)
        Mr, Cr = reduced_dynamics(M, C, list(actuated))
        expected = Mr @ qdd + Cr
        got = dyn.actuated_inverse_dynamics(q, v, actuated, qdd)
        assert np.allclose(got, expected, rtol=1e-10, atol=1e-9 * np.abs(expected).max())
        if capture != "pinv":  # the batched form, three states at once
            Q, V, QDD = np.tile(q, (3, 1)), np.tile(v, (3, 1)), np.tile(qdd, (3, 1))
            many = dyn.tree.actuated_inverse_dynamics_many(Q, V, actuated, QDD)
            assert np.allclose(many, expected, rtol=1e-10, atol=1e-9 * np.abs(expected).max())
            T = rng.normal(size=(3, dyn.nv))
            acc = dyn.tree.forward_dynamics_many(Q, V, T)
            assert np.allclose(acc, [np.linalg.solve(M, tau - C) for tau in T], rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("capture", ["weld", "hinge"])
def test_batched_cases_equal_the_cases_run_one_by_one(sim1, capture):
    """Other velocities, masses and guessed masses in one batch: each case = its own run (<= 1e-10)."""
    sc = sim1.with_simulation(rtol=1e-12, atol=1e-14, duration=10.0)
    from vmscap.config import parse_control  # the thesis's controller, theta0, q1, q2 actuated

    control = parse_control({"actuated": ["theta0", "q1", "q2"], "kp": 1.0, "damping_ratio": 1.0}, sc.spec.path)
    rng = np.random.default_rng(0)
    velocity = sc.psidot0 + 0.3 * rng.normal(size=(5, 3))
    mass = np.array([3000.0, 3000.0, 2500.0, 3000.0, 4500.0])  # none lighter than its guess: a hinged one spins up
    guess = np.array([3000.0, 2000.0, 2000.0, 2000.0, 5000.0])
    t, Q, V, loop = run_cases(sc, Cases.of(sc, velocity=velocity, mass=mass, guess_mass=guess), capture=capture,
                              control=control)
    worst = 0.0
    for i in range(5):
        one = sc.with_satellite(mass=mass[i], velocity=velocity[i])
        ctrl = one.spec.with_control(**{**control.__dict__, "guess_mass": guess[i]}).control
        *_, Qi, Vi = one.run(capture=capture, control=ctrl)
        worst = max(worst, np.abs(Qi - Q[:, i]).max(), np.abs(Vi - V[:, i]).max())
    assert worst <= 1e-10


def test_batched_cases_broadcast_and_refuse_pinv(sim1):
    cases = Cases.of(sim1, velocity=[[1, 0, 0], [0, 1, 0]], mass=2000.0)
    assert cases.velocity.shape == (2, 3) and np.all(cases.mass == 2000.0) and np.all(cases.guess_mass == 3000.0)
    with pytest.raises(UserError, match="pinv"):
        run_cases(sim1, cases, capture="pinv", control=False)


def test_the_dop853_table_is_scipy_s():
    """vmscap holds DOP853's coefficients (so that integrating imports no scipy.integrate): they
    are scipy's, entry by entry, and its error estimators sum to zero (consistency)."""
    from scipy.integrate._ivp import dop853_coefficients as scipy_table

    from vmscap import dop853_table as ours

    for name in ("C", "A", "B", "E3", "E5", "D"):
        assert np.array_equal(getattr(ours, name), getattr(scipy_table, name)), name
    assert (ours.N_STAGES, ours.N_STAGES_EXTENDED) == (scipy_table.N_STAGES, scipy_table.N_STAGES_EXTENDED)
    assert abs(ours.B.sum() - 1.0) < 1e-15 and abs(ours.E5.sum()) < 1e-15


def test_vmscap_imports_no_scipy_integrate_or_matplotlib():
    """`vmscap impact --json` imports what it uses: not scipy's linear algebra, integrators,
    interpolators or optimisers, not matplotlib, meshcat or dask (the command's own main in a fresh
    interpreter, the modules listed)."""
    import subprocess
    import sys

    code = ("import sys, io, contextlib, vmscap.cli; out = io.StringIO(); "
            "contextlib.redirect_stdout(out).__enter__(); vmscap.cli.main(['impact', '--json']); "
            "sys.stdout = sys.__stdout__; "
            "print(' '.join(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('scipy', 'matplotlib', 'meshcat', 'distributed', 'dask'))))")
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    heavy = [m for m in loaded if m.startswith(("scipy.linalg", "scipy.integrate", "scipy.interpolate", "scipy.optimize",
                                                "matplotlib",
                                                "meshcat", "distributed", "dask"))]
    assert not heavy, heavy
