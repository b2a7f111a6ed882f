"""M, C and the Jacobians from Pinocchio against the thesis's closed forms (Appendix A, §3.2, 2.24, 2.33)."""

from __future__ import annotations

import numpy as np
import oracles
import pytest
from conftest import vms_urdf
from oracles import Params

import vmscap

RNG = np.random.default_rng(20250501)


def random_states(n=25, rng=RNG):
    for _ in range(n):
        p = np.concatenate([rng.uniform(-10, 10, 2), rng.uniform(-np.pi, np.pi, 3)])
        pdot = np.concatenate([rng.uniform(-0.5, 0.5, 2), rng.uniform(-1, 1, 3)])
        yield p, pdot


def rel(a, b):
    return np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b)


def test_mass_matrix_equals_appendix_a(sim1):
    for p, _ in random_states():
        assert rel(sim1.vms.mass_matrix(p), oracles.mass_matrix(p)) <= 1e-9


def test_mass_matrix_equals_homogeneous_matrix_approach(sim1):
    """The thesis's second derivation (§3.2), T = 1/2 Tr(W J W^T), written independently."""
    for p, _ in random_states():
        M_h = oracles.homogeneous_mass_matrix(p)
        assert rel(M_h, oracles.mass_matrix(p)) <= 1e-12  # the two oracles agree with each other
        assert rel(sim1.vms.mass_matrix(p), M_h) <= 1e-9


def test_bias_equals_closed_form_and_lagrangian(sim1):
    for p, pdot in random_states():
        C = sim1.vms.bias(p, pdot)
        assert rel(C, oracles.bias(p, pdot)) <= 1e-9
        assert rel(C, oracles.lagrangian_bias(p, pdot)) <= 1e-6  # finite differences: h^2 error


def test_jacobians_equal_eqs_2_24_and_2_33(sim1):
    for p, _ in random_states():
        assert np.allclose(sim1.vms.ee_jacobian(p), oracles.ee_jacobian(p), rtol=0, atol=1e-12)
        psi = np.concatenate([p[:2], p[2:3]])
        assert np.allclose(sim1.satellite.contact_jacobian(psi), oracles.contact_jacobian(psi), rtol=0, atol=1e-12)
    assert sim1.vms.ee_jacobian(sim1.p0).shape == (2, 5)
    assert sim1.satellite.contact_jacobian(sim1.psi0).shape == (2, 3)


def test_satellite_mass_matrix_is_the_disk(sim1):
    assert np.allclose(sim1.satellite.mass_matrix(sim1.psi0), oracles.satellite_mass_matrix(), rtol=1e-12, atol=0)
    # C_O = 0 (3.17): round-off only, relative to m |v|^2
    assert np.abs(sim1.satellite.bias(sim1.psi0, [1, 2, 3])).max() <= 1e-12 * 3000 * 14


def test_table_4_2_satellite_pose_from_eq_4_20(sim1):
    assert sim1.psi0 == pytest.approx([-1.71, 7.59, 5.78], abs=0.005)  # the table's two decimals
    assert sim1.psi0 == pytest.approx(oracles.capture_pose(sim1.p0), abs=1e-12)
    # the contact point is on the end-effector
    assert sim1.satellite.contact_point(sim1.psi0) == pytest.approx(oracles.ee_position(sim1.p0), abs=1e-12)


def same_pose(psi, expected):
    """Poses equal, the angle modulo 2 pi (vmscap reports theta_O in [0, 2 pi), as Table 4.2)."""
    d_angle = (psi[2] - expected[2] + np.pi) % (2 * np.pi) - np.pi
    return np.allclose(psi[:2], expected[:2], atol=1e-12) and abs(d_angle) <= 1e-12 and 0 <= psi[2] < 2 * np.pi


def test_other_urdf_matches_closed_form_for_its_values(tmp_path, write_scenario):
    """Nothing may assume the thesis's numbers: another VMS gives the closed form of its own values."""
    k = Params(l1=3.1, l2=2.2, mb=1234.5, m1=45.0, m2=81.0, r=0.7, mO=150.0, rO=0.4, gamma=-1.2)
    urdf = tmp_path / "other.urdf"
    urdf.write_text(vms_urdf(k))
    sc = vmscap.Scenario.load(write_scenario(vms=urdf, ee="tip", mass=k.mO, radius=k.rO, gamma=k.gamma))
    for p, pdot in random_states(20):
        assert rel(sc.vms.mass_matrix(p), oracles.mass_matrix(p, k)) <= 1e-9
        assert rel(sc.vms.mass_matrix(p), oracles.homogeneous_mass_matrix(p, k)) <= 1e-9
        assert rel(sc.vms.bias(p, pdot), oracles.bias(p, pdot, k)) <= 1e-9
        assert np.allclose(sc.vms.ee_jacobian(p), oracles.ee_jacobian(p, k), atol=1e-12)
    assert np.allclose(sc.satellite.mass_matrix(sc.psi0), oracles.satellite_mass_matrix(k), rtol=1e-12)
    assert same_pose(sc.psi0, oracles.capture_pose(sc.p0, k))
