"""The registry of robot-data arms (`vmscap.model.registry`) holds on the installed robot data.

Each arm listed "ok" loads on a 2 t box without `ee_frame` (the registry's default), with the DoF
and joint kinds its URDF file states (read here with ElementTree), impacts with 6D momentum
conserved to round-off, and moves freely for 10 s after the capture conserving energy and momentum
(no torque acts). Each refused one is refused in one line with its reason.
"""

from __future__ import annotations

import json
import warnings
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROOT, assert_one_line_error

import vmscap
from vmscap.cli import main
from vmscap.errors import NearSingularWarning, ScenarioError
from vmscap.model.registry import REGISTRY, markdown_table, robot_entry, working_arms
from vmscap.paths import robot_data_roots

START, END = "<!-- robots:start -->", "<!-- robots:end -->"


def scenario(tmp_path, arm: str, extra: str = "") -> str:
    path = tmp_path / "arm.toml"
    path.write_text(f"""[base]
mass = 2000.0
size = [1.0, 1.0, 1.0]
[vms]
arm = "example-robot-data:{arm}"
mount = [0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 1.0]
{extra}
[satellite]
urdf = "{ROOT / 'models' / 'satellite_box.urdf'}"
grapple_frame = "grapple"
[initial]
satellite_twist = [0.05, -0.02, 0.01, 0.02, 0.05, 0.03]
[simulation]
capture = "weld"
""")
    return str(path)


def urdf_joints(entry) -> dict[str, str]:
    """{joint: URDF type} of the entry's file, movable joints only, as the file states them."""
    path = next(root / entry.urdf for root in robot_data_roots() if (root / entry.urdf).is_file())
    return {j.get("name"): j.get("type") for j in ET.parse(path).getroot().iter("joint")
            if j.get("type") not in ("fixed", None) and j.find("mimic") is None}


@pytest.mark.parametrize("name", working_arms())
def test_every_ok_arm_loads_impacts_and_moves(name, tmp_path):
    entry = robot_entry(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NearSingularWarning)  # robot-data's q0 of a UR is stretched out
        sc = vmscap.Scenario.load(scenario(tmp_path, name))
        arm = sc.vms.arm_joints
        assert len(arm) == entry.dof
        stated = urdf_joints(entry)
        assert [stated[j] for j in arm] == list(entry.joints)
        model = sc.vms.pinocchio_model
        ee = model.frames[sc.vms.ee_frame]  # a link, even where a joint shares its name (z1's gripperStator)
        assert ee.name == entry.ee_frame and ee.type == pin.FrameType.BODY
        mount = model.getFrameId(entry.mount, pin.FrameType.BODY)
        assert mount < model.nframes and model.frames[mount].parentJoint == 1  # bolted to the spacecraft

        hit = sc.impact("weld")
        before = np.concatenate([hit.linear_momentum.before, hit.angular_momentum.before])
        after = np.concatenate([hit.linear_momentum.after, hit.angular_momentum.after])
        assert np.abs(after - before).max() <= 1e-12 * np.abs(before).max()

        traj = sc.simulate("weld", 10.0, control=False)
    assert traj.t[-1] == 10.0 and np.all(np.isfinite(traj.q))
    energy = traj.kinetic_energy
    momentum = np.hstack([traj.linear_momentum, traj.angular_momentum])
    drift = np.abs(momentum - momentum[0]).max() / np.abs(momentum[0]).max()
    print(f"{name}: impact 6D momentum {np.abs(after - before).max() / np.abs(before).max():.1e}, 10 s energy "
          f"{abs(energy[-1] - energy[0]) / energy[0]:.1e}, momentum {drift:.1e}")
    assert abs(energy[-1] - energy[0]) <= 1e-8 * energy[0]
    assert np.abs(momentum - momentum[0]).max() <= 1e-8 * np.abs(momentum[0]).max()


@pytest.mark.parametrize("entry", [e for e in REGISTRY if not e.ok], ids=lambda e: e.name)
def test_a_refused_arm_is_refused_with_its_reason(entry, tmp_path):
    with pytest.raises(ScenarioError) as info:
        vmscap.Scenario.load(scenario(tmp_path, entry.name))
    text = str(info.value)
    assert "vms.arm" in text and entry.status in text and entry.urdf in text and "\n" not in text


def test_the_suggestions_name_only_arms_that_work(tmp_path, capsys):
    code = main(["impact", scenario(tmp_path, "nosuchbot")])
    out, err = capsys.readouterr()
    assert_one_line_error(code, out, err, ["vms.arm", "no such robot", "panda", "kinova"])
    suggested = err.split("arms that work: ")[1].split(" (")[0].strip().split(", ")
    assert suggested == list(working_arms()) and "iiwa" not in suggested and "ur3" not in suggested


def test_an_arm_outside_the_registry_needs_its_ee_frame(tmp_path, capsys):
    code = main(["impact", scenario(tmp_path, "double_pendulum")])
    assert_one_line_error(code, *capsys.readouterr(), ["vms.ee_frame", "missing", "registry"])


def test_vmscap_robots_lists_the_registry(capsys):
    assert main(["robots", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["robots"]
    assert [r["name"] for r in rows] == [e.name for e in REGISTRY]
    for row, entry in zip(rows, REGISTRY):
        assert (row["dof"], row["joint_types"], row["ee_frame"], row["status"]) == (
            entry.dof, entry.joint_types, entry.ee_frame, entry.status)
    assert main(["robots"]) == 0
    text = capsys.readouterr().out
    assert all(e.name in text for e in REGISTRY) and "refused" in text


def test_the_readme_table_is_the_registry():
    readme = (ROOT / "README.md").read_text()
    shown = readme[readme.index(START) + len(START):readme.index(END)].strip()
    assert shown == markdown_table(), "run: python scripts/robots_table.py --write"
    assert len(shown.splitlines()) == len(REGISTRY) + 2


@pytest.mark.parametrize("name", ["kinova", "so100"])  # an SRDF posture and continuous joints; a free-flyer
def test_vmscap_loads_robot_data_as_its_own_loader_does(name):
    """vmscap's loader (no collision geometry) against `example_robot_data.load`: the same model,
    reference posture and visual geometry."""
    import example_robot_data

    from vmscap.model.robots import _load_robot_data

    model, visual, q0 = _load_robot_data(name)
    robot = example_robot_data.load(name)
    assert np.array_equal(q0, robot.q0) and model.nq == robot.model.nq
    assert [f.name for f in model.frames] == [f.name for f in robot.model.frames]
    assert [g.name for g in visual.geometryObjects] == [g.name for g in robot.visual_model.geometryObjects]
    M, M_ref = (pin.crba(m, m.createData(), q0) for m in (model, robot.model))
    assert np.array_equal(M, M_ref)
