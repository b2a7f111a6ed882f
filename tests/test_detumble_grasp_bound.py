"""The 7-DoF space robot rigidised under a bound on the grasp moment (3 N m; joints +-50 N m, so that
the grasp, not the joints, limits): Aghili 2009's closed form.

Independent truth: the grasp is the only load on the satellite, so its angular momentum about its own
centre of mass changes at the grasp moment's rate (Euler's law, d h_s / dt = n_c): with |n_c| <= tau_b
no plan changes it by Delta h in less than |Delta h| / tau_b. Delta h is taken from the re-simulated
motion itself (the satellite's R I R^T omega at the start and at rest), not from the planner; the
minimum time found must come within 1 % of that bound, with the bound holding at every sample.
"""

from __future__ import annotations

import numpy as np
import pytest

from vmscap.detumble.stack import Stack

TAU_B = 3.0


@pytest.fixture(scope="module")
def bounded(robot):
    return robot, robot.detumble("optimal", joint_torque_limit=50.0, grasp_moment_limit=TAU_B)


def test_the_grasp_moment_bound_holds_at_every_sample(bounded):
    _, result = bounded
    moment = np.linalg.norm(np.vstack([result.grasp[:, 3:], result.grasp_end[:, 3:]]), axis=1)
    assert moment.max() <= TAU_B * 1.01


def test_rigidised_within_one_per_cent_of_the_momentum_change_over_the_bound(bounded):
    sc, result = bounded
    stack = Stack(sc.captured("weld"), sc.vms, sc.spec.actuation)
    h0 = stack.satellite_angular_momentum(result.q[0], result.v[0])
    i = int(np.searchsorted(result.t, result.time_to_rest - 1e-12))
    hT = stack.satellite_angular_momentum(result.q[i], result.v[i])
    lower_bound = np.linalg.norm(hT - h0) / TAU_B
    assert result.time_to_rest >= lower_bound * (1 - 1e-3)  # no plan beats Euler's law (up to sampling)
    assert result.time_to_rest <= lower_bound * 1.01
    assert np.abs(result.v[-1, result.arm_v]).max() <= result.tolerance
