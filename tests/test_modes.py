"""Modes of the flexible links (§4.2): the frequency equation (4.56), shapes, normalisation, stiffness."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import SCENARIOS, assert_one_line_error
from scipy.optimize import brentq

from vmscap.cli import main
from vmscap.modes import Beam, modes, roots

FLEX = SCENARIOS / "thesis_sim1_flexible.toml"


def test_clamped_free_roots():
    """M = J = 0: 1 + cos x cosh x = 0, the cantilever's 1.87510, 4.69409, 7.85476."""
    assert np.allclose(roots(0.0, 0.0, 3), [1.87510407, 4.69409113, 7.85475744], atol=1e-5)


@pytest.mark.parametrize("M", [0.2, 1.0, 5.0, 11.0])
def test_tip_mass_roots_are_the_classical_equation_s(M):
    """J = 0: 1 + cos x cosh x + M x (cos x sinh x - sin x cosh x) = 0, solved here on its own, unscaled."""
    f = lambda x: 1 + np.cos(x) * np.cosh(x) + M * x * (np.cos(x) * np.sinh(x) - np.sin(x) * np.cosh(x))  # noqa: E731
    grid = np.linspace(1e-6, 12.0, 24001)
    v = f(grid)
    expected = [brentq(f, a, b) for a, b, fa, fb in zip(grid, grid[1:], v, v[1:]) if fa * fb < 0][:3]
    assert np.allclose(roots(M, 0.0, 3), expected, rtol=1e-9)


@pytest.mark.parametrize("M, J", [(11.0, 10.09), (10.0, 0.0023), (0.5, 3.0), (2.0, 0.1)])
def test_no_root_is_skipped_or_repeated(M, J):
    """Every sign change of (4.56), counted on a 20x finer grid of the unscaled equation."""
    def unscaled(x):
        s, c, sh, ch = np.sin(x), np.cos(x), np.sinh(x), np.cosh(x)
        return 1 + c * ch - M * x * (s * ch - c * sh) - J * x**3 * (s * ch + c * sh) + M * J * x**4 * (1 - c * ch)
    grid = np.linspace(1e-6, 20.0, 200001)
    v = unscaled(grid)
    expected = [brentq(unscaled, a, b, xtol=1e-14) for a, b, fa, fb in zip(grid, grid[1:], v, v[1:]) if fa * fb < 0]
    found = roots(M, J, len(expected))
    assert np.all(np.diff(found) > 1e-6)
    assert np.allclose(found, expected, rtol=1e-9)


def test_modes_are_mass_normalised_orthogonal_and_stiffness_is_omega_squared():
    beam = Beam(5.59, 1.14e7, 53.67, tip_mass=3300.0, tip_inertia=94547.1)
    m = modes(beam, 4)
    assert np.allclose(np.diag(m.mass(boundary=False)), 1.0, rtol=1e-10)  # (4.57)
    Mb, K = m.mass(boundary=True), m.stiffness()
    off = ~np.eye(4, dtype=bool)
    assert np.max(np.abs(Mb[off]) / np.sqrt(np.outer(np.diag(Mb), np.diag(Mb)))[off]) < 1e-9
    assert np.max(np.abs(K[off]) / np.sqrt(np.outer(np.diag(K), np.diag(K)))[off]) < 1e-9
    assert np.allclose(np.diag(K), m.omega**2 * np.diag(Mb), rtol=1e-9)  # Rayleigh: K_jj = omega_j^2 m_jj
    # the clamp and the tip's moment and shear conditions (4.49), (4.50) in the convention of (4.54)
    l, EI = beam.length, beam.flexural_rigidity
    assert np.allclose(m.shape([0.0])[:, 0], 0, atol=1e-12) and np.allclose(m.shape([0.0], 1)[:, 0], 0, atol=1e-12)
    W, dW, ddW, dddW = (m.shape([l], k)[:, 0] for k in range(4))
    assert np.allclose(EI * ddW, beam.tip_inertia * m.omega**2 * dW, rtol=1e-8)
    assert np.allclose(EI * dddW, -beam.tip_mass * m.omega**2 * W, rtol=1e-8)


def test_omega_is_beta_squared_times_the_wave_speed():
    beam = Beam(2.0, 3.0e5, 4.0)
    m = modes(beam, 2)
    assert np.allclose(m.omega, (m.beta_l / 2.0) ** 2 * np.sqrt(3.0e5 / 4.0), rtol=1e-14)
    assert np.allclose(m.frequency_hz, m.omega / (2 * np.pi))


def test_modes_command_json(capsys):
    assert main(["modes", str(FLEX), "--modes", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    link1, link2 = out["links"]
    for link in (link1, link2):
        for key in ("beta_l", "omega", "frequency_hz", "modal_stiffness", "tip_amplitude"):
            assert key in link
        assert len(link["beta_l"]) == 2
    # (4.51)-(4.52) from the URDF: M_L1 = m2 + m_O, J_L1 = I2 + I_O + m_O l2^2; M_L2 = m_O, J_L2 = I_O
    assert link1["tip_mass"] == pytest.approx(3300.0) and link2["tip_mass"] == pytest.approx(3000.0)
    assert link1["tip_inertia"] == pytest.approx(300 * 5.59**2 / 12 + 3000 * 0.12**2 / 2 + 3000 * 5.59**2)
    assert link2["tip_inertia"] == pytest.approx(3000 * 0.12**2 / 2)
    assert link1["M"] == pytest.approx(3300.0 / (53.67 * 5.59))


@pytest.mark.parametrize("line, words", [
    ("flexural_rigidity = 1.14e7", ["flexible.flexural_rigidity = -1.0", "expected a number > 0"]),
    ("linear_density = 53.67", ["flexible.linear_density = 0.0", "expected a number > 0"]),
    ("modes = 1  ", ["flexible.modes = 0", "expected an integer >= 1"]),
    ("segments = 20", ["flexible.segments = 1", "expected an integer >= 2"]),
    ("modes = 1  ", ["flexible.segments = 20", "at least 4 pieces per mode", ">= 24"]),
])
def test_bad_flexible_input(tmp_path, capsys, line, words):
    bad = {"flexural_rigidity = 1.14e7": "flexural_rigidity = -1.0", "linear_density = 53.67": "linear_density = 0.0",
           "modes = 1  ": "modes = 0  " if "modes" in words[0] else "modes = 6  ", "segments = 20": "segments = 1"}[line]
    text = FLEX.read_text().replace('"../', f'"{SCENARIOS.parent}/')
    assert line in text
    path = tmp_path / "flex.toml"
    path.write_text(text.replace(line, bad))
    code = main(["modes", str(path)])
    assert_one_line_error(code, *capsys.readouterr(), words)


@pytest.mark.parametrize("tip_mass, tip_inertia", [(0.0, 0.0), (3300.0, 94547.1), (3000.0, 21.6)])
def test_segments_converge_to_the_frequency_equation(tip_mass, tip_inertia):
    """N rigid pieces with springs EI/dl at their centres, M from Pinocchio's CRBA of the generated
    URDF: the first frequency within 1 % at N = 20, converging at second order."""
    from vmscap.segments import clamped_link_urdf, natural_frequencies, observed_order

    beam = Beam(5.59, 1.14e7, 53.67, tip_mass, tip_inertia)
    exact = modes(beam, 1).omega[0]
    counts = [5, 10, 20, 40]
    errors = [abs(natural_frequencies(clamped_link_urdf(5.59, 1.14e7, 53.67, n, tip_mass, tip_inertia), 1)[0] - exact)
              / exact for n in counts]
    assert errors[2] <= 0.01
    assert 1.8 <= observed_order(errors, counts) <= 2.2
    print(f"tip {tip_mass:g} kg, {tip_inertia:g} kg m^2: errors {errors}, order {observed_order(errors, counts):.2f}")


def test_segments_urdf_is_plain_urdf_with_the_link_s_mass():
    import xml.etree.ElementTree as ET

    import pinocchio as pin

    from vmscap.segments import clamped_link_urdf, springs

    text = clamped_link_urdf(5.59, 1.14e7, 53.67, 8, 100.0, 5.0)
    root = ET.fromstring(text)
    assert root.tag == "robot" and len(root.findall("joint")) == 10
    model = pin.buildModelFromXML(text)
    assert model.nv == 8
    # the clamped half piece is the universe's
    assert sum(model.inertias[j].mass for j in range(model.njoints)) == pytest.approx(53.67 * 5.59 + 100.0)
    assert np.allclose([k for k, _ in springs(text).values()], 1.14e7 / (5.59 / 8), rtol=1e-14)
