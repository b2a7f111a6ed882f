"""The arms of example-robot-data that vmscap has checked, as robot_descriptions keeps its list: a
frozen registry of what works, with what a scenario needs to name (the end-effector frame, the
joints to lock), and the reason for each arm that does not.

An "ok" arm loads on the [base] box, impacts with 6D momentum conserved to round-off and simulates
10 s after the capture (`tests/test_registry.py` checks each, on the installed robot data); a
refused one is refused by `vms.arm` with its reason. `vms.arm = "example-robot-data:NAME"` takes
the entry's `ee_frame` and `lock` when the scenario names none. Robots outside the registry are
still tried (with an `ee_frame` of the user's): the registry is what is known, not a fence.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

OK = "ok"


@dataclass(frozen=True)
class RobotEntry:
    """One arm: `dof` joints after locking `lock`, their kinds (`model.joints.joint_kind`, in
    tree order), the default end-effector frame, the link bolted to the spacecraft at `vms.mount`
    (`mount`), the robot-data file (relative to its `robots` folder), and "ok" or "refused: why"."""

    name: str
    dof: int
    joints: tuple[str, ...]
    ee_frame: str
    mount: str
    urdf: str
    status: str = OK
    lock: tuple[str, ...] | None = None  # None: every joint named *finger* (vmscap's default)

    @property
    def ok(self) -> bool:
        return self.status == OK

    @property
    def joint_types(self) -> str:
        """The kinds with their counts, in order of first appearance: "4 revolute, 3 continuous"."""
        kinds = dict.fromkeys(self.joints)
        return ", ".join(f"{self.joints.count(k)} {k}" for k in kinds)

    def to_dict(self) -> dict:
        out = asdict(self)
        out["joints"] = list(self.joints)
        out["lock"] = None if self.lock is None else list(self.lock)
        out["joint_types"] = self.joint_types
        return out


_R = "revolute"
_C = "continuous"


def _ur(name: str, urdf: str, status: str = OK) -> RobotEntry:
    """A Universal Robots arm: six revolute joints, the tool flange `tool0`."""
    return RobotEntry(name, 6, (_R,) * 6, "tool0", "base_link", f"ur_description/urdf/{urdf}", status)


#: Checked with example-robot-data 5.0 (the version its loaders pin) and Pinocchio 4.1.
REGISTRY: tuple[RobotEntry, ...] = (
    RobotEntry("panda", 7, (_R,) * 7, "panda_hand_tcp", "panda_link0", "panda_description/urdf/panda.urdf"),
    _ur("ur3", "ur5_robot.urdf",
        "refused: example-robot-data's ur3 loads ur5_robot.urdf, a UR5; use ur3_limited or ur3_gripper"),
    _ur("ur3_limited", "ur3_joint_limited_robot.urdf"),
    _ur("ur3_gripper", "ur3_gripper.urdf"),
    _ur("ur5", "ur5_robot.urdf"),
    _ur("ur5_limited", "ur5_joint_limited_robot.urdf"),
    _ur("ur5_gripper", "ur5_gripper.urdf"),
    _ur("ur10", "ur10_robot.urdf"),
    _ur("ur10_limited", "ur10_joint_limited_robot.urdf"),
    RobotEntry("kinova", 6, (_C, _R, _R, _C, _R, _C), "j2s6s200_end_effector", "base",
               "kinova_description/robots/kinova.urdf"),
    RobotEntry("z1", 6, (_R,) * 6, "gripperStator", "link00", "z1_description/urdf/z1.urdf", lock=("jointGripper",)),
    RobotEntry("xarm7", 7, (_R,) * 7, "link_eef", "link_base", "xarm_description/urdf/xarm7.urdf"),
    RobotEntry("bravo7_no_ee", 6, (_C, _R, _R, _C, _R, _C), "end_effector_ball", "link1",
               "bravo7_description/urdf/bravo7_no_ee.urdf"),
    RobotEntry("bravo7_gripper", 6, (_C, _R, _R, _C, _R, _C), "grasping_poing", "link1",
               "bravo7_description/urdf/bravo7_gripper.urdf"),
    RobotEntry("talos_arm", 6, (_R,) * 6, "gripper_left_base_link", "arm_left_1_link",
               "talos_data/robots/talos_left_arm.urdf", lock=("gripper_left_joint",)),
    # example-robot-data loads the SO arms on a free-flyer of their own: locked, the arm is bolted
    # at its root; so100's gripper joint shares its link's name, which Pinocchio's
    # buildReducedModel cannot lock: it stays a joint, the fixed jaw the end-effector
    RobotEntry("so100", 6, (_R,) * 6, "gripper", "base", "so_arm_description/urdf/so100.urdf", lock=("root_joint",)),
    RobotEntry("so101", 5, (_R,) * 5, "gripper_frame_link", "base_link", "so_arm_description/urdf/so101.urdf",
               lock=("root_joint", "gripper")),
    RobotEntry("asr_twodof", 2, (_R,) * 2, "Tip", "ground", "asr_twodof_description/urdf/TwoDofs.urdf"),
    RobotEntry("iiwa", 0, (), "", "", "", status="refused: not in the installed example-robot-data"),
)

_BY_NAME = {entry.name: entry for entry in REGISTRY}


def robot_entry(name: str) -> RobotEntry | None:
    """The registry's entry of a robot-data name, None for a robot it has not checked."""
    return _BY_NAME.get(name)


def working_arms() -> tuple[str, ...]:
    """The names of the arms that work, in the registry's order."""
    return tuple(entry.name for entry in REGISTRY if entry.ok)


def markdown_table() -> str:
    """The README's table of robots, rendered from the registry."""
    rows = ["| robot | DoF | joints | default `ee_frame` | status |", "| --- | --- | --- | --- | --- |"]
    for entry in REGISTRY:
        known = bool(entry.joints)  # a robot that does not load has nothing to show
        rows.append(f"| `{entry.name}` | {entry.dof if known else '-'} | {entry.joint_types if known else '-'} | "
                    f"{f'`{entry.ee_frame}`' if known else '-'} | {entry.status} |")
    return "\n".join(rows)
