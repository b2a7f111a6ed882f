"""A user's own whole-robot URDF whose noise-free identification used to be confidently wrong
(issue 20, item 1), rebuilt in tests/models/: a 1000 kg box spacecraft, five revolute joints, a
200 kg box satellite, weld capture, guess 150 kg. The fit from the guess lands in a second minimum
whose twist is off by 0.03 m/s and whose joints differ from the data by less than an encoder's step;
it was reported at 6 sigma from the true mass with every component "identifiable".

The truth is the scenario's own satellite (the URDF's 200 kg, the TOML's twist), never a number the
code under test printed; that the second minimum fits the data that well is checked by simulating
its parameters."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ROOT

import vmscap
from vmscap.identify import identify, simulate_measurements
from vmscap.identify.data import Measurements

SCENARIO = ROOT / "tests" / "models" / "box_robot_capture.toml"
MASS = 200.0  # box_satellite_200.urdf
TWIST = np.array([-0.0271, 0.0376, 0.0013, -0.0307, 0.0099, 0.0221])  # the TOML's satellite_twist
GUESS = 150.0
RESOLUTION = 1e-5  # rad: the default sensor resolution, an encoder's step


@pytest.fixture(scope="module")
def case():
    sc = vmscap.Scenario.load(SCENARIO)
    return sc, simulate_measurements(sc, GUESS)


def _theta(est) -> np.ndarray:
    return np.array([est.mass, *est.velocity.values], float)


def _std(est) -> np.ndarray:
    return np.array([est.mass_std, *est.velocity.std], float)


def test_noise_free_the_second_minimum_is_escaped_and_the_truth_reported(case):
    """Mass to 1e-6 and twist to 1e-6 m/s (rad/s) of the truth, every component identifiable (the
    standard deviations, from a residual of the runs' round-off, say nothing noise-free). And
    the trap is real: the start at the guess ends elsewhere, at a twist 0.03 off, whose simulated
    joints differ from the data by less than an encoder's step."""
    sc, meas = case
    est = identify(sc, meas, GUESS, parameters="mass")
    theta = _theta(est)
    assert abs(theta[0] - MASS) <= 1e-6 * MASS, theta
    assert np.abs(theta[1:] - TWIST).max() <= 1e-6, theta
    assert set(est.details["verdict"].values()) == {"identifiable"} and est.marginal == ()
    first = est.details["starts"][0]
    assert first["start"] == "guess" and not first["chosen"]
    wrong = np.array(first["theta"])
    assert np.abs(wrong[1:] - TWIST).max() > 0.02, wrong
    there = simulate_measurements(sc.with_satellite(mass=float(wrong[0]), velocity=wrong[1:]), GUESS)
    assert np.abs(there.values - meas.values).max() < RESOLUTION


def test_under_an_encoder_s_quantisation_no_interval_misses_the_truth(case):
    """The same motion read by an encoder of 1e-5 rad steps: both minima fit within the steps, yet
    the quantisation's spread (2.9e-6 rad) lets chi^2 tell them apart. Either way the report must
    hold the truth: every reported component within 3 of its standard deviations."""
    sc, meas = case
    steps = Measurements(meas.t, meas.names, RESOLUTION * np.round(meas.values / RESOLUTION))
    est = identify(sc, steps, GUESS, parameters="mass")
    theta, std = _theta(est), _std(est)
    assert np.all(np.abs(theta - [MASS, *TWIST]) <= 3.0 * std), (theta, std, est.details["verdict"])
