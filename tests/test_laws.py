"""One law suite over the plane and space (as mink runs its Lie axioms over every group): whatever
the kinematics, an impact conserves momentum, obeys Newton's law on its impulse and loses the
energy of the closed form; the free motion after it conserves momentum and energy; the batch of
many cases is the cases one by one."""

from __future__ import annotations

import numpy as np
import pytest

from vmscap.batch import Cases, run_cases
from vmscap.config import ControlSpec

CASES = {"plane": "sim1", "panda": "panda", "space robot": "robot"}  # conftest's shipped scenarios


@pytest.fixture(scope="module", params=sorted(CASES))
def sc(request):
    return request.getfixturevalue(CASES[request.param])


def _momentum(hit, when):
    return np.concatenate([getattr(hit.linear_momentum, when), getattr(hit.angular_momentum, when)])


@pytest.mark.parametrize("capture", ["weld", "hinge"])
@pytest.mark.parametrize("e", [0.0, 0.5, 1.0])
def test_impact_conserves_momentum_and_obeys_newton_s_law(sc, capture, e):
    """Momentum about the world origin kept; the constrained rows of the relative twist reversed
    by e; the impulse on the VMS is M (v+ - v-) on its coordinates, J^T lambda."""
    hit = sc.impact(capture, e)
    assert np.abs(_momentum(hit, "after") - _momentum(hit, "before")).max() <= 1e-12 * np.abs(_momentum(hit, "before")).max()
    rows = sc.kinematics.constrained[capture]
    J = sc.system.constraint_jacobian(sc.q0, rows)
    before, after = J @ hit.velocity_before, J @ hit.velocity
    assert np.abs(before).max() > 1e-4  # the satellite does hit
    assert np.allclose(after, -e * before, rtol=0, atol=1e-10 * np.abs(before).max())
    M = sc.system.mass_matrix(sc.q0)
    assert np.allclose(M @ (hit.velocity - hit.velocity_before), J.T @ hit.impulse, rtol=0,
                       atol=1e-9 * np.abs(J.T @ hit.impulse).max())


@pytest.mark.parametrize("capture", ["weld", "hinge"])
def test_plastic_loss_is_the_closed_form_and_scales_with_one_minus_e_squared(sc, capture):
    """1/2 g^T (J M^-1 J^T)^-1 g, g = J v-, for e = 0; (1 - e^2) times it for e; none at e = 1."""
    J = sc.system.constraint_jacobian(sc.q0, sc.kinematics.constrained[capture])
    M = sc.system.mass_matrix(sc.q0)
    g = J @ sc.v0
    expected = 0.5 * g @ np.linalg.solve(J @ np.linalg.solve(M, J.T), g)
    for e in (0.0, 0.3, 1.0):
        assert sc.impact(capture, e).energy_loss == pytest.approx((1 - e * e) * expected, rel=1e-9, abs=1e-12 * expected)


@pytest.mark.parametrize("capture", ["weld", "hinge"])
def test_free_motion_after_the_capture_conserves_momentum_and_energy(sc, capture):
    traj = sc.simulate(capture, duration=3.0, control=False, rtol=1e-12, atol=1e-14)
    hit = traj.impact
    assert traj.kinetic_energy[0] == pytest.approx(hit.kinetic_energy.after, rel=1e-12)
    for m, start in ((traj.linear_momentum, hit.linear_momentum.after), (traj.angular_momentum, hit.angular_momentum.after)):
        scale = np.abs(m[0]).max()
        assert np.abs(m[0] - start).max() <= 1e-12 * scale
        assert np.ptp(m, axis=0).max() <= 1e-9 * scale
    assert np.ptp(traj.kinetic_energy) <= 1e-9 * traj.kinetic_energy[0]


def test_joint_torques_keep_the_linear_momentum(sc):
    """The controller's torques on the arm's joints are internal: linear momentum stays."""
    traj = sc.simulate("weld", duration=3.0, control=ControlSpec(kp=1.0, damping_ratio=1.0), rtol=1e-12, atol=1e-14)
    assert np.abs(traj.torque).max() > 0
    lin = traj.linear_momentum
    assert np.ptp(lin, axis=0).max() <= 1e-9 * max(np.abs(lin[0]).max(), 1e-12)


@pytest.mark.parametrize("capture", ["weld", "hinge"])
def test_a_batch_of_cases_is_the_cases_one_by_one(sc, capture):
    """Other masses, twists and guesses in one integration = each alone, to 1e-10."""
    rng = np.random.default_rng(2)
    n = 3
    twist = sc.satellite_twist + 0.2 * np.abs(sc.satellite_twist).max() * rng.normal(size=(n, sc.kinematics.twist_size))
    mass = sc.satellite.mass * np.array([0.7, 1.0, 1.6])
    guess = sc.satellite.mass * np.array([1.0, 0.5, 1.3])
    control = ControlSpec(kp=1.0, damping_ratio=1.0)
    times = np.linspace(0.0, 2.0, 21)
    batch = run_cases(sc, Cases.of(sc, velocity=twist, mass=mass, guess_mass=guess), times=times, capture=capture,
                      control=control, rtol=1e-12, atol=1e-14)
    for i in range(n):
        one = sc.with_satellite(mass=mass[i], velocity=twist[i])
        run = one.run(times=times, capture=capture, control=ControlSpec(kp=1.0, damping_ratio=1.0, guess_mass=guess[i]),
                      rtol=1e-12, atol=1e-14)
        assert np.abs(batch.q[:, i] - run.q).max() <= 1e-10 * max(1.0, np.abs(run.q).max())
        assert np.abs(batch.v[:, i] - run.v).max() <= 1e-10 * max(1.0, np.abs(run.v).max())


def test_results_are_values(sc):
    """Results are frozen and compare by identity where they hold arrays (== never raises), their
    arrays are read-only, and each says itself as a plain dict."""
    import dataclasses
    import json

    hit = sc.impact()
    traj = sc.simulate(duration=0.2, control=False)
    for result in (hit, traj, sc.satellite.inertia):
        assert result == result and not (result == dataclasses.replace(result))
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(result, dataclasses.fields(result)[0].name, None)
        json.dumps(result.to_dict(), allow_nan=False)
    for array in (hit.vms_velocity, hit.velocity, hit.linear_momentum.after, traj.q, traj.p, traj.kinetic_energy):
        with pytest.raises(ValueError):
            array[0] = 0.0
