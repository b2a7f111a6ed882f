"""Identification that does not lie, in space: the shipped 3D scenarios (the whole space robot, the
UR5 and the Panda on a spacecraft, each capturing the 460 kg box satellite by a weld) give their
satellite's mass and twist back noise-free, and at sigma = 0.005 rad (the thesis's noise) their
95 % intervals hold the truth as often as they say.

The truth is each scenario's own satellite (satellite_box.urdf's 460 kg, the TOML's twist), never a
number the code under test printed. The records are the first 4 s (201 samples) of the motion, to
keep the fits to a few seconds: what is tested is that the intervals are honest, which holds at any
record length."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SCENARIOS
from scipy.stats import binom, chi2

import vmscap
from vmscap.identify import identify, simulate_measurements
from vmscap.identify.data import Measurements

SIGMA = 0.005
TIMES = np.linspace(0.0, 4.0, 201)
MASS = 460.0  # satellite_box.urdf
TWISTS = {"space_robot_capture": np.array([0.04, -0.03, 0.02, 0.03, -0.02, 0.04]),  # the TOMLs' satellite_twist
          "ur5_capture": np.array([0.05, -0.02, 0.01, 0.02, 0.05, 0.03]),
          "panda_capture": np.array([0.05, -0.02, 0.01, 0.02, 0.05, 0.03])}
#: (scenario, noise seeds) of the coverage test: 12 fits
COVERAGE = (("space_robot_capture", 6), ("ur5_capture", 6))

_CLEAN: dict = {}


def _case(name: str):
    if name not in _CLEAN:
        sc = vmscap.Scenario.load(SCENARIOS / f"{name}.toml")
        _CLEAN[name] = sc, simulate_measurements(sc, sc.spec.control.guess_mass, times=TIMES)
    return _CLEAN[name]


def _theta(est) -> np.ndarray:
    return np.array([est.mass, *est.velocity.values], float)


def _std(est) -> np.ndarray:
    return np.array([est.mass_std, *est.velocity.std], float)


@pytest.mark.parametrize("name", ["space_robot_capture", "ur5_capture", "panda_capture"])
def test_noise_free_the_truth_comes_back(name):
    """Mass to 1e-6, twist to 1e-5 of the speed, every component identifiable, no warning."""
    sc, meas = _case(name)
    truth = TWISTS[name]
    assert sc.satellite.mass == MASS and np.allclose(sc.satellite_twist, truth, rtol=0, atol=1e-15)
    est = identify(sc, meas, sc.spec.control.guess_mass, parameters="mass")
    theta = _theta(est)
    assert abs(theta[0] - MASS) <= 1e-6 * MASS, theta
    assert np.abs(theta[1:] - truth).max() <= 1e-5 * np.linalg.norm(truth[:3]), theta
    assert set(est.details["verdict"].values()) == {"identifiable"}
    assert est.details["residual_over_reachable"] <= 1.5


def test_the_95_percent_intervals_hold_the_truth_95_percent_of_the_time():
    """sigma = 0.005 rad, 12 fits with fixed seeds: for each of the seven parameters (mass and
    twist), the number of intervals theta +- 1.96 std that hold the truth is within the 99.9 %
    range of Binomial(12, 0.95), the normalised errors' sum of squares within the 99.9 % range of
    chi^2_12, and no error beyond 4 standard deviations (chance 6e-5 an interval). The bands catch
    a fit in a worse minimum or a std off by a factor of ~1.8 either way."""
    z = []
    for name, seeds in COVERAGE:
        sc, clean = _case(name)
        for seed in range(seeds):
            rng = np.random.default_rng(2000 + seed)
            meas = Measurements(clean.t, clean.names, clean.values + rng.normal(0.0, SIGMA, clean.values.shape))
            est = identify(sc, meas, sc.spec.control.guess_mass, parameters="mass")
            assert set(est.details["verdict"].values()) == {"identifiable"}, (name, seed)
            z.append((_theta(est) - [MASS, *TWISTS[name]]) / _std(est))
    z = np.array(z)
    n = len(z)
    covered = np.sum(np.abs(z) <= 1.96, axis=0)
    print(f"intervals holding the truth, per parameter, of {n}: {covered.tolist()}; "
          f"mean z^2 {np.round(np.mean(z**2, axis=0), 2).tolist()}")
    assert np.all(covered >= binom.ppf(0.001, n, 0.95)), (covered, z)
    assert np.all(chi2.ppf(0.0005, n) <= np.sum(z**2, axis=0)), z
    assert np.all(np.sum(z**2, axis=0) <= chi2.ppf(0.9995, n)), z
    assert np.abs(z).max() <= 4.0, z
