"""Joint limits as the URDF states them: the Panda's published limits, none where a file has none."""

from pathlib import Path

import numpy as np
import pytest

import vmscap
from vmscap.cli import main


def test_panda_limits_are_its_urdf_s(panda):
    lim = panda.vms.joint_limits()
    # Franka's datasheet (and example-robot-data's panda.urdf): joint 4 in [-3.0718, -0.0698] rad,
    # 87 N m on joints 1-4 and 12 N m on 5-7, 2.175 / 2.61 rad/s
    assert lim.names[3] == "panda_joint4"
    assert (lim.lower[3], lim.upper[3]) == (-3.0718, -0.0698)
    assert list(lim.effort) == [87.0] * 4 + [12.0] * 3
    assert list(lim.velocity) == [2.175] * 4 + [2.61] * 3


def test_no_limit_is_infinite_not_a_big_number(robot, sim1):
    for sc in (robot, sim1):
        lim = sc.vms.joint_limits()
        assert np.all(np.isinf(lim.effort)) and np.all(np.isinf(lim.upper)) and np.all(lim.lower == -np.inf)
        assert all(v is None for v in lim.to_dict()["effort"])


# --- position limits at the start -----------------------------------------------------------------

PANDA = vmscap.models_dir() / "scenarios" / "panda_capture.toml"
PANDA_START = "arm_position = [0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.785]"


def panda_at(tmp_path, arm_position, extra: str = "") -> Path:
    """The shipped Panda case with another arm configuration at the capture (and more TOML)."""
    text = PANDA.read_text()
    assert PANDA_START in text
    text = text.replace(PANDA_START, f"arm_position = {list(arm_position)!r}")
    text = text.replace('urdf = "../satellite_box.urdf"', f'urdf = "{PANDA.parent.parent / "satellite_box.urdf"}"')
    path = tmp_path / "panda_case.toml"
    path.write_text(text + extra)
    return path


@pytest.mark.parametrize("joint, value, side, words", [(3, 0.1, "upper", "above its upper limit -0.0698"),
                                                        (5, -0.1, "lower", "below its lower limit -0.0175")])
def test_a_start_beyond_a_limit_is_refused_in_one_line(tmp_path, capsys, joint, value, side, words):
    """Franka's datasheet: joint 4 in [-3.0718, -0.0698] rad, joint 6 in [-0.0175, 3.7525] rad."""
    q = [0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.785]
    q[joint] = value
    path = panda_at(tmp_path, q)
    sc = vmscap.Scenario.load(path)  # loading is fine: the limits bind where the motion starts
    for entry in (sc.impact, sc.simulate):
        with pytest.raises(vmscap.ScenarioError, match=f"panda_joint{joint + 1}' is {words}"):
            entry()
    out_dir = tmp_path / "out"
    for argv in (["impact"], ["simulate", "--out", str(out_dir)], ["identify", "--json"]):
        code = main([argv[0], str(path), *argv[1:]])
        out, err = capsys.readouterr()
        assert code == 2 and out == ""
        assert err == (f"vmscap: error: {path}: initial.arm_position[{joint}] = {value!r}: joint "
                       f"'panda_joint{joint + 1}' is {words} (the URDF's <limit {side}>)\n")
    assert not out_dir.exists() or not any(out_dir.iterdir())


def test_a_start_on_a_limit_runs(tmp_path):
    """On the limit is within it: joint 4 at its upper limit -0.0698 rad."""
    sc = vmscap.Scenario.load(panda_at(tmp_path, [0.0, -0.3, 0.0, -0.0698, 0.0, 1.8, 0.785]))
    assert np.isfinite(sc.impact().energy_loss)


def test_a_planar_start_beyond_a_limit_stops_every_identification(tmp_path, write_scenario, capsys):
    """q2 = pi/2 at the capture (Table 4.2) beyond an upper limit of 1.5 rad: the linearised methods
    on a data file, which simulate nothing, are refused too."""
    text = (vmscap.models_dir() / "vms_planar.urdf").read_text()
    head, q2 = text.split('<joint name="q2"')
    urdf = tmp_path / "vms_q2_limited.urdf"
    urdf.write_text(head + '<joint name="q2"' + q2.replace('upper="1e6"', 'upper="1.5"', 1))
    path = write_scenario(vms=urdf, capture="pinv", extra='[control]\nactuated = ["theta0", "q1", "q2"]\n')
    data = vmscap.models_dir() / "data" / "thesis_sim1_measured.csv"
    for method in ("coupled-continuous", "mass-fit"):
        code = main(["identify", str(path), "--data", str(data), "--guess-mass", "2000", "--method", method])
        out, err = capsys.readouterr()
        assert code == 2 and out == ""
        assert err == (f"vmscap: error: {path}: initial.vms_position[4] = 1.5707963267948966: joint 'q2' is above "
                       "its upper limit 1.5 (the URDF's <limit upper>)\n")
