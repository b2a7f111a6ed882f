"""Post-capture dynamics: the trees' M against constrained-system oracles, the pinv model (4.19),
and conservation over long free motions."""

from __future__ import annotations

import numpy as np
import oracles
import pytest

RNG = np.random.default_rng(7)


def rel(a, b):
    return np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b)


def random_p(n=20):
    for _ in range(n):
        yield np.concatenate([RNG.uniform(-10, 10, 2), RNG.uniform(-np.pi, np.pi, 3)])


@pytest.mark.parametrize("sim", ["sim1", "sim2"])
def test_weld_tree_mass_matrix_is_the_constrained_systems(sim, request):
    sc = request.getfixturevalue(sim)
    dyn = sc.captured("weld")
    assert dyn.coordinate_names == ("x_b", "y_b", "theta0", "q1", "q2")
    for p in random_p():
        assert rel(dyn.mass_matrix(p), oracles.weld_mass_matrix(p, sc.psi0, sc.p0)) <= 1e-9


def test_hinge_tree_mass_matrix_is_the_constrained_systems(sim1):
    dyn = sim1.captured("hinge")
    assert dyn.coordinate_names[-1] == "phi" and dyn.nv == 6
    for p in random_p():
        q = np.append(p, RNG.uniform(-np.pi, np.pi))
        assert rel(dyn.mass_matrix(q), oracles.hinge_mass_matrix(q, sim1.psi0, sim1.p0)) <= 1e-9


@pytest.mark.parametrize("capture", ["pinv", "weld", "hinge"])
def test_post_capture_state_starts_where_the_impact_left(sim1, capture):
    dyn = sim1.captured(capture)
    hit = sim1.impact(capture=capture)
    q0, v0 = dyn.initial_state(hit)
    p, pdot = dyn.vms_state(q0, v0)
    psi, psidot = dyn.satellite_state(q0, v0)
    assert np.allclose(p, sim1.p0, atol=1e-12) and np.allclose(pdot, hit.vms_velocity, atol=1e-12)
    d_angle = (psi[2] - sim1.psi0[2] + np.pi) % (2 * np.pi) - np.pi
    assert np.allclose(psi[:2], sim1.psi0[:2], atol=1e-12) and abs(d_angle) < 1e-12
    assert np.allclose(psidot, hit.satellite_velocity, atol=1e-12)


def test_pinv_post_capture_model_is_eq_4_19(sim1):
    """M' = M + P^T M_O P, C' = C + P^T M_O P-dot p-dot with P = J_O^+ J and theta_O tied to the
    end-effector by (4.21); P-dot p-dot by central differences of the closed-form P along p-dot."""
    dyn = sim1.captured("pinv")
    k = oracles.THESIS
    MO = oracles.satellite_mass_matrix()

    def P(p):
        psi = oracles.capture_pose(p)  # contact on the EE, theta_O = theta_EE + pi - gamma
        return np.linalg.pinv(oracles.contact_jacobian(psi)) @ oracles.ee_jacobian(p)

    for p in random_p():
        pdot = RNG.uniform(-1, 1, 5)
        assert rel(dyn.mass_matrix(p), oracles.mass_matrix(p) + P(p).T @ MO @ P(p)) <= 1e-9
        h = 1e-6
        P_dot = (P(p + h * pdot) - P(p - h * pdot)) / (2 * h)
        expected = oracles.bias(p, pdot) + P(p).T @ MO @ P_dot @ pdot
        assert rel(dyn.bias(p, pdot), expected) <= 1e-7
    assert k.gamma == sim1.satellite.contact_angle


@pytest.mark.parametrize("capture", ["weld", "hinge"])
@pytest.mark.parametrize("sim", ["sim1", "sim2"])
def test_free_motion_conserves_momentum_and_energy_over_100_s(capture, sim, request):
    traj = request.getfixturevalue(sim).simulate(capture=capture, duration=100.0, output_step=0.5)
    E, P, L = traj.kinetic_energy, traj.linear_momentum, traj.angular_momentum
    assert np.abs(E - E[0]).max() <= 1e-8 * E[0]
    assert np.linalg.norm(P - P[0], axis=1).max() <= 1e-8 * np.linalg.norm(P[0])
    assert np.linalg.norm(L - L[0], axis=1).max() <= 1e-8 * np.linalg.norm(L[0])
    # and the arm really moved: this is not a system at rest
    assert np.ptp(traj.p[:, 3]) > 0.5


def test_pinv_free_motion_keeps_energy_but_not_momentum(sim1):
    """(4.19) differs from the Lagrangian of 1/2 p-dot^T M' p-dot by a power-free term: the kinetic
    energy is kept, the momentum is not (thesis inconsistency 1, docs/thesis-notes.md)."""
    traj = sim1.simulate(capture="pinv", duration=10.0)
    E, L = traj.kinetic_energy, traj.angular_momentum[:, 2]
    assert np.abs(E - E[0]).max() <= 1e-8 * E[0]
    assert abs(L[-1] - L[0]) > 1e-3 * abs(L[0])


@pytest.mark.parametrize("capture", ["pinv", "weld", "hinge"])
def test_base_does_not_turn(sim1, sim2, capture):
    """Figs 4.2, 4.3: theta0 stays constant, the arm being hinged at the base's centre of mass."""
    for sc in (sim1, sim2):
        traj = sc.simulate(capture=capture, duration=10.0, output_step=0.1)
        assert np.abs(traj.p[:, 2] - sc.p0[2]).max() <= 1e-9
        assert np.ptp(traj.p[:, 4]) > 1e-3  # while q2 moves


def test_trajectory_csv_has_a_header_naming_every_column(sim1, tmp_path):
    traj = sim1.simulate(capture="weld", duration=1.0, output_step=0.1)
    path = traj.to_csv(tmp_path / "t.csv")
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    assert header[:6] == ["t", "x_b", "y_b", "theta0", "q1", "q2"]
    assert "theta_O" in header and "kinetic_energy" in header and "angular_momentum_z" in header
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    assert table.shape == (11, len(header))
    assert np.allclose(table[:, 1:6], traj.p) and np.allclose(table[:, 0], traj.t)
