"""The integrator for stiff models (`vmscap.stiff`): closed forms, the choice `auto`, the segments
chain with and without damping, and the evaluation budget's message."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from conftest import SCENARIOS, assert_one_line_error

import vmscap
from vmscap import stiff
from vmscap.cli import main
from vmscap.errors import SimulationError

FLEX = SCENARIOS / "thesis_sim1_flexible.toml"


def segments(n: int, damping: float = 0.0, **simulation):
    sc = vmscap.Scenario.load(FLEX)
    sc = vmscap.Scenario.from_spec(replace(sc.spec, flexible=replace(sc.spec.flexible, model="segments", segments=n,
                                                                      damping_ratio=damping)))
    return sc.with_simulation(**simulation) if simulation else sc


@pytest.mark.parametrize("method", ["radau", "bdf"])
def test_implicit_integrator_on_a_stiff_linear_system_matches_its_closed_form(method):
    """x' = A x with eigenvalues -1e6 and -1 +- 10i: the samples of expm(A t) x0, in a few hundred
    steps (an explicit method would need ~1e6 for stability alone)."""
    from scipy.linalg import expm

    A = np.array([[-1e6, 0.0, 0.0], [0.0, -1.0, 10.0], [0.0, -10.0, -1.0]])
    x0 = np.array([1.0, 1.0, 0.0])
    times = np.linspace(0.0, 3.0, 31)
    steps = []
    X = stiff.implicit(lambda t, x: A @ x, lambda t, x: A, x0, times, 1e-8, 1e-10, method,
                       on_step=lambda t, x, h: steps.append(h))
    exact = np.array([expm(A * t) @ x0 for t in times])
    assert np.abs(X - exact).max() < (2e-6 if method == "bdf" else 2e-7)
    assert len(steps) < 3000


def test_auto_takes_the_implicit_method_only_for_decaying_fast_modes():
    damped, undamped = segments(10, damping=0.01), segments(10)
    for sc, expected in ((damped, "radau"), (undamped, "dop853")):
        dyn = sc.captured("weld")
        q0, v0 = dyn.initial_state(sc.impact("weld"))
        s = stiff.stiffness(dyn, None, 0.0, q0, v0)
        assert s.fastest > 1e4  # the chain's N^2 band
        assert stiff.choose(s, 10.0) == expected
    rigid = vmscap.Scenario.load(SCENARIOS / "thesis_sim1.toml")
    assert not stiff.has_springs(rigid.captured("weld"))


def test_analytic_jacobian_is_the_right_hand_side_s_with_the_torque_law():
    """The Jacobian (Pinocchio's ABA derivatives with the springs, the computed torque by differences)
    against central differences of the whole closed-loop right-hand side."""
    from vmscap.config import parse_control

    sc = segments(6, damping=0.01)
    control = parse_control({"actuated": ["q1", "q2"], "kp": 1.0, "damping_ratio": 1.0}, sc.spec.path)
    dyn = sc.captured("weld")
    loop = sc.controller(dyn, control)
    q0, v0 = dyn.initial_state(sc.impact("weld"))
    n = len(q0)
    x0 = np.concatenate([q0 + 1e-3, v0])
    J = stiff.jacobian(dyn, loop, 0.3, x0[:n], x0[n:])
    f = lambda x: np.concatenate([x[n:], dyn.forward_dynamics(x[:n], x[n:], loop(0.3, x[:n], x[n:]))])  # noqa: E731
    numeric = np.column_stack([(f(x0 + 1e-6 * e) - f(x0 - 1e-6 * e)) / 2e-6 for e in np.eye(2 * n)])
    assert np.abs(J - numeric).max() < 1e-6 * np.abs(numeric).max()


def test_damped_segments_chain_runs_with_the_stiff_integrator():
    """20 pieces per link, Kelvin-Voigt damping: the fast modes die, the implicit method steps over them
    (DOP853 would need ~1e8 right-hand sides for 10 s); energy only falls, momentum stays."""
    sc = segments(20, damping=0.01, duration=10.0, rtol=1e-8, atol=1e-10)
    hit, dyn, _, t, Q, V = sc.run(capture="weld", control=False)
    energy = np.array([dyn.tree.kinetic_energy(q, v) + dyn.tree.elastic_energy(q) for q, v in zip(Q, V)])
    assert np.all(np.diff(energy) <= 1e-7 * energy[0]) and energy[-1] < energy[0]
    linear = np.array([dyn.tree.momentum(q, v)[0] for q, v in zip(Q, V)])
    assert np.ptp(linear, axis=0).max() <= 1e-7 * np.abs(linear).max()
    # the vibration has died: the arm moves as the rigid one (to the static deflection's order)
    rigid = vmscap.Scenario.load(SCENARIOS / "thesis_sim1.toml").with_simulation(duration=10.0).simulate(control=False)
    names = dyn.coordinate_names
    assert abs(Q[-1, names.index("q1")] - rigid.p[-1, 3]) < 1e-4


def test_undamped_segments_chain_is_refused_with_the_reason(tmp_path, capsys):
    """Undamped, the impact kicks the chain's N^2 band and nothing steps over it: refused before any
    step for 60 s (the explicit cost), and the message says why, not "runs away"."""
    with pytest.raises(SimulationError, match="stiff.*undamped and excited"):
        segments(20, duration=60.0).run(capture="weld", control=False)
    text = FLEX.read_text().replace('"../', f'"{SCENARIOS.parent}/').replace('model = "assumed-modes"',
                                                                             'model = "segments"')
    path = tmp_path / "segments.toml"
    path.write_text(text.replace("duration = 10.0", "duration = 60.0"))
    code = main(["simulate", str(path)])
    assert_one_line_error(code, *capsys.readouterr(), ["fastest mode", "rad/s", "the model is stiff", "damping_ratio"])


def test_budget_message_tells_stiffness_from_a_runaway(monkeypatch):
    """The budget spent with steps bounded by the fastest mode: "stiff", not "runs away" (the rigid
    model's runaway keeps its message: tests/test_control.py)."""
    from vmscap import simulate

    sc = segments(10)
    dyn = sc.captured("weld")
    q0, v0 = dyn.initial_state(sc.impact("weld"))
    monkeypatch.setattr(simulate, "evaluation_budget", lambda duration, fastest=0.0: 50_000)
    with pytest.raises(SimulationError, match=r"steps below .* bounded by the model's fastest mode .* not running away"):
        simulate.integrate(dyn, q0, v0, np.linspace(0, 3.0, 4), 1e-10, 1e-12)
