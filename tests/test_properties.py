"""Laws of the physics as properties over random VMSs, configurations and velocities (hypothesis).

Default profile "ci" keeps CI fast; HYPOTHESIS_PROFILE=nightly runs 1000 examples per property.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import oracles
from conftest import ROOT, scenario_text, vms_urdf
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from oracles import Params

import vmscap

settings.register_profile("ci", max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("nightly", max_examples=1000, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(__import__("os").environ.get("HYPOTHESIS_PROFILE", "ci"))
NIGHTLY = settings().max_examples >= 1000


def fewer(n: int):
    """Costly properties run n examples in CI and the full nightly count otherwise."""
    return settings(max_examples=settings().max_examples if NIGHTLY else n)

log_uniform = lambda lo, hi: st.floats(np.log10(lo), np.log10(hi)).map(lambda x: 10.0**x)  # noqa: E731
angles = st.floats(-np.pi, np.pi)

systems = st.builds(
    Params,
    l1=log_uniform(0.2, 20.0), l2=log_uniform(0.2, 20.0),
    mb=log_uniform(10.0, 1e6), m1=log_uniform(1.0, 1e3), m2=log_uniform(1.0, 1e3),
    r=log_uniform(0.05, 3.0), mO=log_uniform(1.0, 1e4), rO=log_uniform(0.05, 2.0), gamma=angles,
)


def momentum_scales(k: Params, P, L, E) -> tuple[float, float]:
    """Scales to judge momentum errors against: the momenta themselves, or, when they vanish (a
    satellite that only spins), the momentum sqrt(2 E m) that the motion's energy implies."""
    mass = k.mb + k.m1 + k.m2 + k.mO
    reach = 1.0 + k.l1 + k.l2 + k.r + k.rO
    p = max(float(np.linalg.norm(P)), np.sqrt(2.0 * E * mass))
    return p, max(float(np.linalg.norm(L)), p * reach)


def build(k: Params, q: tuple, v_sat: tuple, capture="weld") -> vmscap.Scenario:
    folder = Path(tempfile.mkdtemp())
    urdf = folder / "vms.urdf"
    urdf.write_text(vms_urdf(k))
    path = folder / "case.toml"
    path.write_text(scenario_text(urdf, ROOT / "models" / "satellite_disk.urdf", mass=k.mO, radius=k.rO,
                                  gamma=k.gamma, ee="tip", p0=(0.5, -0.3, *q), v_sat=v_sat, capture=capture))
    return vmscap.Scenario.load(path)


@given(systems, st.tuples(angles, angles, angles), st.tuples(*[st.floats(-2, 2)] * 5))
def test_mass_matrix_is_spd_and_the_bias_comes_from_the_kinetic_energy(k, q, pdot):
    sc = build(k, q, (0.0, 0.0, 0.0))
    p = np.array([0.5, -0.3, *q])
    M = sc.vms.mass_matrix(p)
    assert np.allclose(M, M.T, rtol=1e-12, atol=0)
    assert np.linalg.eigvalsh(M).min() > 0
    # C = M-dot p-dot - 1/2 d/dp (p-dot^T M p-dot), by central differences of the engine's own M
    C = sc.vms.bias(p, np.array(pdot))
    C_fd = oracles.lagrangian_bias(p, np.array(pdot), mass=sc.vms.mass_matrix, h=1e-6)
    scale = np.linalg.norm(M, 2) * (1 + np.linalg.norm(pdot) ** 2)
    assert np.linalg.norm(C - C_fd) <= 1e-6 * scale


@given(systems, st.tuples(angles, angles, angles), st.tuples(*[st.floats(-2, 2)] * 3),
       st.sampled_from(["weld", "hinge"]), st.floats(0.0, 1.0))
def test_impacts_conserve_momentum_and_never_create_energy(k, q, v_sat, capture, e):
    sc = build(k, q, v_sat, capture)
    hit = sc.impact(restitution=e)
    P, L, E = hit.linear_momentum, hit.angular_momentum, hit.kinetic_energy
    p_scale, l_scale = momentum_scales(k, P.before, L.before, E.before)
    assert np.linalg.norm(P.after - P.before) <= 1e-9 * p_scale + 1e-12
    assert np.linalg.norm(L.after - L.before) <= 1e-9 * l_scale + 1e-12
    assert E.after <= E.before * (1 + 1e-9) + 1e-12
    elastic = sc.impact(restitution=1.0).kinetic_energy
    assert abs(elastic.after - elastic.before) <= 1e-9 * elastic.before + 1e-12


@fewer(6)
@given(systems, st.tuples(angles, angles, angles), st.tuples(*[st.floats(-1, 1)] * 3), st.sampled_from(["weld", "hinge"]))
def test_free_post_capture_motion_conserves_momentum_and_energy(k, q, v_sat, capture):
    traj = build(k, q, v_sat, capture).simulate(duration=3.0, output_step=0.5)
    E, P, L = traj.kinetic_energy, traj.linear_momentum, traj.angular_momentum
    p_scale, l_scale = momentum_scales(k, P[0], L[0], E[0])
    assert np.abs(E - E[0]).max() <= 1e-8 * E[0] + 1e-12
    assert np.linalg.norm(P - P[0], axis=1).max() <= 1e-8 * p_scale + 1e-12
    assert np.linalg.norm(L - L[0], axis=1).max() <= 1e-8 * l_scale + 1e-12


@fewer(4)
@given(log_uniform(300.0, 8000.0), log_uniform(500.0, 5000.0), st.floats(0.4, 2.6))
def test_nonlinear_identification_recovers_random_true_masses(mass, guess, q2):
    """Noise-free data from the thesis's VMS with a random satellite mass, guess and elbow angle."""
    from vmscap.identify import identify, simulate_measurements

    folder = Path(tempfile.mkdtemp())
    path = folder / "case.toml"
    path.write_text(scenario_text(ROOT / "models" / "vms_planar.urdf", ROOT / "models" / "satellite_disk.urdf",
                                  mass=mass, p0=(4.0, 2.0, np.pi / 2, 0.0, q2), v_sat=(0.8, -0.3, 0.01),
                                  extra='[control]\nactuated = ["theta0", "q1", "q2"]\n'))
    sc = vmscap.Scenario.load(path)
    est = identify(sc, simulate_measurements(sc, guess), guess, "nonlinear")
    assert abs(est.mass - mass) <= 1e-4 * mass
