"""Shared fixtures: the shipped thesis scenarios and writers for scenarios and URDFs of other VMSs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from oracles import Params

import vmscap

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "models" / "scenarios"


# The shipped scenarios, loaded once a session: a Scenario is frozen (its `with_*` variants are new
# objects), and a robot's meshes make a load cost 1.5-2 s (the Panda, the UR5).


def _shipped(name: str, file: str, doc: str):
    """A session fixture `name` loading the shipped scenario `file`."""
    def load():
        return vmscap.Scenario.load(SCENARIOS / file)

    load.__doc__ = doc
    return pytest.fixture(scope="session", name=name)(load)


sim1 = _shipped("sim1", "thesis_sim1.toml", "The thesis's Simulation 1 (planar).")
sim2 = _shipped("sim2", "thesis_sim2.toml", "The thesis's Simulation 2 (planar).")
robot = _shipped("robot", "space_robot_capture.toml", "The 7-DoF space robot and its box satellite.")
vyas = _shipped("vyas", "vyas_detumble.toml", "Vyas et al. 2022's planar chaser and target.")
panda = _shipped("panda", "panda_capture.toml", "The Panda on its spacecraft.")
ur5 = _shipped("ur5", "ur5_capture.toml", "The UR5 on its spacecraft.")


def vms_urdf(k: Params) -> str:
    """A planar VMS URDF with other lengths and masses (same structure as the thesis's)."""
    rod = lambda m, l: (  # noqa: E731
        f'<inertial><origin xyz="{l / 2} 0 0"/><mass value="{m}"/>'
        f'<inertia ixx="0" ixy="0" ixz="0" iyy="{m * l * l / 12}" iyz="0" izz="{m * l * l / 12}"/></inertial>'
    )
    lim = '<limit lower="-1e6" upper="1e6" effort="1" velocity="1"/>'
    return f"""<?xml version="1.0"?>
<robot name="other_vms">
  <link name="world"/><link name="bx"/><link name="by"/>
  <link name="base"><inertial><origin xyz="0 0 0"/><mass value="{k.mb}"/>
    <inertia ixx="{k.mb * k.r**2 / 4}" ixy="0" ixz="0" iyy="{k.mb * k.r**2 / 4}" iyz="0" izz="{k.mb * k.r**2 / 2}"/></inertial></link>
  <link name="a1">{rod(k.m1, k.l1)}</link>
  <link name="a2">{rod(k.m2, k.l2)}</link>
  <link name="tip"/>
  <joint name="x_b" type="prismatic"><parent link="world"/><child link="bx"/><axis xyz="1 0 0"/>{lim}</joint>
  <joint name="y_b" type="prismatic"><parent link="bx"/><child link="by"/><axis xyz="0 1 0"/>{lim}</joint>
  <joint name="theta0" type="revolute"><parent link="by"/><child link="base"/><axis xyz="0 0 1"/>{lim}</joint>
  <joint name="q1" type="revolute"><parent link="base"/><child link="a1"/><axis xyz="0 0 1"/>{lim}</joint>
  <joint name="q2" type="revolute"><parent link="a1"/><child link="a2"/><origin xyz="{k.l1} 0 0"/><axis xyz="0 0 1"/>{lim}</joint>
  <joint name="tip_fixed" type="fixed"><parent link="a2"/><child link="tip"/><origin xyz="{k.l2} 0 0"/></joint>
</robot>
"""


def scenario_text(vms_urdf_path, sat_urdf_path, *, mass=3000.0, radius=0.12, gamma=0.5, ee="ee",
                  p0=(4.0, 2.0, np.pi / 2, 0.0, np.pi / 2), v_sat=(1.0, 0.0, 0.01), capture="weld", extra="") -> str:
    return f"""
[vms]
urdf = "{vms_urdf_path}"
ee_frame = "{ee}"
[satellite]
urdf = "{sat_urdf_path}"
mass = {mass!r}
radius = {radius!r}
contact_angle = {gamma!r}
[initial]
vms_position = {list(map(float, p0))}
satellite_velocity = {list(map(float, v_sat))}
[simulation]
capture = "{capture}"
{extra}
"""


@pytest.fixture
def write_scenario(tmp_path):
    """Write a scenario (pointing at the shipped URDFs unless told otherwise) and return its path."""

    def write(name="case.toml", vms=None, sat=None, **kw) -> Path:
        vms = vms or (ROOT / "models" / "vms_planar.urdf")
        sat = sat or (ROOT / "models" / "satellite_disk.urdf")
        path = tmp_path / name
        path.write_text(scenario_text(vms, sat, **kw))
        return path

    return write


def assert_one_line_error(code, out, err, words, expected_code=2):
    """A user error: nothing on stdout, one error line on stderr holding every word, the exit code.
    (Warnings, such as a near-singular configuration's, may come before it on lines of their own.)"""
    assert code == expected_code, err
    assert out == ""
    lines = [ln for ln in err.strip().splitlines() if not ln.startswith("vmscap: warning:")]
    assert len(lines) == 1, err
    for word in words:
        assert word in lines[0], (word, lines[0])
