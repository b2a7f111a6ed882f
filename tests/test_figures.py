"""Every figure function draws the axes and lines it should; `vmscap reproduce` writes an index
whose every file exists."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from conftest import SCENARIOS

import vmscap
from vmscap import figures
from vmscap.cli import main
from vmscap.config import ControlSpec


@pytest.fixture
def drawn(monkeypatch):
    """Capture each figure before it is saved: (number of visible axes, lines per axes)."""
    seen = []
    save = figures.save_png

    def spy(fig, path):
        axes = [ax for ax in fig.axes if ax.get_visible()]
        seen.append((len(axes), [len(ax.get_lines()) for ax in axes]))
        return save(fig, path)

    monkeypatch.setattr(figures, "save_png", spy)
    return seen


@pytest.fixture(scope="module")
def runs(sim1):
    free = sim1.simulate(duration=2.0, output_step=0.1)
    ctl = [sim1.simulate(duration=2.0, output_step=0.1, control=ControlSpec(actuated=("theta0", "q1", "q2"), damping_ratio=x))
           for x in (0.5, 1.0)]
    return sim1, free, ctl


def _png(figure, path):
    """A figure function returns its figure and writes a PNG where told."""
    from matplotlib.figure import Figure

    assert isinstance(figure, Figure)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_figure_functions(runs, drawn, tmp_path):
    sc, free, ctl = runs
    _png(figures.plot_coordinates(free, tmp_path / "a.png"), tmp_path / "a.png")
    assert drawn[-1] == (5, [1] * 5)
    _png(figures.plot_coordinates(ctl, tmp_path / "b.png", ["0.5", "1"]), tmp_path / "b.png")
    assert drawn[-1] == (5, [2] * 5)
    _png(figures.plot_torques(ctl, tmp_path / "c.png"), tmp_path / "c.png")
    assert drawn[-1] == (3, [2] * 3)
    _png(figures.plot_configuration(sc.system, [free, ctl[0]], tmp_path / "d.png"), tmp_path / "d.png")
    assert drawn[-1][0] == 2 and all(n == 5 for n in drawn[-1][1])  # arm and centre, twice, and the path
    t = np.linspace(0, 1, 11)
    panels = {"a": {"x": t, "y": t**2}, "b": {"x": t}, "c": {"z": -t}}
    _png(figures.plot_curves(t, panels, tmp_path / "e.png", "y", "T"), tmp_path / "e.png")
    assert drawn[-1] == (3, [2, 1, 1])
    series = {"m": [1, 2, 3], "n": [3, 2, 1]}
    _png(figures.plot_versus_guess([1, 2, 3], series, tmp_path / "f.png", "y", "T", reference=2), tmp_path / "f.png")
    assert drawn[-1] == (1, [3])


class _Bar:
    """A progress bar that counts what it hears."""

    def __init__(self, total, quiet, desc):
        self.total, self.n, self.desc = total, 0, desc

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def update(self, k=1):
        self.n += k


def test_reproduce_writes_every_indexed_file(tmp_path, capsys, monkeypatch):
    import vmscap.cli as cli

    bars = []
    monkeypatch.setattr(cli, "progress_bar", lambda *a: bars.append(_Bar(*a)) or bars[-1])
    out = tmp_path / "rep"
    code = main(["reproduce", "--out", str(out), "--json", "--quiet"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0
    (bar,) = bars
    assert bar.desc == "reproduce" and bar.n == bar.total > 28  # the bar runs to its end, not past it
    index = (out / "index.md").read_text()
    linked = re.findall(r"\]\(([^)]+)\)", index)
    assert len(set(linked)) >= 28
    for name in linked:
        assert (out / name).is_file() and (out / name).stat().st_size > 500, name
    for number in ("4.1", "4.2", "4.3", "4.5", "4.6", "5.2", "5.3", "6.2", "6.3", "6.4", "6.9", "6.10", "6.11",
                   "6.12", "C.1", "C.2"):
        assert f"Fig. {number} |" in index
    assert data["max_deviation"] <= 1e-3
    assert all(p in data["files"] for p in (str(out / "index.md"), str(out / "table_6_1.csv")))


# --- 3D results in physical units ---------------------------------------------------------------


@pytest.fixture(scope="module")
def space_run(robot):
    return robot, robot.simulate(duration=3.0, output_step=0.05)


def _panel(fig, words):
    """The one visible axes whose y label holds `words`."""
    (ax,) = [ax for ax in fig.axes if ax.get_visible() and words in ax.get_ylabel()]
    return ax


def _ydata(ax):
    return np.column_stack([line.get_ydata() for line in ax.get_lines()])


def _same_angle(a, b):
    """Angles equal up to whole turns (an unwrapped line may start on another branch)."""
    return np.abs(np.angle(np.exp(1j * (np.asarray(a) - np.asarray(b))))).max()


def test_space_coordinates_are_three_panels_in_units(space_run):
    from scipy.spatial.transform import Rotation

    _, traj = space_run
    fig = figures.plot_coordinates(traj)
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert len(axes) == 3  # base position, base attitude, joints: not 14 stacked panels
    width, height = fig.get_size_inches() * 120
    assert height < 1000 and width < 1100
    labels = [ax.get_ylabel() for ax in axes]
    assert all("[-]" not in label and "q" not in label for label in labels)
    assert ["[m]" in labels[0], "[deg]" in labels[1], "[deg]" in labels[2]] == [True] * 3
    # the attitude panel: roll, pitch, yaw of R(0)^T R(t), computed here by scipy from the quaternions
    quats = traj.vms_position[:, 3:7]  # x, y, z, w: scipy's order too
    relative = Rotation.from_quat(quats[0]).inv() * Rotation.from_quat(quats)
    yaw_pitch_roll = relative.as_euler("ZYX")
    drawn = np.radians(_ydata(_panel(fig, "attitude")))
    assert drawn.shape == (len(traj.t), 3)
    assert _same_angle(drawn, yaw_pitch_roll[:, ::-1]) < 1e-9
    assert np.ptp(drawn, axis=0).max() > np.radians(1)  # it moves: the test compares something
    joints = np.radians(_ydata(_panel(fig, "joint")))
    assert joints == pytest.approx(traj.vms_position[:, 7:] - traj.vms_position[0, 7:], abs=1e-12)
    position = _ydata(_panel(fig, "position"))
    assert position == pytest.approx(traj.vms_position[:, :3] - traj.vms_position[0, :3], abs=1e-12)


def test_roll_pitch_yaw_unwraps_a_tumble():
    from scipy.spatial.transform import Rotation

    t = np.linspace(0, 10, 400)
    angles = np.column_stack([0.9 * t, 0.3 * np.sin(t), -0.7 * t])  # roll and yaw past several turns
    R = Rotation.from_euler("ZYX", angles[:, ::-1]).as_matrix()
    got = figures.roll_pitch_yaw(R)
    assert got == pytest.approx(angles, abs=1e-9)  # continuous lines, the very angles


def test_satellite_figure_shows_its_attitude_and_rates(space_run):
    from scipy.spatial.transform import Rotation

    _, traj = space_run
    fig = figures.plot_satellite(traj)
    assert len([ax for ax in fig.axes if ax.get_visible()]) == 4
    attitude = np.radians(_ydata(_panel(fig, "attitude [deg]")))
    truth = Rotation.from_quat(traj.satellite_position[:, 3:7]).as_euler("ZYX")[:, ::-1]
    assert _same_angle(attitude, truth) < 1e-9
    rates = np.radians(_ydata(_panel(fig, "angular velocity")))
    assert rates == pytest.approx(traj.satellite_twist[:, 3:6], abs=1e-12)
    assert _ydata(_panel(fig, "velocity [m/s]")) == pytest.approx(traj.satellite_twist[:, :3], abs=1e-15)
    assert _ydata(_panel(fig, "position [m]")) == pytest.approx(traj.satellite_position[:, :3], abs=1e-15)


def test_energy_and_momenta_figure(space_run):
    _, traj = space_run
    fig = figures.plot_energy_momentum(traj)
    assert _ydata(_panel(fig, "kinetic energy [J]"))[:, 0] == pytest.approx(traj.kinetic_energy, rel=1e-15)
    linear = _ydata(_panel(fig, "linear momentum"))
    angular = _ydata(_panel(fig, "angular momentum"))
    assert linear == pytest.approx(traj.linear_momentum - traj.linear_momentum[0], abs=1e-15)
    assert angular == pytest.approx(traj.angular_momentum - traj.angular_momentum[0], abs=1e-15)
    # free-floating: the arm's torques are internal, so the drawn changes are the integrator's error
    assert np.abs(angular).max() < 1e-6 * np.abs(traj.angular_momentum[0]).max()
    assert "[N s]" in _panel(fig, "linear momentum").get_ylabel()
    assert "[N m s]" in _panel(fig, "angular momentum").get_ylabel()


def test_end_effector_path_is_the_frame_pinocchio_places(space_run):
    import pinocchio as pin

    sc, traj = space_run
    fig = figures.plot_end_effector_path(traj)
    ax3d = [ax for ax in fig.axes if ax.name == "3d"][0]
    line = ax3d.get_lines()[0]
    xs, ys, zs = line.get_data_3d()
    model = sc.system.pinocchio_model
    data = model.createData()
    frame = model.getFrameId(sc.vms.pinocchio_model.frames[sc.vms.ee_frame].name)
    truth = []
    for q in np.hstack([traj.vms_position, traj.satellite_position]):
        pin.framesForwardKinematics(model, data, q)
        truth.append(data.oMf[frame].translation.copy())
    truth = np.array(truth)
    assert np.column_stack([xs, ys, zs]) == pytest.approx(truth, abs=1e-12)
    assert np.ptp(truth, axis=0).max() > 0.01  # the grasp moves: not a point
    (ax_t,) = [ax for ax in fig.axes if ax.name != "3d"]
    assert "[m]" in ax_t.get_ylabel() and "[s]" in ax_t.get_xlabel()
    assert _ydata(ax_t) == pytest.approx(truth - truth[0], abs=1e-12)
    assert [ax3d.get_xlabel(), ax3d.get_ylabel(), ax3d.get_zlabel()] == ["x [m]", "y [m]", "z [m]"]


def test_space_torques_in_one_panel(space_run):
    _, traj = space_run
    fig = figures.plot_torques(traj)
    (ax,) = [ax for ax in fig.axes if ax.get_visible()]
    assert ax.get_ylabel() == "joint torque [N m]"
    assert _ydata(ax) == pytest.approx(traj.torque, abs=0)


def test_readme_shows_its_figures_and_names_what_simulate_writes():
    from conftest import ROOT

    readme = (ROOT / "README.md").read_text()
    images = re.findall(r"!\[[^\]]+\]\(([^)]+\.png)\)", readme)
    assert any("space_robot" in i for i in images) and any("thesis_sim1" in i for i in images)
    for image in images:
        data = (ROOT / image).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) < 200_000, image  # small copies
    for name in (*figures.SIMULATION_FIGURES, "coordinates.png", "torques.png", "trajectory.json"):
        assert f"`{name}`" in readme, name


def test_readme_figures_script_makes_every_image_the_readme_shows(tmp_path):
    import runpy

    from conftest import ROOT

    script = runpy.run_path(str(ROOT / "scripts" / "readme_figures.py"))
    written = {p.name for p in script["main"](tmp_path)}
    shown = {name.rsplit("/", 1)[-1] for name in re.findall(r"\(docs/figures/([^)]+\.png)\)", (ROOT / "README.md").read_text())}
    assert shown == written


def test_joint_angles_of_a_cos_sin_joint(space_run):
    """A continuous joint that Pinocchio holds as (cos, sin) is drawn as its angle."""
    from dataclasses import replace

    _, traj = space_run
    theta = np.linspace(0.0, 9.0, len(traj.t))  # past pi: unwrapped, one line
    P = np.column_stack([traj.vms_position[:, :8], np.cos(theta), np.sin(theta), traj.vms_position[:, 9:]])

    class Source:
        def vms(self):
            return P, traj.vms_velocity

    names = (*traj.coordinate_names[:8], "joint2_cos", "joint2_sin", *traj.coordinate_names[9:])
    cont = replace(traj, source=Source(), coordinate_names=names)
    got_names, angles = figures.joint_angles(cont)
    assert got_names == traj.velocity_names[6:]
    assert angles[:, 1] == pytest.approx(theta, abs=1e-12)
    assert angles[:, 0] == pytest.approx(traj.vms_position[:, 7], abs=0)


def test_flexible_simulate_writes_the_tip_deflections(tmp_path, capsys):
    """`simulate --out` on flexible links draws each link's tip deflection: the numbers the
    captured tree's own frames give (`elastic.tip_deflections` on it, as `reproduce` computes them)."""
    from vmscap.elastic import tip_deflections

    scenario = SCENARIOS / "thesis_sim1_flexible.toml"
    out = tmp_path / "flex"
    assert main(["simulate", str(scenario), "--duration", "0.5", "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    assert (out / "deflection.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    sc = vmscap.Scenario.load(scenario).with_simulation(duration=0.5)
    traj, run = sc.simulate(), sc.run()
    fig = figures.plot_tip_deflections(traj)
    drawn = np.column_stack([ax.get_lines()[0].get_ydata() for ax in fig.axes])
    truth = 1e3 * np.array([tip_deflections(run.model.tree, q) for q in run.q])
    assert drawn == pytest.approx(truth, abs=1e-9) and np.abs(truth).max() > 1.0  # mm, and it vibrates
    assert all("[mm]" in ax.get_ylabel() for ax in fig.axes)
