"""The Python API's boundary: every public function and constructor checks its arguments and
refuses a bad one with vmscap's own one-line error (never numpy's, Python's or Pinocchio's), and
what it accepts gives physics that holds (momentum through the impact, states at the times asked)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SCENARIOS

from vmscap import BodyInertia, Scenario, UserError
from vmscap.errors import VmscapError
from vmscap.trajectory import read_csv

NAN = float("nan")
GOOD = BodyInertia(3000.0, np.zeros(3), np.diag([21.6, 21.6, 21.6]))


def refused(call, *words):
    """`call()` raises a vmscap user error of one line holding each of `words`."""
    with pytest.raises(UserError) as info:
        call()
    text = str(info.value)
    assert len(text.splitlines()) == 1, text
    assert "Traceback" not in text and "pinocchio" not in text.lower(), text
    for word in words:
        assert word in text, (word, text)
    return text


# (name, call on the planar thesis scenario, words the message must hold)
BAD_ARGUMENTS = [
    ("times out of order", lambda sc: sc.run(times=[0, 2, 1]), ("times", "increasing")),
    ("times NaN", lambda sc: sc.run(times=[0, NAN]), ("times", "finite")),
    ("times negative", lambda sc: sc.run(times=[-1, 0, 1]), ("times", "[0,")),
    ("times a matrix", lambda sc: sc.run(times=[[0, 1]]), ("times",)),
    ("times a string", lambda sc: sc.run(times="0,1"), ("times",)),
    ("times empty", lambda sc: sc.run(times=[]), ("times", "at least one")),
    ("times beyond the duration cap", lambda sc: sc.run(times=[0, 1e300]), ("times",)),
    ("budget negative", lambda sc: sc.run(times=[0, 1], budget=-1), ("budget",)),
    ("budget a string", lambda sc: sc.run(times=[0, 1], budget="x"), ("budget",)),
    ("duration a string", lambda sc: sc.simulate(duration="x"), ("duration",)),
    ("duration NaN", lambda sc: sc.simulate(duration=NAN), ("duration", "finite")),
    ("duration an array", lambda sc: sc.simulate(duration=np.array([1.0])), ("duration",)),
    ("duration of 5001 digits", lambda sc: sc.simulate(duration=10**5000), ("duration", "5001 digits")),
    ("an unknown setting", lambda sc: sc.simulate(foo=1), ("foo", "unknown")),
    ("control a string", lambda sc: sc.simulate(duration=0.1, control="x"), ("control",)),
    ("progress not a function", lambda sc: sc.simulate(duration=0.1, progress=5), ("progress",)),
    ("desired a scalar", lambda sc: sc.simulate(duration=0.1, control=True, desired=5), ("desired",)),
    ("desired returning a scalar", lambda sc: sc.simulate(duration=0.1, control=True, desired=lambda t: 5),
     ("desired",)),
    ("desired of the wrong size", lambda sc: sc.simulate(
        duration=0.1, control=True, desired=lambda t: (np.zeros(3), np.zeros(3), np.zeros(3))), ("desired", "2")),
    ("desired without a controller", lambda sc: sc.simulate(duration=0.1, control=False, desired=lambda t: 0),
     ("desired", "no controller")),
    ("desired_position a scalar", lambda sc: sc.with_control(desired_position=5), ("desired_position",)),
    ("kp of 5001 digits", lambda sc: sc.with_control(kp=10**5000), ("kp", "5001 digits")),
    ("satellite mass a string", lambda sc: sc.with_satellite(mass="x"), ("mass",)),
    ("satellite mass NaN", lambda sc: sc.with_satellite(mass=NAN), ("mass", "finite")),
    ("satellite mass negative", lambda sc: sc.with_satellite(mass=-1.0), ("mass", "> 0")),
    ("satellite velocity short", lambda sc: sc.with_satellite(velocity=[1.0, 2.0]), ("velocity", "3 numbers")),
    ("satellite velocity a string", lambda sc: sc.with_satellite(velocity="ab"), ("velocity",)),
    ("satellite velocity beyond light work", lambda sc: sc.with_satellite(velocity=[1e300, 0, 0]), ("velocity",)),
    ("satellite inertia not an inertia", lambda sc: sc.with_satellite(inertia=5), ("inertia", "BodyInertia")),
    ("satellite inertia not positive definite", lambda sc: sc.with_satellite(
        inertia=BodyInertia(3000.0, np.zeros(3), -np.eye(3))), ("inertia", "positive definite")),
    ("satellite inertia no rigid body's", lambda sc: sc.with_satellite(
        inertia=BodyInertia(3000.0, np.zeros(3), np.diag([1.0, 1.0, 5.0]))), ("inertia", "triangle")),
    ("guessed mass negative", lambda sc: sc.guessed(-1.0), ("mass",)),
    ("configuration short", lambda sc: sc.at_configuration([1.0, 2.0]), ("vms_position", "5 numbers")),
    ("configuration NaN", lambda sc: sc.at_configuration([0, 0, 0, NAN, 0]), ("vms_position", "finite")),
    ("Jacobian configuration short", lambda sc: sc.generalized_jacobian([1.0]), ("q_vms",)),
    ("restitution a string", lambda sc: sc.impact(restitution="x"), ("restitution",)),
    ("capture unknown", lambda sc: sc.captured("x"), ("capture",)),
    ("controller of no plant", lambda sc: sc.controller(5), ("plant",)),
    ("actuated of no spec", lambda sc: sc.actuated("x"), ("control",)),
    ("load of a number", lambda sc: Scenario.load(5), ("path",)),
    ("labels not a dict", lambda sc: sc.with_simulation(labels=5, duration=1.0), ("labels",)),
    ("control labels not a dict", lambda sc: sc.with_control(labels=5, kp=1.0), ("labels",)),
    ("trajectory CSV of a number", lambda sc: read_csv(5, sc), ("path",)),
    ("trajectory CSV of no scenario", lambda sc: read_csv(SCENARIOS / "thesis_sim1.toml", 5), ("scenario",)),
    ("load of a name holding NUL", lambda sc: Scenario.load("a\x00.toml"), ("path", "NUL")),
    ("BodyInertia mass a string", lambda sc: BodyInertia("x", np.zeros(3), np.eye(3)), ("mass",)),
    ("BodyInertia mass NaN", lambda sc: BodyInertia(NAN, np.zeros(3), np.eye(3)), ("mass", "finite")),
    ("BodyInertia com short", lambda sc: BodyInertia(1.0, np.zeros(2), np.eye(3)), ("com", "3 numbers")),
    ("BodyInertia tensor a string", lambda sc: BodyInertia(1.0, np.zeros(3), "abc"), ("rotational",)),
    ("BodyInertia tensor infinite", lambda sc: BodyInertia(1.0, np.zeros(3), np.diag([1.0, 1.0, np.inf])),
     ("rotational", "finite")),
    ("scaled to a negative mass", lambda sc: GOOD.scaled_to(-1.0), ("mass",)),
]


@pytest.mark.parametrize("call, words", [c[1:] for c in BAD_ARGUMENTS], ids=[c[0] for c in BAD_ARGUMENTS])
def test_bad_arguments_are_one_line_vmscap_errors(sim1, call, words):
    refused(lambda: call(sim1), *words)


@pytest.fixture(scope="module")
def short(sim1):
    return sim1.simulate(duration=0.1, output_step=0.05, control=False)


BAD_OUTPUTS = [
    ("CSV to a number", lambda traj: traj.to_csv(5), ("path",)),
    ("plot with an unknown option", lambda traj: traj.plot(foo=1), ("foo", "unknown option")),
    ("plot with labels not strings", lambda traj: traj.plot(labels=True), ("labels", "one string")),
    ("plot with a title not a string", lambda traj: traj.plot(title=5), ("title",)),
    ("CSV to a name holding NUL", lambda traj: traj.to_csv("a\x00b.csv"), ("path", "NUL")),
    ("torques of a free run", lambda traj: traj.plot_torques(), ("no torques",)),
    ("replay to a number", lambda traj: traj.replay(5), ("path",)),
    ("replay with a title not a string", lambda traj: traj.replay("x.html", title=5), ("title",)),
]


@pytest.mark.parametrize("call, words", [c[1:] for c in BAD_OUTPUTS], ids=[c[0] for c in BAD_OUTPUTS])
def test_bad_output_arguments_are_one_line_vmscap_errors(short, call, words, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    refused(lambda: call(short), *words)
    assert list(tmp_path.iterdir()) == []  # a refusal writes nothing


def test_a_zero_quaternion_is_refused_in_space():
    sc = Scenario.load(SCENARIOS / "thesis_sim1_3d.toml")
    q = sc.p0.copy()
    q[sc.vms.base_q.start + 3: sc.vms.base_q.start + 7] = 0.0  # the base's (qx, qy, qz, qw)
    refused(lambda: sc.at_configuration(q), "vms_position", "unit quaternion")
    refused(lambda: sc.generalized_jacobian(q), "q_vms", "unit quaternion")


def test_what_the_boundary_accepts_holds_its_physics(sim1):
    """Numpy scalars and arrays are numbers and vectors; the states come at the times asked, in
    order, and a physical inertia set through the API keeps momentum through the impact."""
    run = sim1.run(times=np.array([0.0, 0.5, 1.0]), control=False, duration=np.int64(1))
    np.testing.assert_array_equal(run.t, [0.0, 0.5, 1.0])
    # the same instant reached on a finer grid: the state is that time's, not a neighbour's
    fine = sim1.run(times=np.linspace(0.0, 1.0, 11), control=False)
    np.testing.assert_allclose(run.q[1], fine.q[5], rtol=0, atol=1e-8)
    sc = sim1.with_satellite(mass=np.float32(2500.0), velocity=np.array([0.5, -0.2, 0.01]))
    assert sc.satellite.mass == 2500.0
    sc = sc.with_satellite(inertia=GOOD)
    hit = sc.impact()
    before, after = hit.linear_momentum.before, hit.linear_momentum.after
    np.testing.assert_allclose(after, before, rtol=0, atol=1e-9 * np.abs(before).max())
    traj = sc.simulate(duration=0.2, output_step=0.1, control=True,
                       desired=lambda t: (sc.p0[3:5], np.zeros(2), np.zeros(2)))
    assert np.all(np.isfinite(traj.kinetic_energy))
    momentum = traj.linear_momentum
    np.testing.assert_allclose(momentum, np.broadcast_to(momentum[0], momentum.shape), rtol=0,
                               atol=1e-6 * np.abs(momentum[0]).max())


def test_the_fit_may_still_pass_through_inertias_no_body_has(sim1):
    """A fit's trial step (`trial_satellite`) may hold an inertia outside the triangle inequality
    (refused through `with_satellite`): the dynamics are defined there."""
    odd = BodyInertia(3000.0, np.zeros(3), np.diag([1.0, 1.0, 5.0]))
    hit = sim1.trial_satellite(inertia=odd).impact()
    assert np.all(np.isfinite(hit.velocity))
    with pytest.raises(VmscapError):
        sim1.trial_satellite(inertia=BodyInertia(3000.0, np.zeros(3), np.eye(3)), velocity=[NAN, 0, 0])


def test_scenario_files_with_huge_integers_and_scalar_vectors(tmp_path, capsys):
    """The earlier campaign's leftovers, from a file: a 5001-digit integer and a scalar
    desired_position are one-line refusals (exit 2), not internal errors."""
    from vmscap.cli import main

    text = (SCENARIOS / "thesis_sim1_control.toml").read_text().replace('"../', f'"{SCENARIOS.parent}/')
    for line, word in (("desired_position = 5", "desired_position"), ("guess_mass = " + "9" * 5001, "4300 digits")):
        path = tmp_path / "s.toml"
        path.write_text(text.replace("[control]", "[control]\n" + line, 1))
        assert main(["impact", str(path)]) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and word in err and "Traceback" not in err, err
