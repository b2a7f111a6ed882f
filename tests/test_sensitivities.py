"""The fit's analytic sensitivities (`vmscap.variational`, `vmscap.sensitivity`) against independent
computations: Pinocchio's own inertia action, the capture as `Scenario.run` simulates it (impact by
`impulseDynamics`, the controller's M^-1 form), central differences of the motion, and each case
of a batch run alone."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import SCENARIOS

import vmscap
from vmscap.batch import Cases
from vmscap.identify import simulate_measurements
from vmscap.identify.data import controller_with_guess
from vmscap.identify.nonlinear import OutputError, free_jacobian
from vmscap.identify.parameters import InertiaAndTwist, MassAndTwist
from vmscap.inertia import BodyInertia
from vmscap.sensitivity import parameter_transform
from vmscap.variational import ClosedLoopSensitivities

#: scenario file, the controller's guessed mass (the plant's satellite is the file's: a wrong guess)
CASES = {"plane": ("thesis_sim1_control.toml", 2000.0), "ur5": ("ur5_capture.toml", 300.0)}


@pytest.fixture(scope="module")
def scenes():
    return {name: vmscap.Scenario.load(SCENARIOS / path) for name, (path, _) in CASES.items()}


def test_parameter_transform_is_pinocchios_inertia_action():
    rng = np.random.default_rng(5)
    for _ in range(5):
        placement = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3))
        A = rng.normal(size=(3, 3))
        inertia = BodyInertia(rng.uniform(1, 10), rng.normal(size=3), A @ A.T + np.eye(3))
        theta = inertia.dynamic_parameters()
        expected = placement.act(pin.Inertia.FromDynamicParameters(theta)).toDynamicParameters()
        got = parameter_transform(placement.rotation, placement.translation) @ theta
        assert np.allclose(got, expected, rtol=1e-13, atol=1e-12 * np.abs(expected).max())


def _parametrised(sc, name, capture):
    """theta at the truth, its cases maker, d pi / d theta_inertial, the parameters' scale."""
    guess = CASES[name][1]
    param = (MassAndTwist if sc.kinematics.planar else InertiaAndTwist).of(sc)
    theta = param.start(sc, sc.satellite.mass, sc.satellite_twist)  # the truth
    control = controller_with_guess(sc, guess)
    return param, theta, control, guess


@pytest.mark.parametrize("name, capture, restitution", [("plane", "weld", 0.0), ("plane", "hinge", 0.5),
                                                        ("ur5", "hinge", 0.0)])
def test_the_motion_is_the_scenario_run(scenes, name, capture, restitution):
    """The shared-model closed loop (impact by the KKT system, the satellite's inertia set in the
    model per state) = `Scenario.run` of the case (impulseDynamics, its own models), <= 1e-9."""
    sc = scenes[name].with_simulation(restitution=restitution)
    param, theta, control, guess = _parametrised(sc, name, capture)
    theta = theta * np.concatenate([[0.8], np.ones(len(theta) - 1)]) if sc.kinematics.planar else theta
    if not sc.kinematics.planar:
        theta[:10] = sc.satellite.inertia.scaled_to(380.0).dynamic_parameters()
    times = np.linspace(0.0, 4.0, 41)
    model = ClosedLoopSensitivities(sc, capture, control)
    run = model.run(param.cases(sc, theta[None], guess), times, rtol=1e-12, atol=1e-14, sensitivities=False)
    ref = param.scenario(sc, theta).run(times=times, capture=capture, control=control, rtol=1e-12, atol=1e-14)
    assert np.abs(run.q[:, 0] - ref.q).max() <= 1e-9
    assert np.abs(run.v[:, 0] - ref.v).max() <= 1e-9


@pytest.mark.parametrize("name, capture", [("plane", "weld"), ("plane", "hinge"), ("ur5", "weld"), ("ur5", "hinge")])
def test_sensitivities_equal_central_differences(scenes, name, capture):
    """d q / d theta of every configuration coordinate over 10 s (the plane: mass and twist; the UR5:
    the 10 inertial parameters and the twist; the controller holding a wrong guess) against
    Richardson-extrapolated central differences, each column within 1e-6 of its norm. The perturbed
    cases ride in the same batch: one step sequence, so that the differences see the integrator's
    map and not its error."""
    sc = scenes[name]
    param, theta, control, guess = _parametrised(sc, name, capture)
    p = len(theta)
    steps = 1e-4 * param.scale(sc, theta)
    rows = [theta] + [theta + s * k * e for k in (1, -1, 2, -2) for s, e in zip(steps, np.eye(p))]
    rows = np.array(rows)
    inertial = np.array([param.inertia_jacobian(sc, th) for th in rows])
    model = ClosedLoopSensitivities(sc, capture, control)
    times = np.linspace(0.0, 10.0, 51)
    run = model.run(param.cases(sc, rows, guess), times, rtol=1e-8, atol=1e-10, inertial=inertial,
                    scale=param.scale(sc, theta), shared_steps=True)
    q = run.q
    errors = []
    for j in range(p):
        plus, minus, plus2, minus2 = (q[:, 1 + j + k * p] for k in range(4))
        d1, d2 = (plus - minus) / (2 * steps[j]), (plus2 - minus2) / (4 * steps[j])
        fd = (4 * d1 - d2) / 3
        errors.append(float(np.linalg.norm(run.dq[:, 0, :, j] - fd) / np.linalg.norm(fd)))
    print(f"{name} {capture}: relative errors per parameter", " ".join(f"{e:.1e}" for e in errors))
    assert max(errors) <= 1e-6, dict(zip(param.names, errors))


def test_batched_cases_with_their_sensitivities_equal_each_case_alone(scenes):
    """Other masses, guesses and twists in one batch, one model: q and d q / d theta of each case =
    its own run, <= 1e-10 (q in rad, d q per unit of each parameter's scale)."""
    sc = scenes["plane"]
    param = MassAndTwist.of(sc)
    control = controller_with_guess(sc, 2000.0)
    thetas = np.array([[3000.0, 1.0, 0.0, 0.01], [2500.0, 0.8, 0.3, 0.0], [4200.0, 1.2, -0.2, 0.02]])
    guesses = np.array([2000.0, 3500.0, 2000.0])
    model = ClosedLoopSensitivities(sc, "weld", control)
    scale = param.scale(sc, thetas[0])
    times = np.linspace(0.0, 10.0, 101)

    def run(rows, guess):
        cases = Cases.of(sc, velocity=rows[:, 1:], mass=rows[:, 0], guess_mass=guess, n=len(rows))
        inertial = np.array([param.inertia_jacobian(sc, th) for th in rows])
        return model.run(cases, times, rtol=1e-12, atol=1e-14, inertial=inertial, scale=scale)

    batch = run(thetas, guesses)
    for i in range(3):
        alone = run(thetas[i: i + 1], guesses[i: i + 1])
        assert np.abs(batch.q[:, i] - alone.q[:, 0]).max() <= 1e-10
        assert (np.abs(batch.dq[:, i] - alone.dq[:, 0]) * scale).max() <= 1e-10


def test_output_error_jacobian_is_the_fits_and_pinv_still_differences(scenes):
    """The fit's Jacobian is the analytic one (with its own residual); pinv has none and keeps
    differences."""
    sc = scenes["plane"]
    meas = simulate_measurements(sc, 2000.0)
    param = MassAndTwist.of(sc)
    control = controller_with_guess(sc, 2000.0)
    f = OutputError(sc, meas, control, "weld", param)
    theta = np.array([2800.0, 0.9, 0.05, 0.01])
    r, J = f.jacobian(theta)
    # the same motion; its steps also follow the sensitivities: equal within the fit's tolerances
    assert f.analytic and np.abs(r - f(theta)).max() <= 1e-7
    r2, J2 = free_jacobian(f, theta, [0, 2], 1e-6 * param.scale(sc, theta))
    assert np.array_equal(r2, r) and np.array_equal(J2, J[:, [0, 2]])
    pinv = OutputError(sc.with_simulation(capture="pinv"), meas, control, "pinv", param)
    assert not pinv.analytic
