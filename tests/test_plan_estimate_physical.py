"""The pose estimator's inertia is physical by construction, and it says when the poses leave it
undetermined: every inertia its steps reach is a rigid body's (checked on the principal moments,
not on the parametrisation's own second-moment matrix); the steps' Jacobian against central
differences; a short window gives a physical estimate with a large sigma that covers the truth, or
a NotConverged error, never a silent unconverged fit."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

import vmscap
from vmscap.errors import NotConverged
from vmscap.plan.measure import simulate_poses
from vmscap.plan.tumble import ratios_of, shape_of

est = importlib.import_module("vmscap.plan.estimate")  # the module: vmscap.plan.estimate is the function


def _is_rigid_body(J: np.ndarray) -> bool:
    """Principal moments positive and each at most the sum of the other two (a body's mass lies
    somewhere: I_1 + I_2 >= I_3, cyclic)."""
    m = np.linalg.eigvalsh(0.5 * (J + J.T))
    return bool(m[0] > 0 and m[0] + m[1] >= m[2] * (1 - 1e-12))


def test_every_step_of_the_fit_lands_on_a_rigid_body():
    rng = np.random.default_rng(5)
    ratios = np.array([1.0, 1.0, 0.0, 0.0, 0.0])  # the sphere the fit starts from
    landed = 0
    for _ in range(300):  # a random walk of the fit's steps, some long
        step = est._retract(np.r_[np.zeros(6), ratios, np.zeros(9)], np.r_[np.zeros(6), rng.normal(0.0, 0.7, 5), np.zeros(9)])
        if not np.all(np.isfinite(step[6:11])):
            continue  # a step the fit rejects (exp overflowed, or onto the edge to round-off)
        ratios, landed = step[6:11], landed + 1
        assert _is_rigid_body(shape_of(ratios)), ratios
    assert landed >= 200  # the walk did walk
    # the truth, strictly inside, is reached: its own ratios at a zero step
    J = np.array([[5.0, -0.3, 0.1], [-0.3, 4.0, 0.2], [0.1, 0.2, 3.0]])
    assert np.max(np.abs(est.retract_ratios(ratios_of(J), np.zeros(5)) - ratios_of(J))) <= 1e-14


def test_the_steps_jacobian_against_central_differences():
    ratios = ratios_of(np.array([[5.0, -0.3, 0.1], [-0.3, 4.0, 0.2], [0.1, 0.2, 3.0]]))
    h = 1e-6
    numeric = np.stack([(est.retract_ratios(ratios, h * e) - est.retract_ratios(ratios, -h * e)) / (2 * h)
                        for e in np.eye(5)], axis=1)
    assert np.max(np.abs(est._ratios_chain(ratios) - numeric)) <= 1e-8


@pytest.mark.parametrize("seed", [2, 3])
def test_a_short_window_gives_a_physical_estimate_with_a_large_sigma(robot, seed):
    """10 s of poses (a sixth of the tumble's nutation): the ratios are weakly determined. The
    estimate is a rigid body's, its sigma is large (above 0.15 for every ratio: the 60 s NEES case's
    are a tenth of that), and the truth lies within 3 sigma of it."""
    fit = vmscap.plan.estimate(simulate_poses(robot, (0.0, 10.0), rate=10.0, noise=(0.002, 0.001), seed=seed))
    truth = ratios_of(robot.satellite.inertia.rotational)
    std = np.sqrt(np.diag(fit.ratios_covariance))
    assert _is_rigid_body(fit.state.inertia)
    assert np.all(std > 0.15), std
    assert np.all(np.abs(fit.ratios - truth) <= 3 * std), (fit.ratios, truth, std)


def test_a_fit_that_does_not_converge_says_so(robot):
    """Seed 0 of the same short window: the fit runs towards a degenerate inertia and does not meet
    its tolerance in MAX_ITERATIONS: NotConverged (exit 3), naming the residual, and saying that
    the poses fix the twist (sigma ~3e-4, as the converged seeds' above) but not the ratios."""
    with pytest.raises(NotConverged, match="did not converge.*residual") as error:
        vmscap.plan.estimate(simulate_poses(robot, (0.0, 10.0), rate=10.0, noise=(0.002, 0.001), seed=0))
    assert "the poses determine the twist but not the inertia ratios" in str(error.value)
