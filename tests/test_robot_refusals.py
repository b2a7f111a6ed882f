"""Whole-robot URDFs and arms that cannot work are refused in one line before any C++ call
(exit 2), each class of #23's model-layer cases once: frames fixed in the world, mimic joints,
massless bodies, names that clash (joints of the VMS and the satellite, the hinge, the base box,
trajectory CSV columns), joints vmscap has no coordinates for."""

from __future__ import annotations

import pytest
from conftest import ROOT, SCENARIOS, assert_one_line_error

from vmscap.cli import main

MODELS = ROOT / "models"
ROBOT = (MODELS / "space_robot.urdf").read_text()


def whole_robot(tmp_path, urdf: str | None = None, change=("", "")) -> str:
    """The space robot's scenario, its URDF `urdf` (default: the shipped one), `change` made to it."""
    path = MODELS / "space_robot.urdf"
    if urdf is not None:
        path = tmp_path / "robot.urdf"
        path.write_text(urdf)
    text = (SCENARIOS / "space_robot_capture.toml").read_text().replace('"../space_robot.urdf"', f'"{path}"')
    text = text.replace('"../', f'"{MODELS}/')
    assert change[0] in text
    scenario = tmp_path / "case.toml"
    scenario.write_text(text.replace(change[0], change[1]))
    return str(scenario)


def refused(capsys, scenario: str, words, command="impact"):
    code = main([command, scenario])
    assert_one_line_error(code, *capsys.readouterr(), words)


def without_inertial(text: str, link: str) -> str:
    start = text.index(f'<link name="{link}">')
    end = text.index("</inertial>", start) + len("</inertial>")
    return text[:start] + f'<link name="{link}">' + text[end:]


@pytest.mark.parametrize("key, old", [("satellite.grapple_frame", 'grapple_frame = "grapple"'),
                                      ("vms.ee_frame", 'ee_frame = "end_effector"')])
def test_universe_is_no_frame_of_a_body(tmp_path, capsys, key, old):
    new = old.split("=")[0] + '= "universe"'
    refused(capsys, whole_robot(tmp_path, change=(old, new)), [f"{key} = 'universe'", "fixed in the world"])


def test_the_arm_is_mounted_on_the_free_floating_base(tmp_path, capsys):
    text = (SCENARIOS / "panda_capture.toml").read_text().replace('"../', f'"{MODELS}/')
    path = tmp_path / "case.toml"
    path.write_text(text.replace('mount_frame = "spacecraft"', 'mount_frame = "universe"'))
    refused(capsys, str(path), ["vms.mount_frame = 'universe'", "not a body of the free-floating base"])


def test_mimic_joints_are_refused_by_name(tmp_path, capsys):
    urdf = ROBOT.replace('<parent link="link4"/><child link="link5"/>',
                         '<parent link="link4"/><child link="link5"/><mimic joint="joint4"/>')
    refused(capsys, whole_robot(tmp_path, urdf), ["robot.urdf", "'joint5' mimics 'joint4'", "<mimic>"])


@pytest.mark.parametrize("link, words", [
    ("link7", ["link 'link7'", "no mass or inertia about joint 'joint7'"]),  # before the end-effector: NaN
    ("spacecraft", ["mass matrix is singular", "link 'spacecraft' has no mass"]),  # the root: LinAlgError
])
def test_massless_bodies_the_dynamics_need_are_refused(tmp_path, capsys, link, words):
    refused(capsys, whole_robot(tmp_path, without_inertial(ROBOT, link)), ["robot.urdf", *words], "simulate")


@pytest.mark.parametrize("joint, capture, words", [
    ("satellite_root", "weld", ["joint 'satellite_root'", "the satellite's joint"]),
    ("ball", "hinge", ["joint 'ball'", "the hinge's"]),
])
def test_joint_names_vmscap_gives_the_satellite_or_the_hinge(tmp_path, capsys, joint, capture, words):
    urdf = ROBOT.replace('"joint3"', f'"{joint}"')
    scenario = whole_robot(tmp_path, urdf, ('capture = "weld"', f'capture = "{capture}"'))
    refused(capsys, scenario, ["robot.urdf", *words], "simulate")


@pytest.mark.parametrize("name, words", [
    ("t", ["joint 't'", "columns would be named 't'"]),
    ("spacecraft_x", ["joint 'spacecraft_x'", "columns would be named 'spacecraft_x'"]),
    ("x_O", ["joint 'x_O'", "columns would be named 'x_O'"]),
    ("a,b", ["joint 'a,b'", "cannot hold that name"]),
])
def test_joint_names_that_would_collide_as_csv_columns(tmp_path, capsys, name, words):
    refused(capsys, whole_robot(tmp_path, ROBOT.replace('"joint1"', f'"{name}"')), ["robot.urdf", *words])


def test_a_floating_joint_inside_the_arm_is_refused(tmp_path, capsys):
    """A floating joint inside a URDF has no place in vmscap's state (its own error once asked for
    12 numbers, then broke on them)."""
    arm = ROBOT.replace('<joint name="joint4" type="revolute">', '<joint name="joint4" type="floating">')
    (tmp_path / "arm.urdf").write_text(arm)
    text = (SCENARIOS / "panda_capture.toml").read_text().replace('"../', f'"{MODELS}/')
    text = text.replace('arm = "example-robot-data:panda"', f'arm = "{tmp_path / "arm.urdf"}"')
    text = text.replace('ee_frame = "panda_hand_tcp"', 'ee_frame = "end_effector"')
    text = text.replace("arm_position = [0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.785]", "arm_position = [0.0] * 12")
    path = tmp_path / "case.toml"
    path.write_text(text.replace("arm_position = [0.0] * 12", "arm_position = [" + ", ".join(["0.0"] * 12) + "]"))
    refused(capsys, str(path), ["arm.urdf", "'joint4' is a free-flyer joint", "revolute, continuous, prismatic"])


def test_an_arm_link_named_as_the_base_box(tmp_path, capsys):
    (tmp_path / "arm.urdf").write_text(ROBOT)  # its root link is `spacecraft`, as the box's
    text = (SCENARIOS / "panda_capture.toml").read_text().replace('"../', f'"{MODELS}/')
    text = text.replace('arm = "example-robot-data:panda"', f'arm = "{tmp_path / "arm.urdf"}"')
    text = text.replace('ee_frame = "panda_hand_tcp"', 'ee_frame = "end_effector"')
    path = tmp_path / "case.toml"
    path.write_text(text.replace("arm_position = [0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.785]", ""))
    refused(capsys, str(path), ["vms.arm", "'spacecraft' is a name of the base box's"])


def test_a_robot_data_arm_on_its_own_free_flyer_must_lock_it(tmp_path, capsys):
    text = (SCENARIOS / "panda_capture.toml").read_text().replace('"../', f'"{MODELS}/')
    text = text.replace('arm = "example-robot-data:panda"', 'arm = "example-robot-data:so100"\nlock = []')
    text = text.replace('ee_frame = "panda_hand_tcp"', 'ee_frame = "gripper"')
    path = tmp_path / "case.toml"
    path.write_text(text.replace("arm_position = [0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.785]", ""))
    refused(capsys, str(path), ["vms.arm", "'root_joint' is a free-flyer joint", "vms.lock"])


def test_a_robot_data_mimic_joint_left_free_is_refused(tmp_path, capsys):
    """The Panda's second finger mimics the first (its URDF says so; robot-data's loader drops the
    <mimic>): unlocked, it would move on its own."""
    text = (SCENARIOS / "panda_capture.toml").read_text().replace('"../', f'"{MODELS}/')
    text = text.replace('arm = "example-robot-data:panda"', 'arm = "example-robot-data:panda"\nlock = []')
    path = tmp_path / "case.toml"
    path.write_text(text)
    refused(capsys, str(path), ["panda.urdf", "'panda_finger_joint2' mimics 'panda_finger_joint1'", "vms.lock"])


@pytest.mark.parametrize("limit, words", [
    ('lower="1" upper="-1" effort="10" velocity="1"', ["'joint2'", 'lower="1"', 'upper="-1"']),
    # urdfdom's own refusals, in one line too
    ('lower="-1" upper="1" effort="-10" velocity="1"', ["cannot load the VMS URDF"]),
    ('lower="-1" upper="1" effort="10" velocity="nan"', ["cannot load the VMS URDF"]),
])
def test_limits_no_law_could_read_are_refused(tmp_path, capsys, limit, words):
    old = '<axis xyz="0 0 1"/>\n  </joint>\n  <link name="link3">'
    assert old in ROBOT
    urdf = ROBOT.replace(old, old.replace("</joint>", f"<limit {limit}/></joint>"))
    refused(capsys, whole_robot(tmp_path, urdf), ["robot.urdf", *words])
