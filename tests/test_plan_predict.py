"""Target prediction: the torque-free motion against its conservation laws, the axisymmetric closed
form and vmscap's own free-flyer dynamics; the pose estimator against noise-free truth, its
covariance against the spread of 50 seeded fits (NEES), and the grasp point's prediction error."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from vmscap.errors import UserError
from vmscap.plan import so3
from vmscap.plan.estimate import estimate, twist_jacobian
from vmscap.plan.measure import PoseMeasurements, read_poses, simulate_poses
from vmscap.plan.tumble import TargetState, propagate, ratios_of, shape_of


def _rodrigues(axis, angle):
    """exp([axis angle]x), written out here as the closed form's own rotation."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def test_torque_free_motion_keeps_momentum_and_energy(robot):
    state = TargetState.from_scenario(robot)
    tb = propagate(state, np.linspace(0.0, 120.0, 241))
    J = robot.satellite.inertia.rotational
    h = np.einsum("nij,jk,nk->ni", tb.rotation, J, tb.omega)  # world angular momentum about the centre of mass
    energy = 0.5 * np.einsum("ni,ij,nj->n", tb.omega, J, tb.omega)
    assert np.max(np.linalg.norm(h - h[0], axis=1)) <= 1e-10 * np.linalg.norm(h[0])
    assert np.max(np.abs(energy - energy[0])) <= 1e-10 * energy[0]
    assert np.ptp(tb.omega, axis=0).max() > 1e-3  # it does tumble: the body rates change
    # the centre of mass moves uniformly; the link origin's track is what vmscap's free-flyer gives
    meas = simulate_poses(robot, (0.0, 120.0), rate=2.0)
    assert np.max(np.linalg.norm(tb.origin - meas.position, axis=1)) <= 1e-9
    angle = np.linalg.norm(so3.log_many(np.swapaxes(meas.rotation, 1, 2) @ tb.rotation), axis=1)
    assert angle.max() <= 1e-9


def test_axisymmetric_body_follows_the_closed_form():
    """J = diag(I1, I1, I3): omega_3 constant, (omega_1, omega_2) turning at lambda = (I3 - I1)/I1 omega_3,
    and R(t) = exp(t |h|/I1 [h^]x) R0 exp(t (1 - I3/I1) omega_3 [e3]x)."""
    I1, I3 = 2.0, 5.0
    w0 = np.array([0.3, -0.1, 0.4])
    R0 = _rodrigues([1.0, 2.0, -0.5], 0.7)
    state = TargetState(0.0, R0, w0, np.diag([I1, I1, I3]), np.zeros(3), np.zeros(3), np.zeros(3))
    t = np.linspace(0.0, 40.0, 81)
    tb = propagate(state, t)
    lam = (I3 - I1) / I1 * w0[2]
    transverse = (w0[0] + 1j * w0[1]) * np.exp(1j * lam * t)
    assert np.max(np.abs(tb.omega[:, 0] - transverse.real)) <= 1e-10
    assert np.max(np.abs(tb.omega[:, 1] - transverse.imag)) <= 1e-10
    assert np.max(np.abs(tb.omega[:, 2] - w0[2])) <= 1e-12
    h = R0 @ (np.diag([I1, I1, I3]) @ w0)
    for k in (10, 40, 80):
        R = _rodrigues(h, t[k] * np.linalg.norm(h) / I1) @ R0 @ _rodrigues([0, 0, 1], t[k] * (1 - I3 / I1) * w0[2])
        assert np.max(np.abs(tb.rotation[k] - R)) <= 1e-10


def _tumbling_state(robot) -> TargetState:
    """The scenario's satellite, faster and with every product of inertia non-zero: a tumble that
    exercises all eleven sensitivity columns over several Chebyshev segments."""
    s = TargetState.from_scenario(robot)
    skew = np.array([[0.0, 20.0, 0.0], [20.0, 0.0, -15.0], [0.0, -15.0, 0.0]])
    return TargetState(0.0, s.rotation, 3 * s.omega, s.inertia + skew, s.com, s.com_velocity, s.com_offset)


def test_sensitivities_against_central_differences(robot):
    """Phi and W (right attitude perturbation, body rates) of the 11 parameters against central
    differences of the motion itself: the initial attitude R0 exp(h e_k), rates omega0 + h e_k,
    ratios + h e_k."""
    state = _tumbling_state(robot)
    times = np.linspace(0.0, 45.0, 10)
    tb = propagate(state, times, sensitivities=True)
    ratios, h = ratios_of(state.inertia), 1e-6

    def moved(k, sign):
        d = np.zeros(11)
        d[k] = sign * h
        return TargetState(0.0, state.rotation @ so3.exp(d[:3]), state.omega + d[3:6], shape_of(ratios + d[6:]),
                           state.com, state.com_velocity, state.com_offset)

    for k in range(11):
        plus, minus = propagate(moved(k, 1), times), propagate(moved(k, -1), times)
        phi = (so3.log_many(np.swapaxes(tb.rotation, 1, 2) @ plus.rotation)
               - so3.log_many(np.swapaxes(tb.rotation, 1, 2) @ minus.rotation)) / (2 * h)
        w = (plus.omega - minus.omega) / (2 * h)
        assert np.max(np.abs(tb.phi[:, :, k] - phi)) <= 1e-6 * max(1.0, np.abs(phi).max()), k
        assert np.max(np.abs(tb.w[:, :, k] - w)) <= 1e-6 * max(1.0, np.abs(w).max()), k


def test_chebyshev_picard_agrees_with_dop853(robot, monkeypatch):
    """The Chebyshev-Picard segments against vmscap's DOP853 (a step-by-step method, the fallback
    for a segment that will not converge) on the same motion and sensitivities, both to their
    tolerance's order."""
    from vmscap.plan import tumble

    state = _tumbling_state(robot)
    times = np.linspace(0.0, 45.0, 177)
    spectral = propagate(state, times, sensitivities=True)
    monkeypatch.setattr(tumble, "_spectral", lambda *args: None)
    stepped = propagate(state, times, sensitivities=True)
    assert np.max(np.abs(spectral.rotation - stepped.rotation)) <= 1e-11
    assert np.max(np.abs(spectral.omega - stepped.omega)) <= 1e-12
    assert np.max(np.abs(spectral.phi - stepped.phi)) <= 1e-11 * np.abs(stepped.phi).max()
    assert np.max(np.abs(spectral.w - stepped.w)) <= 1e-11 * np.abs(stepped.w).max()


@pytest.mark.parametrize("span", [30.0, 20.0, 3.0])
def test_noise_free_poses_recover_twist_and_inertia_ratios(robot, span):
    """Exact poses determine the motion however short the window (on 20 s and 3 s the fit once
    stopped short of its own convergence test: a step's tolerance relative to a parameter near 0)."""
    truth = TargetState.from_scenario(robot)
    fit = estimate(simulate_poses(robot, (0.0, span), rate=10.0))
    assert np.max(np.abs(fit.twist - robot.satellite_twist)) <= 1e-8
    assert np.max(np.abs(fit.ratios - ratios_of(robot.satellite.inertia.rotational))) <= 1e-8
    assert np.max(np.abs(fit.state.com_offset - truth.com_offset)) <= 1e-8
    assert np.max(np.abs(fit.state.rotation - truth.rotation)) <= 1e-8


def test_nees_over_fifty_seeds_lies_in_its_chi_square_band(robot):
    """The covariance says how far the estimates scatter: the average normalised estimation error
    squared of (twist, ratios) over 50 seeds, times 50, is chi^2 with 50 x 11 degrees of freedom
    (99 % band)."""
    seeds, dof = 50, 11
    truth = np.concatenate([robot.satellite_twist, ratios_of(robot.satellite.inertia.rotational)])
    G = np.zeros((dof, 20))
    G[6:, 6:11] = np.eye(5)
    nees = []
    for seed in range(seeds):
        # a minute of poses at 1 Hz, noise small enough for the fit's linearisation to hold
        fit = estimate(simulate_poses(robot, (0.0, 60.0), rate=1.0, noise=(0.0005, 0.00025), seed=seed))
        G[:6] = twist_jacobian(fit.state)  # twist and ratios are correlated: their joint covariance
        C = G @ fit.covariance @ G.T
        e = np.concatenate([fit.twist, fit.ratios]) - truth
        nees.append(float(e @ np.linalg.solve(C, e)))
    lo, hi = chi2.ppf([0.005, 0.995], seeds * dof) / seeds
    assert lo <= np.mean(nees) <= hi, (np.mean(nees), lo, hi)


def test_grasp_point_prediction_error_grows_within_its_predicted_spread(robot):
    """Fit 30 s of poses, predict the grapple point up to 60 s beyond: the error against vmscap's
    simulated truth stays inside 4 sigma of the propagated covariance at every horizon."""
    identity = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])  # the satellite's frame at the world's
    grapple = robot.satellite.frame_placement(robot.satellite.contact_frame, identity)[0]
    fit = estimate(simulate_poses(robot, (0.0, 30.0), rate=2.0, noise=(0.002, 0.001), seed=7))
    horizons = np.array([30.0, 40.0, 60.0, 90.0])
    truth = simulate_poses(robot, (0.0, 90.0), rate=2.0)
    idx = np.searchsorted(truth.t, horizons)
    true_point = truth.position[idx] + truth.rotation[idx] @ grapple
    pred = fit.predict(horizons).point(grapple)
    cov = fit.point_covariance(grapple, horizons)
    err = np.linalg.norm(pred - true_point, axis=1)
    sigma = np.sqrt(np.trace(cov, axis1=1, axis2=2))
    print("horizon s, grasp-point error m, predicted 1-sigma m:", *zip(horizons - 30.0, err.round(4), sigma.round(4)))
    assert np.all(err <= 4 * sigma)
    assert sigma[-1] > sigma[0]


def test_measurements_read_from_csv_by_column_name(robot, tmp_path):
    meas = simulate_poses(robot, (1.0, 4.0), rate=5.0, noise=(0.01, 0.01), seed=2)
    names, table = meas.columns()
    order = [3, 0, 7, 1, 5, 2, 6, 4]  # shuffled, with a column the reader ignores
    lines = [",".join([names[i] for i in order] + ["comment"])]
    lines += [",".join([repr(float(row[i])) for i in order] + ["0"]) for row in table]
    path = tmp_path / "poses.csv"
    path.write_text("\n".join(lines) + "\n")
    back = read_poses(path, robot.kinematics)
    assert np.array_equal(back.t, meas.t)
    assert np.max(np.abs(back.position - meas.position)) == 0.0
    assert np.max(np.abs(back.rotation - meas.rotation)) <= 1e-15
    path.write_text(lines[0].replace("qw_O", "w") + "\n" + "\n".join(lines[1:]))
    with pytest.raises(UserError, match="no column 'qw_O'"):
        read_poses(path, robot.kinematics)


def test_too_few_or_inconsistent_measurements_are_one_line_errors(robot):
    with pytest.raises(UserError, match="at least"):
        simulate_poses(robot, (0.0, 0.5), rate=10.0)
    meas = simulate_poses(robot, (0.0, 10.0), rate=10.0, noise=(0.001, 0.001), seed=1)
    jumped = meas.position + np.where(meas.t[:, None] > 5.0, 0.2, 0.0)  # a 0.2 m jump half way: no free body does it
    jumbled = PoseMeasurements(meas.t, jumped, meas.rotation, noise=meas.noise)
    with pytest.raises(UserError, match="do not fit a torque-free rigid body"):
        estimate(jumbled)


# --- the planar target: a constant turn, the centre of mass moving uniformly ---


def _turning_disk(t, theta0=0.4, omega=0.3, com0=(1.0, -2.0), v=(0.2, 0.05), offset=(0.15, -0.07)):
    """Poses of a disk written out in closed form: theta = theta0 + omega t, com = com0 + v t, the
    link origin com - R(theta) c; and its true link-origin twist v - omega (-(R c)_y, (R c)_x)."""
    theta = theta0 + omega * t
    c, s = np.cos(theta), np.sin(theta)
    Rc = np.stack([c * offset[0] - s * offset[1], s * offset[0] + c * offset[1]], axis=1)
    origin = np.zeros((len(t), 3))
    origin[:, :2] = np.asarray(com0) + np.outer(t, v) - Rc
    R = np.zeros((len(t), 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1], R[:, 2, 2] = c, -s, s, c, 1.0
    twist = np.array([v[0] + omega * Rc[0, 1], v[1] - omega * Rc[0, 0], omega])
    return origin, R, twist


def test_planar_noise_free_poses_recover_the_twist_and_the_offset(sim1):
    # vmscap's own planar free body (Pinocchio's ABA, DOP853) as the truth
    fit = estimate(simulate_poses(sim1, (0.0, 10.0), rate=10.0))
    truth = TargetState.from_scenario(sim1)
    assert np.max(np.abs(fit.twist - sim1.satellite_twist)) <= 1e-8
    assert np.max(np.abs(fit.state.com_offset - truth.com_offset)) <= 1e-8
    assert np.max(np.abs(fit.state.rotation - truth.rotation)) <= 1e-8
    assert fit.ratios.size == 0 and fit.to_dict()["inertia_ratios"] is None  # not observable in the plane
    # a disk whose centre of mass is off its link origin, the poses in closed form
    t = np.linspace(0.5, 8.0, 40)
    origin, R, twist = _turning_disk(t)
    fit = estimate(PoseMeasurements(t, origin, R, planar=True, noise=(0.0, 0.0)))
    assert np.max(np.abs(fit.twist - twist)) <= 1e-8
    assert np.max(np.abs(fit.state.com_offset[:2] - [0.15, -0.07])) <= 1e-8
    assert fit.state.t == 0.5


def test_planar_nees_over_fifty_seeds_lies_in_its_chi_square_band():
    """The plane's covariance against the spread of 50 seeded fits: NEES of (twist, centre-of-mass
    offset), 5 degrees of freedom a seed, inside its 99 % chi^2 band."""
    from vmscap.plan.estimate import planar_twist_jacobian

    seeds, dof, sigma = 50, 5, (0.002, 0.001)
    t = np.linspace(0.0, 12.0, 61)
    origin, R, twist = _turning_disk(t)
    truth = np.concatenate([twist, [0.15, -0.07]])
    rng = np.random.default_rng(11)
    nees = []
    for _ in range(seeds):
        noisy = origin.copy()
        noisy[:, :2] += rng.normal(0.0, sigma[0], (len(t), 2))
        turned = np.array([Ri @ _rodrigues([0, 0, 1], a) for Ri, a in zip(R, rng.normal(0.0, sigma[1], len(t)))])
        fit = estimate(PoseMeasurements(t, noisy, turned, planar=True, noise=sigma))
        G = np.zeros((dof, 8))
        G[:3] = planar_twist_jacobian(fit.state)
        G[3:, 6:8] = np.eye(2)
        e = np.concatenate([fit.twist, fit.state.com_offset[:2]]) - truth
        nees.append(float(e @ np.linalg.solve(G @ fit.covariance @ G.T, e)))
    lo, hi = chi2.ppf([0.005, 0.995], seeds * dof) / seeds
    assert lo <= np.mean(nees) <= hi, (np.mean(nees), lo, hi)


def test_planar_measurements_round_trip_through_csv(sim1, tmp_path):
    meas = simulate_poses(sim1, (0.0, 6.0), rate=5.0, noise=(0.001, 0.0005), seed=4)
    path = meas.to_csv(tmp_path / "poses.csv")
    assert path.read_text().splitlines()[0] == "t,x_O,y_O,theta_O"
    back = read_poses(path, sim1.kinematics)
    assert back.planar and np.array_equal(back.t, meas.t)
    assert np.max(np.abs(back.position - meas.position)) == 0.0
    assert np.max(np.abs(back.rotation - meas.rotation)) <= 1e-15
    a, b = estimate(meas), estimate(back, noise=meas.noise)
    # the read attitudes differ from the simulated ones in the last bit (theta -> cos, sin), and the
    # fit stops at steps of 1e-10 of a parameter: the same estimate, far inside its own sigma
    assert np.all(np.abs(a.twist - b.twist) <= 1e-6 * np.sqrt(np.diag(a.twist_covariance)))


def test_planar_bad_measurements_are_one_line_errors(sim1):
    with pytest.raises(UserError, match="at least"):
        few = np.linspace(0.0, 1.0, 5)
        estimate(PoseMeasurements(few, *_turning_disk(few)[:2], planar=True))
    t = np.linspace(0.0, 10.0, 101)
    origin, R, _ = _turning_disk(t)
    jumped = origin + np.where(t[:, None] > 5.0, 0.2, 0.0) * np.array([1.0, 0.0, 0.0])
    with pytest.raises(UserError, match="do not fit a torque-free rigid body"):
        estimate(PoseMeasurements(t, jumped, R, planar=True, noise=(0.001, 0.001)))
    still, R_still, _ = _turning_disk(t, omega=0.0)  # no turn: the offset hides in the centre of mass's track
    with pytest.raises(UserError, match="singular fit"):
        estimate(PoseMeasurements(t, still, R_still, planar=True, noise=(0.001, 0.001)))
