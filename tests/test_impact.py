"""Impact maps: the thesis's numbers (pinv), conservation and Newton's law (weld, hinge), limits."""

from __future__ import annotations

import numpy as np
import oracles
import pytest

import vmscap


def rel(a, b):
    return np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b)


# --- pinv: the thesis's map, eqs. (4.9)-(4.11) ---------------------------------------------------


def test_pinv_reproduces_the_thesis_post_impact_rates(sim1, sim2):
    """§4.1.1: Simulation 1 q1-dot = -0.157864, q2-dot = +0.157862; Simulation 2 q2-dot = 0.175451.

    vmscap agrees with the thesis to the 6 digits it prints, and with the closed-form oracle of
    the same equations (Appendix A M, (2.24), (2.33), (3.17)) to 10 significant digits or more.
    """
    h1, h2 = sim1.impact(capture="pinv"), sim2.impact(capture="pinv")
    assert h1.vms_velocity[3] == pytest.approx(-0.157864, abs=5e-7)
    assert h1.vms_velocity[4] == pytest.approx(0.157862, abs=5e-7)
    assert h2.vms_velocity[4] == pytest.approx(0.175451, abs=5e-7)
    for sc, hit in ((sim1, h1), (sim2, h2)):
        pf, psif = oracles.pinv_impact(sc.p0, sc.psi0, sc.pdot0, sc.psidot0)
        assert rel(hit.vms_velocity, pf) <= 1e-10
        assert rel(hit.satellite_velocity, psif) <= 1e-10


def test_pinv_does_not_conserve_momentum_and_the_test_says_by_how_much(sim1, sim2):
    """Thesis inconsistency 1 (docs/thesis-notes.md): psi-dot = J_O^+ J p-dot is not momentum-consistent. For Simulation 1 the
    linear momentum gains a y component of 0.0259 N s (8.6e-6 of |P| = 3000 N s) and the angular
    momentum about the origin changes by -0.26 N m s (1.1e-5 relative). The oracle recomputes both."""
    for sc in (sim1, sim2):
        hit = sc.impact(capture="pinv")
        P0, L0 = oracles.momentum(sc.p0, sc.pdot0, sc.psi0, sc.psidot0)
        P1, L1 = oracles.momentum(sc.p0, hit.vms_velocity, sc.psi0, hit.satellite_velocity)
        assert hit.linear_momentum.before[:2] == pytest.approx(P0, rel=1e-12)
        assert hit.linear_momentum.after[:2] == pytest.approx(P1, rel=1e-9, abs=1e-9)
        assert hit.angular_momentum.after[2] == pytest.approx(L1, rel=1e-12)
        assert np.linalg.norm(P1 - P0) / np.linalg.norm(P0) > 1e-6  # not conserved
    hit = sim1.impact(capture="pinv")
    dP = hit.linear_momentum.after - hit.linear_momentum.before
    dL = hit.angular_momentum.after[2] - hit.angular_momentum.before[2]
    assert dP[1] == pytest.approx(0.0259, rel=0.01) and abs(dP[0]) < 1e-9
    assert dL == pytest.approx(-0.260, rel=0.01)
    assert hit.kinetic_energy.after < hit.kinetic_energy.before


def test_pinv_refuses_restitution(sim1):
    with pytest.raises(vmscap.ScenarioError, match="plastic"):
        sim1.impact(capture="pinv", restitution=0.5)


# --- weld and hinge: impulsive constraints ------------------------------------------------------


@pytest.mark.parametrize("capture", ["weld", "hinge"])
@pytest.mark.parametrize("sim", ["sim1", "sim2"])
def test_physical_impacts_conserve_momentum(capture, sim, request):
    sc = request.getfixturevalue(sim)
    for e in (0.0, 0.3, 1.0):
        hit = sc.impact(capture=capture, restitution=e)
        P, L = hit.linear_momentum, hit.angular_momentum
        assert np.linalg.norm(P.after - P.before) <= 1e-9 * np.linalg.norm(P.before)
        assert np.linalg.norm(L.after - L.before) <= 1e-9 * np.linalg.norm(L.before)
        # and the oracle's momentum of the post-impact state is the same
        P1, L1 = oracles.momentum(sc.p0, hit.vms_velocity, sc.psi0, hit.satellite_velocity)
        assert np.linalg.norm(P1 - P.before[:2]) <= 1e-9 * np.linalg.norm(P.before)
        assert abs(L1 - L.before[2]) <= 1e-9 * abs(L.before[2])


@pytest.mark.parametrize("capture", ["weld", "hinge"])
def test_physical_impacts_follow_newtons_law(sim1, sim2, capture):
    """Velocities equal the KKT solution of M dv = A^T lambda, A v+ = -e A v- with the oracle's M, A."""
    for sc in (sim1, sim2):
        for e in (0.0, 0.5, 1.0):
            hit = sc.impact(capture=capture, restitution=e)
            pf, psif, lam = oracles.constrained_impact(sc.p0, sc.psi0, sc.pdot0, sc.psidot0, capture, e)
            assert rel(np.concatenate([hit.vms_velocity, hit.satellite_velocity]), np.concatenate([pf, psif])) <= 1e-9
            assert rel(hit.impulse, lam) <= 1e-8  # the impulse on the VMS at the end-effector
            A = oracles.constraint_jacobian(sc.p0, sc.psi0, capture)
            v_b = np.concatenate([sc.pdot0, sc.psidot0])
            v_a = np.concatenate([hit.vms_velocity, hit.satellite_velocity])
            assert np.linalg.norm(A @ v_a + e * A @ v_b) <= 1e-9 * np.linalg.norm(A @ v_b)


@pytest.mark.parametrize("capture", ["weld", "hinge"])
def test_energy_loss_plastic_closed_form_and_elastic_zero(sim1, sim2, capture):
    for sc in (sim1, sim2):
        plastic = sc.impact(capture=capture, restitution=0.0)
        expected = oracles.plastic_energy_loss(sc.p0, sc.psi0, sc.pdot0, sc.psidot0, capture)
        assert plastic.energy_loss == pytest.approx(expected, rel=1e-9)
        assert plastic.kinetic_energy.before == pytest.approx(
            oracles.kinetic_energy(sc.p0, sc.pdot0, sc.psidot0), rel=1e-12)
        losses = [sc.impact(capture=capture, restitution=e).energy_loss for e in (0.0, 0.25, 0.5, 0.75, 1.0)]
        assert all(x >= -1e-9 * plastic.kinetic_energy.before for x in losses)
        assert all(a >= b for a, b in zip(losses, losses[1:]))  # more restitution, less loss
        assert abs(losses[-1]) <= 1e-9 * plastic.kinetic_energy.before  # e = 1 keeps the energy
        # for e: loss = (1 - e^2) times the plastic loss
        assert losses[2] == pytest.approx(0.75 * losses[0], rel=1e-9)


@pytest.mark.parametrize("capture", ["pinv", "weld", "hinge"])
def test_massless_satellite_leaves_the_vms_at_rest(write_scenario, capture):
    sc = vmscap.Scenario.load(write_scenario(mass=1e-12))
    hit = sc.impact(capture=capture)
    assert np.abs(hit.vms_velocity).max() <= 1e-12
    heavy = vmscap.Scenario.load(write_scenario(mass=3000.0)).impact(capture=capture)
    assert np.abs(heavy.vms_velocity).max() > 1e-3


def test_satellite_spin_after_weld_and_hinge(sim1):
    """A weld makes the satellite turn with the end-effector. A hinge transmits no moment, so the
    satellite's spin changes only by the moment of the contact force about its centre,
    (c - O) x (-F) / I_O, the force acting at the rim point c of eq. (2.32)."""
    hinge, weld = sim1.impact(capture="hinge"), sim1.impact(capture="weld")
    ee_rate = lambda h: h.vms_velocity[2] + h.vms_velocity[3] + h.vms_velocity[4]  # noqa: E731
    assert weld.satellite_velocity[2] == pytest.approx(ee_rate(weld), abs=1e-12)
    # hinge: the angular impulse on the satellite about its centre is (c - O) x (-F), eq. (2.32)
    k = oracles.THESIS
    arm = k.rO * np.array([np.cos(sim1.psi0[2] + k.gamma), np.sin(sim1.psi0[2] + k.gamma)])
    F = -hinge.impulse
    d_spin = (arm[0] * F[1] - arm[1] * F[0]) / (k.mO * k.rO**2 / 2)
    assert hinge.satellite_velocity[2] - sim1.psidot0[2] == pytest.approx(d_spin, rel=1e-9, abs=1e-12)
