"""The reduced multibody q = T r (`vmscap.reduced`) and the assumed modes built on it.

Oracles: with T = I it must be the `Multibody` it wraps (Pinocchio's ABA, impulseDynamics, M^-1);
with the modes' T it must be Pinocchio's own mimic-joint model of the same chain (the URDF that
`modes --urdf` writes: its CRBA, RNEA and Jacobians apply the map inside Pinocchio); and the
clamped link's frequencies must converge to the frequency equation (4.56) (the Ritz method with
the exact mode shapes is exact in the continuum).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import SCENARIOS

import vmscap
from vmscap.elastic import elastic_frequencies
from vmscap.engine import Multibody
from vmscap.flexible import piece_angles
from vmscap.modes import Beam, modes
from vmscap.reduced import Reduced, Reduction
from vmscap.segments import clamped_link_urdf, observed_order

FLEX = SCENARIOS / "thesis_sim1_flexible.toml"


@pytest.fixture(scope="module")
def flex3():
    from dataclasses import replace

    sc = vmscap.Scenario.load(FLEX)
    return vmscap.Scenario.from_spec(replace(sc.spec, flexible=replace(sc.spec.flexible, modes=3, segments=12)))


def random_state(rng, n, scale=0.3):
    return rng.normal(size=n) * scale, rng.normal(size=n)


def test_identity_map_is_the_multibody_it_wraps(sim1):
    """T = I: every answer is the plain Multibody's (ABA, impulseDynamics, M^-1 of Pinocchio)."""
    rng = np.random.default_rng(1)
    model = sim1.system._model
    plain = Multibody(model)
    names = plain.coordinate_names
    reduced = Reduced(model, Reduction(np.eye(plain.nv), names))
    q, v = random_state(rng, plain.nv)
    tau = rng.normal(size=plain.nv)
    assert np.allclose(reduced.mass_matrix(q), plain.mass_matrix(q), rtol=1e-13, atol=1e-9)
    assert np.allclose(reduced.forward_dynamics(q, v, tau), plain.forward_dynamics(q, v, tau), rtol=1e-9, atol=1e-12)
    assert reduced.kinetic_energy(q, v) == pytest.approx(plain.kinetic_energy(q, v), rel=1e-14)
    ee, contact = sim1.system.ee_frame, sim1.system.contact_frame
    J = plain.frame_jacobian(ee, q) - plain.frame_jacobian(contact, q)
    for e in (0.0, 0.4):
        v_r, imp_r = reduced.impulse_dynamics(q, v, J, e)
        v_p, imp_p = plain.impulse_dynamics(q, v, J, e)
        assert np.allclose(v_r, v_p, rtol=1e-9, atol=1e-10) and np.allclose(imp_r, imp_p, rtol=1e-8, atol=1e-8)
    u_r = reduced.actuated_inverse_dynamics(q, v, (2, 3, 4), tau[:3])
    assert np.allclose(u_r, plain.actuated_inverse_dynamics(q, v, (2, 3, 4), tau[:3]), rtol=1e-8, atol=1e-6)


def test_reduced_derivatives_are_the_dynamics_derivatives(flex3):
    """d r-ddot/d r and d r-ddot/d r-dot against central differences of forward_dynamics."""
    dyn = flex3.captured("weld")
    rng = np.random.default_rng(2)
    q, v = dyn.initial_state(flex3.impact("weld"))
    q = q + 1e-3 * rng.normal(size=len(q))
    tau = rng.normal(size=len(q))
    a, da_dq, da_dv, Minv = dyn.tree.forward_dynamics_derivatives(q, v, tau)
    assert np.allclose(a, dyn.forward_dynamics(q, v, tau), rtol=1e-12, atol=1e-12)
    for k in range(len(q)):
        e = np.zeros(len(q))
        e[k] = 1e-6
        num_q = (dyn.forward_dynamics(q + e, v, tau) - dyn.forward_dynamics(q - e, v, tau)) / 2e-6
        num_v = (dyn.forward_dynamics(q, v + e, tau) - dyn.forward_dynamics(q, v - e, tau)) / 2e-6
        assert np.allclose(da_dq[:, k], num_q, rtol=1e-5, atol=1e-5 * np.abs(da_dq).max())
        assert np.allclose(da_dv[:, k], num_v, rtol=1e-5, atol=1e-5 * np.abs(da_dv).max())
    assert np.allclose(Minv @ dyn.mass_matrix(q), np.eye(len(q)), atol=1e-9)


def test_projection_is_pinocchio_s_mimic_model_of_the_same_chain(flex3):
    """The URDF written for users, each chain joint split into coaxial joints that <mimic> the modal
    joints: Pinocchio's CRBA, RNEA, Jacobians and momenta of it equal the projected chain's."""
    vms = flex3.vms
    mimic = pin.buildModelFromXML(vms.built.urdf_text, mimic=True)
    primaries = [mimic.names[j] for j in range(1, mimic.njoints) if mimic.joints[j].shortname() != "JointModelMimic"]
    assert tuple(primaries) == vms.coordinate_names  # the same coordinates, in the same order
    data = mimic.createData()
    rng = np.random.default_rng(3)
    scale = np.array([0.3 if n[0] != "w" else 0.02 for n in vms.coordinate_names])
    for _ in range(3):
        r, rdot = rng.normal(size=vms.nv) * scale, rng.normal(size=vms.nv)
        # Pinocchio 4.1's CRBA of mimic joints is right in its WORLD convention only (the default
        # LOCAL one is not even invariant to translating the base: measured)
        M = pin.crba(mimic, data, r, pin.Convention.WORLD)
        assert np.allclose(vms.mass_matrix(r), M, rtol=1e-12, atol=1e-9 * np.abs(M).max())
        h = pin.nonLinearEffects(mimic, data, r, rdot)  # no springs in RNEA
        assert np.allclose(vms.bias(r, rdot) + vms.spring_force(r, rdot), h, rtol=1e-10, atol=1e-9 * np.abs(h).max())
        ee = mimic.getFrameId("ee")
        J = pin.computeFrameJacobian(mimic, data, r, ee, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[[0, 1, 5]]
        assert np.allclose(vms.frame_jacobian(vms.ee_frame, r), J, rtol=1e-12, atol=1e-12)
        momentum = pin.computeCentroidalMomentum(mimic, data, r, rdot)
        assert np.allclose(vms.momentum(r, rdot)[0], momentum.linear, rtol=1e-12, atol=1e-9)
    # the modal joints carry the springs (4.61)
    assert set(vms.built.springs) == {n for n in vms.coordinate_names if n.startswith("w")}


@pytest.mark.parametrize("tip_mass, tip_inertia", [(0.0, 0.0), (3300.0, 94547.1), (3000.0, 21.6)])
def test_modal_chain_of_a_clamped_link_has_the_frequency_equation_s_frequencies(tip_mass, tip_inertia):
    """One clamped link with its tip mass and inertia, N pieces following its first three clamped-mass
    modes, springs K_jj / W_j(l)^2 (4.61): as the modes are the continuum's eigenfunctions, the Ritz
    frequencies tend to the roots of (4.56) (from above, at second order in 1/N)."""
    beam = Beam(5.59, 1.14e7, 53.67, tip_mass, tip_inertia)
    m = modes(beam, 3)
    names = [f"w{j}" for j in (1, 2, 3)]
    springs = {n: (k, 0.0) for n, k in zip(names, np.diag(m.stiffness()) / m.tip_amplitude**2)}
    counts, errors = (10, 20, 40), []
    for n in counts:
        model = pin.buildModelFromXML(clamped_link_urdf(5.59, 1.14e7, 53.67, n, tip_mass, tip_inertia))
        angles = piece_angles(m, n)
        entries = {(f"link_flex{i + 1}", name): angles[i, j] for i in range(n) for j, name in enumerate(names)}
        full = [model.names[j] for j in range(1, model.njoints)]
        body = Reduced(model, Reduction.from_entries(full, names, entries), springs)
        omega = elastic_frequencies(body, np.zeros(3))
        assert np.all(omega >= m.omega * (1 - 1e-12))  # Rayleigh-Ritz: never below
        errors.append(np.abs(omega / m.omega - 1))
    errors = np.array(errors)
    assert errors[-1].max() < 3e-3  # measured: 1e-5 to 2.8e-3 at N = 40
    for j in range(3):
        assert 1.9 <= observed_order(errors[:, j], counts) <= 2.1


def test_chain_stiffness_of_the_modal_angles_converges_to_the_modal_stiffness():
    """T^T K_seg T (springs EI/dl at the pieces' centres, the modal angles) tends to diag(K_jj/W_j(l)^2):
    the slope differences measure the curvature (second order)."""
    beam = Beam(5.59, 1.14e7, 53.67, 3300.0, 94547.1)
    m = modes(beam, 3)
    target = m.stiffness() / np.outer(m.tip_amplitude, m.tip_amplitude)
    counts, errors = (10, 20, 40), []
    for n in counts:
        T = piece_angles(m, n)
        K = (beam.flexural_rigidity * n / beam.length) * T.T @ T  # springs EI / dl
        errors.append(np.abs(K - target).max() / np.abs(target).max())
    assert errors[-1] < 5e-3
    assert 1.9 <= observed_order(errors, counts) <= 2.1


def test_drift_and_jacobian_rate_are_the_jacobian_s_time_derivative(flex3):
    """J-dot along (r, r-dot), and J-dot r-dot, against central differences of J(r + s r-dot) in s."""
    vms = flex3.vms
    rng = np.random.default_rng(4)
    r = flex3.p0 + 1e-2 * rng.normal(size=vms.nv)
    rdot = rng.normal(size=vms.nv)
    J = lambda s: vms.frame_jacobian(vms.ee_frame, r + s * rdot)  # noqa: E731
    numeric = (J(1e-6) - J(-1e-6)) / 2e-6
    assert np.allclose(vms.frame_jacobian_rate(vms.ee_frame, r, rdot), numeric, rtol=1e-6, atol=1e-6 * np.abs(numeric).max())
    assert np.allclose(vms.ee_drift(r, rdot), (numeric @ rdot)[:2], rtol=1e-6, atol=1e-6 * np.abs(numeric).max())


def test_pinv_capture_runs_on_the_reduced_model(flex3):
    """The thesis's pinv post-capture model (its satellite tied to the end-effector) on full-coupling
    links: the motion runs, and its M' is the VMS's plus the tied satellite's, symmetric positive."""
    dyn = flex3.captured("pinv")
    q0, v0 = dyn.initial_state(flex3.impact("pinv"))
    M = dyn.mass_matrix(q0)
    assert np.allclose(M, M.T, atol=1e-9 * np.abs(M).max()) and np.all(np.linalg.eigvalsh(M) > 0)
    _, _, _, t, Q, V = flex3.with_simulation(duration=0.05, capture="pinv").run(control=False)
    assert np.all(np.isfinite(Q))
