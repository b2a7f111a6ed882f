"""Identification that does not lie: the nonlinear fit's 95 % intervals hold the true mass as often
as they say, over guesses 500-8000 kg and the capture models weld, hinge and pinv; noise-free, the
estimate is the truth and the verdict the same for every guess; the verdict does not depend on the
start; a fit that lands in a worse minimum is caught; a marginal direction is reported as such.

The reference is always the scenario's own satellite (3000 kg, (1 m/s, 0, 0.01 rad/s)), never a
number the code under test printed."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SCENARIOS
from scipy.stats import binom, chi2

import vmscap
from vmscap.identify import _linear_start, identify, simulate_measurements
from vmscap.identify.data import Measurements, controller_with_guess
from vmscap.identify.estimate import rates_at_impact
from vmscap.identify.nonlinear import OutputError, fit, free_jacobian, structure
from vmscap.identify.parameters import MassAndTwist
from vmscap.identify.velocity import retrieve_velocity

SIGMA = 0.005  # rad, the thesis's noise (Fig. 5.3)
NAMES = ("mass", "x_O_dot", "y_O_dot", "theta_O_dot")
#: What the arm's joints (q1, q2) tell of (m, x_O-dot, y_O-dot, theta_O-dot) after each capture. The
#: pinv map carries only J_O M_O psi-dot (two numbers) and the weld's joints see two combinations of
#: the twist too (the test below moves along the third and the joints do not move); a hinged
#: satellite whirls about the grasp, and the whirl depends on the spin. Not at a guess equal to the
#: true mass, where the controller is exact (`test_a_right_guess_hides_the_hinge_spin...`).
SEEN = {"weld": (True, True, True, False), "hinge": (True, True, True, True), "pinv": (True, True, True, False)}
NOISE_FREE_GUESSES = {"weld": (500.0, 1000.0, 2000.0, 4000.0, 8000.0), "hinge": (500.0, 2000.0, 4000.0, 8000.0),
                      "pinv": (500.0, 2000.0, 8000.0)}  # the hinge often fits twice, pinv differences runs
#: (guesses, noise seeds per guess) of the coverage test: every (guess, seed) a fit
COVERAGE = {"weld": ((500.0, 2000.0, 8000.0), 12), "hinge": ((500.0, 2000.0, 8000.0), 4), "pinv": ((500.0, 8000.0), 5)}


@pytest.fixture(scope="module")
def sim1():
    return vmscap.Scenario.load(SCENARIOS / "thesis_sim1_control.toml")


_DONE: dict = {}


def _estimate(sim1, capture: str, guess: float, seed: int | None = None):
    """identify() on the capture's data, noise-free or with noise of a seed: (measurements,
    estimate), each computed once for the module (tests share cases)."""
    key = (capture, guess, seed)
    if key not in _DONE:
        sc = sim1.with_simulation(capture=capture)
        clean = _DONE[capture, guess, None][0] if (capture, guess, None) in _DONE else simulate_measurements(sc, guess)
        meas = clean if seed is None else _noisy(clean, seed)
        _DONE[key] = (meas, identify(sc, meas, guess, "nonlinear"))
    return _DONE[key]


def _verdict(seen) -> dict:
    return {n: "identifiable" if s else "not identifiable" for n, s in zip(NAMES, seen)}


def _noisy(clean: Measurements, seed: int) -> Measurements:
    rng = np.random.default_rng(seed)
    return Measurements(clean.t, clean.names, clean.values + rng.normal(0.0, SIGMA, clean.values.shape))


@pytest.mark.parametrize("capture", ["weld", "hinge", "pinv"])
def test_noise_free_the_estimate_is_the_truth_and_the_verdict_the_same_for_every_guess(sim1, capture):
    """Mass to 1e-6, every identifiable velocity component to 1e-5 of the speed; a hidden
    component (the spin, held at zero) restores the true velocity through the reported coupling
    (the other components shift by it per unit of the hidden one); and along that coupling the
    joints indeed do not move, while the spin alone moves them: what the fit says it cannot see,
    the simulated joints do not see."""
    sc = sim1.with_simulation(capture=capture)
    mass, twist = sc.satellite.mass, np.array(sc.psidot0)
    verdicts = []
    for guess in NOISE_FREE_GUESSES[capture]:
        meas, est = _estimate(sim1, capture, guess)
        verdicts.append(est.details["verdict"])
        assert abs(est.mass - mass) <= 1e-6 * mass, (guess, est.mass)
        assert est.marginal == ()
        hidden = [i for i, v in enumerate(est.velocity.values) if v is None]
        restored = np.array([0.0 if v is None else v for v in est.velocity.values])
        for h in hidden:
            for i, name in enumerate(est.velocity.observable):
                restored[i] += est.velocity.coupling.get(f"{name} per {NAMES[1 + h]}", 0.0) * twist[h]
            restored[h] = twist[h]
        assert np.abs(restored - twist).max() <= 1e-5 * np.linalg.norm(twist[:2]), (guess, restored)
        if hidden and guess == 2000.0:
            (h,) = hidden
            step = 0.05 * np.eye(3)[h]
            for i, name in enumerate(est.velocity.observable):
                step[i] += 0.05 * est.velocity.coupling.get(f"{name} per {NAMES[1 + h]}", 0.0)
            along = simulate_measurements(sc.with_satellite(velocity=twist + step), guess)
            alone = simulate_measurements(sc.with_satellite(velocity=twist + 0.05 * np.eye(3)[h]), guess)
            assert np.abs(along.values - meas.values).max() <= 1e-10
            assert np.abs(alone.values - meas.values).max() >= 1e-6
    assert all(v == _verdict(SEEN[capture]) for v in verdicts), verdicts


@pytest.mark.parametrize("capture", ["weld", "hinge", "pinv"])
def test_the_95_percent_intervals_hold_the_true_mass_95_percent_of_the_time(sim1, capture):
    """sigma = 0.005 rad, guesses 500-8000 kg, fixed seeds (36 fits weld, 12 hinge, 10 pinv): the
    number of intervals m +- 1.96 std that hold the true mass is within the 99.9 % range of
    Binomial(n, 0.95), and the normalised errors z = (m - m_true) / std have a mean square within
    the 99.8 % range of chi^2_n / n. At these n the bands catch a fit in a worse minimum (none of
    its intervals hold: hinge, guess 500 kg, before the second start) or a std wrong by a factor
    1.4 (weld) to 1.7 (hinge, pinv) either way, not a coverage of 90 %. Offline, 20-40 seeds per
    guess: weld 114/120, hinge 58/60, pinv 58/60 intervals held, z's spread 0.8-1.1."""
    sc = sim1.with_simulation(capture=capture)
    guesses, seeds = COVERAGE[capture]
    z = []
    for guess in guesses:
        for seed in range(seeds):
            est = _estimate(sim1, capture, guess, 1000 + seed)[1]
            assert est.details["verdict"] == _verdict(SEEN[capture]), (guess, seed)
            z.append((est.mass - sc.satellite.mass) / est.mass_std)
    z = np.array(z)
    n, covered = len(z), int(np.sum(np.abs(z) <= 1.96))
    assert covered >= binom.ppf(0.001, n, 0.95), (covered, n, z)
    assert chi2.ppf(0.001, n) <= np.sum(z**2) <= chi2.ppf(0.999, n), (np.mean(z**2), z)


def _starts(sc, meas, guess, capture):
    """The planar fit's own start (the linear estimate) and one at the guessed mass, the velocity
    from the rates read off the data (5.24) there."""
    control = controller_with_guess(sc, guess)
    rates = rates_at_impact(meas, meas.names)
    linear = _linear_start(sc, meas, guess, control, capture, rates, list(meas.names), 5)
    at_guess = np.array([guess, *(0.0 if v is None else v for v in retrieve_velocity(sc, guess, capture, rates).values)])
    return control, linear, at_guess


@pytest.mark.parametrize("capture, guess, noise", [("hinge", 2000.0, False), ("hinge", 2000.0, True),
                                                   ("pinv", 8000.0, False)])
def test_the_verdict_does_not_depend_on_the_start(sim1, capture, guess, noise):
    """Same data, two starts. At the guessed mass the controller is exact and the joints see the
    twist only through their two measured rates: there the hinge's spin is a null direction, which
    a verdict read at the start would report (it used to). The pinv spin, exactly unseen, used to
    come out identifiable from differences of runs at this guess (3e-5 of the largest singular
    value, at -1225 rad/s). Both starts: the same verdict, and the same minimum."""
    sc = sim1.with_simulation(capture=capture)
    meas = simulate_measurements(sc, guess)
    meas = _noisy(meas, 7) if noise else meas
    control, linear, at_guess = _starts(sc, meas, guess, capture)
    param = MassAndTwist.of(sc)
    if capture == "hinge":  # the start at the guessed mass does look different
        r, J = free_jacobian(OutputError(sc, meas, control, capture, param), at_guess, np.arange(4), 1e-6 * at_guess)
        assert structure(J * param.scale(sc, at_guess))[0] == [3]
    fits = [fit(sc, meas, control, capture, start, param) for start in (linear, at_guess)]
    assert fits[0].details["verdict"] == fits[1].details["verdict"] == _verdict(SEEN[capture])
    std = fits[0].std[0]
    assert abs(fits[0].theta[0] - fits[1].theta[0]) <= (0.5 * std if noise else 1e-6 * sc.satellite.mass)
    if not noise:
        assert all(abs(f.theta[0] - sc.satellite.mass) <= 1e-6 * sc.satellite.mass for f in fits)


def test_a_worse_minimum_is_caught_and_a_start_that_runs_away_is_survived(sim1):
    """Hinge capture, guess 500 kg: the fit of the whole record from the linear estimate lands at
    ~2217 kg, spinning at -0.7 rad/s, its residual a hundred times the noise -- a 95 % interval of
    +-12 kg that missed the truth by 60 of them in each of ten noise seeds. Its residual is not down to
    the data's noise, so the continuation in time runs from the same start and the lower minimum,
    the truth, wins. Guess 8000 kg, noise seed 1001: the closed loop runs away from the linear start
    (the whirl grows without bound); the fit goes on from the continuation and its interval holds
    the truth. The weld, down to the noise at once, pays for one start only."""
    truth = sim1.satellite.mass
    est = _estimate(sim1, "hinge", 500.0)[1]
    first, chosen = est.details["starts"]
    assert first["start"] == "linear estimate" and not first["chosen"] and chosen["chosen"]
    assert abs(first["mass"] - truth) > 0.1 * truth and first["residual_rms"] > 1e-3
    assert abs(est.mass - truth) <= 1e-6 * truth and est.details["residual_rms"] < 1e-6
    est = _estimate(sim1, "hinge", 8000.0, 1001)[1]  # a case of the coverage test
    assert "runs away" in est.details["starts"][0]["error"] and est.details["starts"][1]["chosen"]
    assert abs(est.mass - truth) <= 1.96 * est.mass_std
    weld = _estimate(sim1, "weld", 500.0, 1003)[1]
    assert len(weld.details["starts"]) == 1 and weld.details["residual_rms"] <= 1.1 * SIGMA


def test_a_right_guess_hides_the_hinge_spin_and_a_nearly_right_one_leaves_it_marginal(sim1):
    """The hinge's spin shows in the joints through the controller's error: with the true mass in
    the controller (3000 kg) the arm's motion is the exact closed loop's, whatever the satellite
    spins, and the spin is not identifiable (no number); a gram off (3000.001 kg) its singular value
    sits inside the margin band (~4e-7 of the largest), and the spin is marginal: a number, not
    observable, named in `marginal`, in the JSON and the note."""
    sc = sim1.with_simulation(capture="hinge")
    exact = identify(sc, simulate_measurements(sc, 3000.0), 3000.0, "nonlinear")
    assert exact.satellite_velocity[2] is None and exact.details["verdict"]["theta_O_dot"] == "not identifiable"
    assert abs(exact.mass - 3000.0) <= 1e-6 * 3000.0
    near = identify(sc, simulate_measurements(sc, 3000.001), 3000.001, "nonlinear")
    assert near.marginal == ("theta_O_dot",) and near.details["verdict"]["theta_O_dot"] == "marginal"
    assert near.satellite_velocity[2] is not None and near.velocity.std[2] is not None
    assert near.velocity.observable["theta_O_dot"] is False and "marginal" in near.velocity.note
    out = near.to_dict()
    assert out["marginal"] == ["theta_O_dot"] and out["observable"]["theta_O_dot"] is False
    assert abs(near.mass - 3000.0) <= 1e-6 * 3000.0
