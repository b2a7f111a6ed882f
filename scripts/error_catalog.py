"""The catalogue of bad inputs: each input, the one-line message vmscap prints, the exit code.

    python scripts/error_catalog.py            # print the table
    python scripts/error_catalog.py --write    # refresh it in README.md (between the markers)

Exit codes: 2 for user errors, 3 for "not identifiable", 1 for internal errors only.
`tests/test_catalog.py` checks that the README's table is what the tool says today.
"""

from __future__ import annotations

import contextlib
import fcntl
import io
import os
import re
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "models"
SIM1 = (MODELS / "scenarios" / "thesis_sim1_control.toml").read_text().replace('"../', f'"{MODELS}/')
CSV_OK = "t,q1,q2\n" + "".join(f"{0.01 * k:.2f},{0.001 * k:.4f},{-0.001 * k:.4f}\n" for k in range(40))
START, END = "<!-- error-catalog:start -->", "<!-- error-catalog:end -->"

URDF = (MODELS / "vms_planar.urdf").read_text()
ON_ARM = SIM1.replace(f'"{MODELS}/vms_planar.urdf"', '"arm.urdf"')  # the scenario, its VMS URDF in the folder
SWEEP = f'scenario = "{MODELS}/scenarios/thesis_sim1_control.toml"\n[grid]\nmass = [2500.0]\n'
CYLINDER = '<geometry><cylinder radius="0.05" length="5.59"/></geometry>'
LIMIT = '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/>'


SPACE = (MODELS / "scenarios" / "space_robot_capture.toml").read_text().replace('"../', f'"{MODELS}/')
ROBOT = (MODELS / "space_robot.urdf").read_text()
ON_ROBOT = SPACE.replace(f'"{MODELS}/space_robot.urdf"', '"robot.urdf"')  # its whole-robot URDF in the folder


def chain(n: int) -> str:
    return ('<robot name="chain">' + "".join(f'<link name="l{i}"/>' for i in range(n + 1)) + "".join(
        f'<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/>{LIMIT}</joint>'
        for i in range(n)) + "</robot>")


def arm(text: str):
    """Setup: the folder's arm.urdf holds `text`."""
    return lambda folder: (folder / "arm.urdf").write_text(text)


def robot(text: str):
    """Setup: the folder's robot.urdf (a whole space robot) holds `text`."""
    return lambda folder: (folder / "robot.urdf").write_text(text)


def without_inertial(text: str, link: str) -> str:
    start = text.index(f'<link name="{link}">')
    return text[:start] + f'<link name="{link}">' + text[text.index("</inertial>", start) + len("</inertial>"):]


def fifo(name: str):
    return lambda folder: os.mkfifo(folder / name)


def symlink_loop(folder: Path) -> None:
    (folder / "a.toml").symlink_to(folder / "b.toml")
    (folder / "b.toml").symlink_to(folder / "a.toml")


def sweep_running(folder: Path) -> None:
    """Setup: a sweep (this process, standing in for it) holds the folder's lock."""
    (folder / "out").mkdir()
    fd = os.open(folder / "out" / ".lock", os.O_RDWR | os.O_CREAT)
    os.write(fd, f"{os.getpid()}\n".encode())
    fcntl.flock(fd, fcntl.LOCK_EX)
    _HELD.append(fd)


_HELD: list[int] = []

# (what is wrong, scenario text or None for the shipped one, data CSV text or None, command-line
# arguments[, setup(folder)]); "{dir}/" in the arguments is the case's temporary folder
CASES = [
    ("satellite mass negative", SIM1.replace("mass = 3000.0", "mass = -5.0"), None, ["impact"]),
    ("satellite mass not a number", SIM1.replace("mass = 3000.0", 'mass = "heavy"'), None, ["impact"]),
    ("satellite mass NaN", SIM1.replace("mass = 3000.0", "mass = nan"), None, ["impact"]),
    ("radius zero", SIM1.replace("radius = 0.12", "radius = 0.0"), None, ["impact"]),
    ("restitution above 1", SIM1.replace("restitution = 0.0", "restitution = 1.5"), None, ["impact"]),
    ("pinv with restitution", SIM1.replace('capture = "weld"', 'capture = "pinv"').replace("restitution = 0.0", "restitution = 0.5"), None, ["impact"]),
    ("unknown capture model", SIM1.replace('capture = "weld"', 'capture = "glue"'), None, ["impact"]),
    ("unknown key", SIM1.replace("mass = 3000.0", "mass = 3000.0\ncolour = 1"), None, ["impact"]),
    ("unknown section", SIM1 + "\n[gravity]\ng = 9.81\n", None, ["impact"]),
    ("vector of the wrong length", SIM1.replace("vms_position = [4.0, 2.0, ", "vms_position = ["), None, ["impact"]),
    ("missing key", SIM1.replace("satellite_velocity", "#satellite_velocity"), None, ["impact"]),
    ("invalid TOML", SIM1.replace("[vms]", "[vms"), None, ["impact"]),
    ("URDF missing", SIM1.replace("vms_planar.urdf", "nowhere.urdf"), None, ["impact"]),
    ("a file named as the URDF that is none", SIM1.replace(f'"{MODELS}/vms_planar.urdf"', '"/etc/passwd"'), None, ["impact"]),
    ("end-effector frame missing", SIM1.replace('ee_frame = "ee"', 'ee_frame = "gripper"'), None, ["impact"]),
    ("satellite not touching the end-effector", SIM1.replace("satellite_velocity = [1.0, 0.0, 0.01]", "satellite_velocity = [1.0, 0.0, 0.01]\nsatellite_position = [0.0, 0.0, 0.0]"), None, ["impact"]),
    ("unknown actuated coordinate", SIM1.replace('actuated = ["theta0", "q1", "q2"]', 'actuated = ["theta0", "elbow"]'), None, ["simulate"]),
    ("every coordinate actuated", SIM1.replace('actuated = ["theta0", "q1", "q2"]', 'actuated = ["x_b", "y_b", "theta0", "q1", "q2"]'), None, ["simulate"]),
    ("K_p not positive", None, None, ["simulate", "--kp", "0"]),
    ("damping ratio negative", None, None, ["simulate", "--damping-ratio", "-0.5"]),
    ("guessed mass not positive", None, None, ["identify", "--guess-mass", "-3"]),
    ("restitution option out of range", None, None, ["impact", "--restitution", "2"]),
    ("duration not positive", None, None, ["simulate", "--duration", "0"]),
    ("data CSV without header", None, CSV_OK.split("\n", 1)[1], ["identify", "--guess-mass", "2000"]),
    ("data CSV time not increasing", None, CSV_OK.replace("0.02,", "0.005,", 1), ["identify", "--guess-mass", "2000"]),
    ("data CSV with NaN", None, CSV_OK.replace("0.0030,", "nan,", 1), ["identify", "--guess-mass", "2000"]),
    ("data CSV too short", None, "".join(CSV_OK.splitlines(True)[:6]), ["identify", "--guess-mass", "2000"]),
    ("URDF with a loop (a link with two parents)", ON_ARM, None, ["impact"], arm(URDF.replace(
        "</robot>", f'<joint name="back" type="revolute"><parent link="link2"/><child link="link1"/>{LIMIT}</joint></robot>'))),
    ("URDF chain of 10 000 links", ON_ARM, None, ["impact"], arm(chain(10_000))),
    ("URDF link of negative mass", ON_ARM, None, ["impact"], arm(URDF.replace('<mass value="300.0"/>', '<mass value="-300.0"/>', 1))),
    ("URDF inertia not positive", ON_ARM, None, ["impact"], arm(URDF.replace('iyy="781.2025" iyz="0" izz="781.2025"', 'iyy="-781.2025" iyz="0" izz="781.2025"', 1))),
    ("mesh outside the allowed folders (XML namespace)", ON_ARM, None, ["impact"], arm(URDF.replace(
        "<robot name=", '<robot xmlns="urn:x" name=').replace(CYLINDER, '<geometry><mesh filename="/etc/passwd"/></geometry>', 1))),
    ("mesh is a FIFO", ON_ARM, None, ["impact"], lambda folder: (arm(URDF.replace(
        CYLINDER, '<geometry><mesh filename="pipe.obj"/></geometry>', 1))(folder), fifo("pipe.obj")(folder))),
    ("URDF with a DTD (entities)", ON_ARM, None, ["impact"], arm(URDF.replace(
        "<robot name=", '<!DOCTYPE robot [<!ENTITY m "/etc/passwd">]><robot name='))),
    ("flexible links in 5000 segments", SIM1.replace("[control]", '[flexible]\nmodel = "segments"\nsegments = 5000\n\n[control]'),
     None, ["impact"]),
    ("scenario is a FIFO", None, None, ["impact", "{dir}/pipe.toml"], fifo("pipe.toml")),
    ("scenario is a device", None, None, ["impact", "/dev/zero"]),
    ("scenario in a symbolic link loop", None, None, ["impact", "{dir}/a.toml"], symlink_loop),
    ("scenario name of 5000 characters", None, None, ["impact", "x" * 5000 + ".toml"]),
    ("key with a newline", SIM1.replace("mass = 3000.0", 'mass = 3000.0\n"colour\\nvmscap: error: forged" = 1'), None, ["impact"]),
    ("data CSV is a directory", None, None, ["identify", "--guess-mass", "2000", "--data", "{dir}/data.csv"],
     lambda folder: (folder / "data.csv").mkdir()),
    ("--out under /proc", None, None, ["simulate", "--out", "/proc/vmscap"]),
    ("a trajectory with neither its scenario nor its trajectory.json", None, None,
     ["replay", "{dir}/run.csv", "--out", "{dir}/run.html"],
     lambda folder: (folder / "run.csv").write_text("t,spacecraft_x\n0,0\n1,0\n")),
    ("--allow-path not a folder", None, None, ["impact", "--allow-path", "/etc/passwd"]),
    ("sweep on a folder another sweep holds", SWEEP, None, ["sweep", "--out", "{dir}/out"], sweep_running),
    ("sweep with --workers 0", SWEEP, None, ["sweep", "--out", "{dir}/out", "--workers", "0"]),
    ("sweep with a scheduler address of another scheme", SWEEP, None, ["sweep", "--out", "{dir}/out", "--scheduler", "http://localhost:8786"]),
    ("satellite mass beyond floating point", SIM1.replace("mass = 3000.0", "mass = 1e308"), None, ["impact"]),
    ("satellite velocity of 1e300", SIM1.replace("satellite_velocity = [1.0, 0.0, 0.01]", "satellite_velocity = [1e300, 0.0, 0.01]"), None, ["impact"]),
    ("tolerance looser than 1e-3", SIM1.replace("duration = 10.0", "duration = 10.0\nrtol = 1e300"), None, ["simulate"]),
    ("a time grid of 1e11 samples", SIM1.replace("duration = 10.0", "duration = 10.0\noutput_step = 1e-10"), None, ["simulate"]),
    ("end-effector frame on the world", SIM1.replace('ee_frame = "ee"', 'ee_frame = "world"'), None, ["impact"]),
    ("guessed mass of 1e-300 kg", None, None, ["identify", "--guess-mass", "1e-300"]),
    ("pinv on a 3D scenario", None, None, ["impact", f"{MODELS}/scenarios/panda_capture.toml", "--capture", "pinv"]),
    ("K_p zero on a 3D scenario", None, None, ["simulate", f"{MODELS}/scenarios/panda_capture.toml", "--kp", "0"]),
    ("a 3D scenario with a planar key", (MODELS / "scenarios" / "panda_capture.toml").read_text().replace('"../', f'"{MODELS}/').replace(
        "[initial]", "[initial]\nvms_position = [0.0]"), None, ["impact"]),
    ("arm configuration beyond a joint's limit", (MODELS / "scenarios" / "panda_capture.toml").read_text().replace(
        '"../', f'"{MODELS}/').replace("-2.0, 0.0, 1.8", "0.1, 0.0, 1.8"), None, ["simulate"]),
    ("unknown [control] limits mode", SIM1.replace("[control]", '[control]\nlimits = "clamp"'), None, ["simulate"]),
    ("grapple frame fixed in the world", SPACE.replace('grapple_frame = "grapple"', 'grapple_frame = "universe"'), None, ["impact"]),
    ("a mimic joint in a whole-robot URDF", ON_ROBOT, None, ["impact"], robot(ROBOT.replace(
        '<child link="link5"/>', '<child link="link5"/><mimic joint="joint4"/>'))),
    ("a massless link before the end-effector", ON_ROBOT, None, ["impact"], robot(without_inertial(ROBOT, "link7"))),
    ("a joint named as a trajectory column", ON_ROBOT, None, ["impact"], robot(ROBOT.replace('"joint1"', '"t"'))),
    ("a robot-data arm the registry refuses", (MODELS / "scenarios" / "panda_capture.toml").read_text().replace(
        '"../', f'"{MODELS}/').replace('example-robot-data:panda', 'example-robot-data:ur3'), None, ["impact"]),
    ("flexible linear density of 1e-300", SIM1.replace("[control]", "[flexible]\nlinear_density = 1e-300\n\n[control]"),
     None, ["modes"]),
    ("flexible linear density not the URDF link's mass over length",
     SIM1.replace("[control]", "[flexible]\nlinear_density = 60.0\n\n[control]"), None, ["modes"]),
    ("flexible damping ratio of 1e300", SIM1.replace("[control]", "[flexible]\ndamping_ratio = 1e300\n\n[control]"),
     None, ["modes"]),
    ("an integer of 5001 digits", SIM1.replace("mass = 3000.0", "mass = " + "9" * 5001), None, ["impact"]),
    ("desired position a scalar", SIM1.replace("kp = 1.0", "kp = 1.0\ndesired_position = 5"), None, ["simulate"]),
    ("--allow-path empty", None, None, ["impact", "--allow-path", ""]),
    ("--out holding a folder named as a figure", None, None, ["simulate", "--out", "{dir}/out", "--force"],
     lambda folder: (folder / "out" / "coordinates.png").mkdir(parents=True)),
    ("detumbling the thesis's pinv capture (no satellite body)", None, None, ["detumble", "--capture", "pinv"]),
    ("Aghili's law on a ball hinge (no moment along the lever)", SPACE, None,
     ["detumble", "--capture", "hinge", "--law", "aghili", "--grasp-moment-limit", "5", "--joint-torque-limit", "5"]),
    ("joints do not move (singular configuration)", SIM1.replace("[4.0, 2.0, 1.5707963267948966, 0.0, 1.5707963267948966]", "[4.0, 2.0, 1.5707963267948966, 0.0, 0.0]").replace("[1.0, 0.0, 0.01]", "[0.0, -1.0, 0.01]").replace('capture = "weld"', 'capture = "pinv"'), None, ["identify", "--guess-mass", "2000"]),
]


def run_case(scenario, data, argv, setup=None) -> tuple[int, str, list[str]]:
    from vmscap.cli import main

    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        args = [a.replace("{dir}/", str(folder) + "/") for a in argv]
        if setup is not None:
            setup(folder)
        if scenario is not None:
            (folder / "scenario.toml").write_text(scenario)
            args.insert(1, str(folder / "scenario.toml"))
        elif len(args) < 2 or args[1].startswith("-"):
            args.insert(1, str(MODELS / "scenarios" / "thesis_sim1_control.toml"))
        if data is not None:
            (folder / "data.csv").write_text(data)
            args += ["--data", str(folder / "data.csv")]
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            code = main(args)
        shown = [a.replace(str(folder) + "/", "").replace(str(MODELS) + "/", "models/") or "''" for a in args]
        lines = [ln for ln in err.getvalue().strip().splitlines() if not ln.startswith("vmscap: warning:")]
        message = "\n".join(lines).replace(str(folder) + "/", "").replace(str(folder), ".").replace(
            str(MODELS) + "/", "models/").replace(f"pid {os.getpid()}", "pid PID")
        while _HELD:
            os.close(_HELD.pop())
        return code, message, [a if len(a) < 80 else a[:20] + "..." for a in shown]


def table() -> str:
    rows = ["| input | command | message (stderr, one line) | exit |", "| --- | --- | --- | --- |"]
    for what, scenario, data, argv, *setup in CASES:
        code, message, shown = run_case(scenario, data, argv, *setup)
        message = re.sub(r"\|", r"\\|", message)
        rows.append(f"| {what} | `vmscap {' '.join(shown)}` | `{message}` | {code} |")
    return "\n".join(rows)


def main(argv) -> int:
    text = table()
    if "--write" in argv:
        readme = ROOT / "README.md"
        content = readme.read_text()
        start, end = content.index(START) + len(START), content.index(END)
        readme.write_text(content[:start] + "\n" + text + "\n" + content[end:])
    else:
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
