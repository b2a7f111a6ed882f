"""Joint limits as the URDF states them: the Panda's published limits, none where a file has none."""

import numpy as np

import vmscap


def test_panda_limits_are_its_urdf_s():
    lim = vmscap.Scenario.load(vmscap.models_dir() / "scenarios" / "panda_capture.toml").vms.joint_limits()
    # Franka's datasheet (and example-robot-data's panda.urdf): joint 4 in [-3.0718, -0.0698] rad,
    # 87 N m on joints 1-4 and 12 N m on 5-7, 2.175 / 2.61 rad/s
    assert lim.names[3] == "panda_joint4"
    assert (lim.lower[3], lim.upper[3]) == (-3.0718, -0.0698)
    assert list(lim.effort) == [87.0] * 4 + [12.0] * 3
    assert list(lim.velocity) == [2.175] * 4 + [2.61] * 3


def test_no_limit_is_infinite_not_a_big_number():
    for name in ("space_robot_capture.toml", "thesis_sim1.toml"):
        lim = vmscap.Scenario.load(vmscap.models_dir() / "scenarios" / name).vms.joint_limits()
        assert np.all(np.isinf(lim.effort)) and np.all(np.isinf(lim.upper)) and np.all(lim.lower == -np.inf)
        assert all(v is None for v in lim.to_dict()["effort"])
