"""Identification: the thesis's Tables 6.1, 6.2 and Appendix B, the exact nonlinear fit, its
uncertainty, velocity retrieval and what the data cannot tell."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SCENARIOS

import vmscap
from vmscap.identify import METHODS, identify, linearise, simulate_measurements
from vmscap.identify.data import Measurements
from vmscap.identify.decoupled import peak_time
from vmscap.identify.velocity import retrieve_velocity

GUESSES = (500.0, 1000.0, 1500.0, 2000.0, 2500.0, 3000.0, 3500.0, 4000.0, 4500.0, 5000.0)
TABLE_6_1 = (2866.06, 2920.21, 2949.45, 2970.11, 2986.09, 2999.16, 3010.29, 3020.04, 3028.79, 3036.77)
TABLE_6_2 = (2770.30, 2862.58, 2913.02, 2949.30, 2977.09, 2999.18, 3017.32, 3032.64, 3045.89, 3057.56)


@pytest.fixture(scope="module")
def thesis():
    """The thesis's setting: pinv capture, theta0, q1, q2 actuated, K_p = 1, xi = 1."""
    return {n: vmscap.Scenario.load(SCENARIOS / f"thesis_sim{n}_control.toml").with_simulation(capture="pinv")
            for n in (1, 2)}


@pytest.mark.parametrize("sim, table", [(1, TABLE_6_1), (2, TABLE_6_2)])
def test_tables_6_1_and_6_2_reproduced_within_0_1_percent(thesis, sim, table):
    """Data: the free-base VMS, Schur complement over x_b, y_b, pinv capture. Fit: fixed base,
    linearised about the capture configuration, continuous cost over both joints on [0, 10] s,
    initial rates from the data -- against the thesis's 'Discrete Method' column."""
    sc = thesis[sim]
    for guess, expected in zip(GUESSES, table):
        meas = simulate_measurements(sc, guess)
        est = identify(sc, meas, guess, "coupled-continuous")
        assert abs(est.mass - expected) / expected <= 1e-3, (sim, guess, est.mass, expected)


def test_appendix_b_coefficients(thesis):
    """Mass matrix 15624.1 + 61.6185 m0, 3124.81 + 30.3704 m0; stiffness 231289, 109421 (m^ = 3500)."""
    model = linearise(thesis[1], 3500.0, thesis[1].spec.control)
    assert model.names == ("q1", "q2")
    sig5 = lambda x, y: abs(x - y) <= 5e-5 * abs(y)  # noqa: E731  five significant digits
    assert sig5(model.A[0, 0], 15624.1) and sig5(model.B[0, 0], 61.6185)
    for i, j in ((0, 1), (1, 0), (1, 1)):
        assert sig5(model.A[i, j], 3124.81) and sig5(model.B[i, j], 30.3704)
    stiffness = model.M_hat * model.kp
    assert sig5(stiffness[0, 0], 231289) and sig5(stiffness[0, 1], 109421) and sig5(stiffness[1, 1], 109421)


def test_linear_methods_are_exact_on_linear_data(thesis):
    """On data made by the linearised model itself every coupled method returns the true mass;
    the decoupled ones too when the guess is the true mass (then (5.7) decouples exactly)."""
    sc = thesis[1]
    t = np.linspace(0, 10, 1001)
    for guess in (2000.0, 3000.0):
        model = linearise(sc, guess, sc.spec.control)
        rate0 = sc.impact(capture="pinv").vms_velocity[3:5]
        q = model.response(3000.0, t, rate0)
        meas = Measurements(t, ("q1", "q2"), q)
        for method in ("coupled-continuous", "coupled-discrete"):
            assert identify(sc, meas, guess, method).mass == pytest.approx(3000.0, rel=1e-6)
        if guess == 3000.0:
            for method in ("position-roots", "mass-fit", "derivative-roots", "damping-fit"):
                assert identify(sc, meas, guess, method).mass == pytest.approx(3000.0, rel=1e-5), method


def test_peak_time_closed_form_against_the_sampled_response():
    from vmscap.control import error_response

    t = np.linspace(0, 20, 200001)
    for xi in (0.3, 0.999, 1.0, 1.7):
        e = error_response(0.0, 1.0, 1.3**2, 2 * xi * 1.3, t)
        assert peak_time(xi, 1.3) == pytest.approx(t[np.argmax(e)], abs=2e-4)


def test_every_method_runs_and_lands_near_the_truth(thesis):
    sc = thesis[1]
    meas = simulate_measurements(sc, 2000.0)
    for method in METHODS:
        est = identify(sc, meas, 2000.0, method)
        assert 2700 < est.mass < 3100, (method, est.mass)
        assert est.wall_s > 0


@pytest.mark.parametrize("sim", [1, 2])
def test_nonlinear_recovers_the_mass_exactly_for_every_guess(thesis, sim):
    sc = thesis[sim]
    for guess in GUESSES:
        est = identify(sc, simulate_measurements(sc, guess), guess, "nonlinear")
        assert abs(est.mass - 3000.0) <= 1e-4 * 3000.0, (sim, guess, est.mass)


def test_nonlinear_recovers_the_mass_with_weld_capture():
    sc = vmscap.Scenario.load(SCENARIOS / "thesis_sim1_control.toml")  # weld
    for guess in GUESSES:
        est = identify(sc, simulate_measurements(sc, guess), guess, "nonlinear")
        assert abs(est.mass - 3000.0) <= 1e-4 * 3000.0, (guess, est.mass)


@pytest.mark.parametrize("q2, mass, gamma, capture", [
    (np.pi / 3, 3000.0, 0.5, "weld"),
    (np.pi / 2, 1200.0, 0.5, "weld"),
    (np.pi / 2, 3000.0, -0.4, "weld"),
    (2.0, 4500.0, 1.0, "pinv"),
    (1.2, 800.0, 0.2, "weld"),
])
def test_nonlinear_on_other_scenarios(write_scenario, q2, mass, gamma, capture):
    path = write_scenario(mass=mass, gamma=gamma, p0=(4.0, 2.0, np.pi / 2, 0.3, q2), capture=capture,
                          v_sat=(0.6, -0.4, 0.02), extra='[control]\nactuated = ["theta0", "q1", "q2"]\n')
    sc = vmscap.Scenario.load(path)
    est = identify(sc, simulate_measurements(sc, 2000.0), 2000.0, "nonlinear")
    assert abs(est.mass - mass) <= 1e-4 * mass


def test_nonlinear_uncertainty_covers_the_truth_over_100_noise_seeds():
    """sigma = 0.005 rad (Fig. 5.3): the mean error is small and the 95 % intervals hold the truth
    in 90-99 % of the runs."""
    sc = vmscap.Scenario.load(SCENARIOS / "thesis_sim1_control.toml")
    clean = simulate_measurements(sc, 2000.0)
    rng = np.random.default_rng(2024)
    errors, covered = [], 0
    for _ in range(100):
        noisy = Measurements(clean.t, clean.names, clean.values + rng.normal(0, 0.005, clean.values.shape))
        est = identify(sc, noisy, 2000.0, "nonlinear")
        errors.append((est.mass - 3000.0) / 3000.0)
        covered += abs(est.mass - 3000.0) <= 1.96 * est.mass_std
    errors = np.array(errors)
    assert abs(errors.mean()) <= 5e-3
    assert 90 <= covered <= 99, covered


def test_weld_velocity_retrieval_recovers_all_three_components():
    """With the base measured, a weld's impulse (force and moment) carries the whole pre-impact
    velocity: (5.24) at the true mass and the nonlinear fit both return it to 0.1 %."""
    sc = vmscap.Scenario.load(SCENARIOS / "thesis_sim1_control.toml")
    truth = np.array(sc.psidot0)
    meas = simulate_measurements(sc, 2000.0, channels=("x_b", "y_b", "theta0", "q1", "q2"))
    rates = {n: r for n, r in zip(meas.names, sc.impact().vms_velocity)}
    for est in (retrieve_velocity(sc, 3000.0, "weld", rates),
                identify(sc, meas, 2000.0, "nonlinear").velocity):
        assert all(est.observable.values())
        v = np.array(est.values)
        assert np.abs(v - truth).max() <= 1e-3 * np.linalg.norm(truth)
        assert abs(v[2] - truth[2]) <= 1e-3 * abs(truth[2])


def test_pinv_spin_is_not_observable_and_gets_no_number(thesis):
    sc = thesis[1]
    meas = simulate_measurements(sc, 2000.0, channels=("x_b", "y_b", "theta0", "q1", "q2"))
    for method in ("coupled-continuous", "nonlinear"):
        est = identify(sc, meas, 2000.0, method)
        assert est.velocity.observable == {"x_O_dot": True, "y_O_dot": True, "theta_O_dot": False}
        assert est.satellite_velocity[2] is None and est.velocity.std[2] is None
        assert "theta_O_dot" in est.velocity.note
        assert est.satellite_velocity[0] == pytest.approx(1.0, rel=2e-2)


def test_hinge_spin_enters_the_whirl_so_the_full_fit_sees_it(write_scenario):
    """A hinge's rim contact makes the contact point's velocity depend on the spin, and the hinged
    satellite then whirls about the grasp point: the nonlinear fit on the joints recovers the
    spin, which the post-impact rates alone (5.24) cannot separate from the translation."""
    sc = vmscap.Scenario.load(write_scenario(capture="hinge", extra='[control]\nactuated = ["theta0", "q1", "q2"]\n'))
    meas = simulate_measurements(sc, 2000.0)
    est = identify(sc, meas, 2000.0, "nonlinear")
    assert all(est.velocity.observable.values())
    assert np.allclose(est.satellite_velocity, sc.psidot0, rtol=1e-5, atol=1e-7)
    linear = identify(sc, meas, 2000.0, "coupled-continuous").velocity
    assert not all(linear.observable.values())


def test_singular_configuration_is_not_identifiable(write_scenario):
    """Simulation 2 from q1 = q2 = 0 (§6.1, Fig. 6.1): the joints do not move; every method says so."""
    for capture in ("pinv", "weld"):
        sc = vmscap.Scenario.load(write_scenario(p0=(4.0, 2.0, np.pi / 2, 0.0, 0.0), v_sat=(0.0, -1.0, 0.01),
                                                 capture=capture, extra='[control]\nactuated = ["theta0", "q1", "q2"]\n'))
        meas = simulate_measurements(sc, 2000.0)
        for method in METHODS:
            with pytest.raises(vmscap.NotIdentifiable, match="no more than noise and resolution explain"):
                identify(sc, meas, 2000.0, method)
