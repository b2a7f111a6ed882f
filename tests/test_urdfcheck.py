"""URDFs are checked before the C++ parser: confinement on the path that is really opened (resolved
as Pinocchio resolves it), a tree the parser can walk, physical inertias.

Each refusal is the CLI's one line on stderr and exit 2, nothing written."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT, SCENARIOS, assert_one_line_error

from vmscap.cli import main

MODELS = ROOT / "models"
VMS = (MODELS / "vms_planar.urdf").read_text()
BASE = (SCENARIOS / "thesis_sim1.toml").read_text()
CYLINDER = '<geometry><cylinder radius="0.05" length="5.59"/></geometry>'
OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
UP = "../" * 40  # beyond the root from any temporary folder


def scenario(folder: Path, vms_text: str, name="s.toml", extra="") -> Path:
    """A planar scenario in `folder` whose VMS is `vms_text` (written as folder/arm.urdf)."""
    (folder / "arm.urdf").write_text(vms_text)
    path = folder / name
    path.write_text(BASE.replace('"../vms_planar.urdf"', '"arm.urdf"').replace(
        '"../satellite_disk.urdf"', f'"{MODELS / "satellite_disk.urdf"}"') + extra)
    return path


def with_mesh(filename: str, text: str = VMS) -> str:
    return text.replace(CYLINDER, f'<geometry><mesh filename="{filename}"/></geometry>', 1)


def refused(capsys, argv, words, code=2):
    assert_one_line_error(main(argv), *capsys.readouterr(), words, code)


# --- confinement: the path Pinocchio opens ---------------------------------------------------------


@pytest.fixture
def outside(tmp_path):
    """A folder outside every allowed root, holding a mesh an attacker would like embedded."""
    folder = tmp_path / "outside"
    folder.mkdir()
    (folder / "secret.obj").write_text(OBJ)
    return folder


@pytest.fixture
def case(tmp_path):
    folder = tmp_path / "case"
    folder.mkdir()
    return folder


def test_a_namespace_does_not_hide_a_mesh(case, outside, capsys):
    """urdfdom ignores XML namespaces: <robot xmlns="urn:x"> still loads its meshes."""
    text = with_mesh(str(outside / "secret.obj")).replace("<robot name=", '<robot xmlns="urn:x" name=')
    refused(capsys, ["impact", str(scenario(case, text))], ["arm.urdf", "mesh", "secret.obj", "refused"])


def test_model_and_package_urls_resolve_against_the_package_folders(case, outside, tmp_path, capsys, monkeypatch):
    """model://x/../../ is not a relative path: Pinocchio looks it up in each package folder."""
    packages = tmp_path / "packages"
    (packages / "pk").mkdir(parents=True)
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(packages))
    for name in ("model://pk/../../outside/secret.obj", "package://pk/../../outside/secret.obj",
                 "package://outside/secret.obj"):  # Pinocchio also searches the folder above each entry
        refused(capsys, ["impact", str(scenario(case, with_mesh(name)))], ["mesh", "secret.obj", "refused"])


def test_an_empty_package_path_entry_is_the_file_system_root(case, outside, capsys, monkeypatch):
    monkeypatch.setenv("ROS_PACKAGE_PATH", "")
    name = "package:/" + str(outside / "secret.obj")  # "" + "/" + "/outside/..." : the absolute path
    refused(capsys, ["impact", str(scenario(case, with_mesh(name)))], ["mesh", "refused"])


def test_file_urls_open_relative_to_the_current_folder(case, outside, capsys, monkeypatch):
    """file://secret.obj is opened from the current folder, not beside the URDF."""
    (case / "secret.obj").write_text(OBJ)  # a harmless namesake beside the URDF must not pass the check
    monkeypatch.chdir(outside)
    refused(capsys, ["impact", str(scenario(case, with_mesh("file://secret.obj")))],
            ["mesh", str(outside / "secret.obj"), "refused"])


@pytest.mark.parametrize("name", [UP + "etc/passwd", "/etc/passwd", "file:///etc/passwd", "file://" + UP + "etc/passwd"])
def test_paths_out_of_the_tree(name, case, capsys):
    refused(capsys, ["impact", str(scenario(case, with_mesh(name)))], ["mesh", "refused"])


def test_a_symlink_inside_the_folder_is_followed(case, outside, capsys):
    (case / "inner.obj").symlink_to(outside / "secret.obj")
    refused(capsys, ["impact", str(scenario(case, with_mesh("inner.obj")))], ["inner.obj", "secret.obj", "refused"])


@pytest.mark.parametrize("target, words", [("fifo", "FIFO"), ("/dev/zero", "device"), ("dir.obj", "directory"),
                                           ("big.obj", "at most")])
def test_meshes_are_regular_files_of_bounded_size(target, words, case, capsys, monkeypatch):
    """A FIFO would block the mesh loader, /dev/zero would be read for ever."""
    import vmscap.safeio as safeio

    os.mkfifo(case / "fifo.obj")
    (case / "dir.obj").mkdir()
    (case / "big.obj").write_text(OBJ * 10)
    (case / "zero.obj").symlink_to("/dev/zero")
    monkeypatch.setitem(safeio.LIMITS, "mesh", len(OBJ) * 5)
    name = {"fifo": "fifo.obj", "/dev/zero": "zero.obj"}.get(target, target)
    args = ["impact", str(scenario(case, with_mesh(name)))] + (["--allow-path", "/dev"] if target == "/dev/zero" else [])
    refused(capsys, args, ["mesh", words])


def test_what_a_mesh_references_is_checked_too(case, outside, capsys):
    """An OBJ's mtllib (assimp opens it) and a Collada file's images (meshcat embeds them)."""
    (case / "m.obj").write_text("mtllib /dev/zero\n" + OBJ)
    refused(capsys, ["impact", str(scenario(case, with_mesh("m.obj"))), "--allow-path", "/dev"], ["mtllib", "device"])
    (case / "m.dae").write_text('<?xml version="1.0"?><COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema">'
                                f'<library_images><image id="i"><init_from>{outside / "secret.obj"}</init_from></image>'
                                "</library_images></COLLADA>")
    refused(capsys, ["impact", str(scenario(case, with_mesh("m.dae")))], ["m.dae", "image", "secret.obj", "refused"])


def test_textures_and_mesh_formats(case, outside, capsys):
    (case / "m.txt").write_text(OBJ)
    refused(capsys, ["impact", str(scenario(case, with_mesh("m.txt")))], ["mesh", ".txt", ".obj"])
    text = VMS.replace("<robot name=\"vms_planar\">", '<robot name="vms_planar"><material name="t">'
                       f'<texture filename="{outside / "secret.obj"}"/></material>')
    refused(capsys, ["impact", str(scenario(case, text))], ["texture", "secret.obj", "refused"])


def test_allow_path_admits_a_folder(case, outside, capsys, monkeypatch):
    path = scenario(case, with_mesh(str(outside / "secret.obj")))
    assert main(["impact", str(path), "--json", "--allow-path", str(outside)]) == 0
    capsys.readouterr()
    monkeypatch.setenv("VMSCAP_ALLOW_PATH", str(outside))
    assert main(["impact", str(path), "--json"]) == 0
    capsys.readouterr()
    refused(capsys, ["impact", str(path), "--allow-path", str(outside / "secret.obj")], ["--allow-path", "not a folder"])


def test_the_3d_satellite_s_meshes_are_checked(case, outside, capsys):
    satellite = (MODELS / "satellite_box.urdf").read_text().replace(
        '<geometry><box size="1.2 1.0 0.8"/></geometry>', f'<geometry><mesh filename="{outside / "secret.obj"}"/></geometry>')
    (case / "sat.urdf").write_text(satellite)
    text = (SCENARIOS / "thesis_sim1_3d.toml").read_text().replace('"../thesis_arm.urdf"', f'"{MODELS / "thesis_arm.urdf"}"')
    text = text.replace('"../satellite_disk_body.urdf"', '"sat.urdf"')
    (case / "s3.toml").write_text(text)
    refused(capsys, ["impact", str(case / "s3.toml")], ["sat.urdf", "satellite", "secret.obj", "refused"])


def test_the_flexible_rewrite_is_checked(case, capsys):
    """The flexible VMS is a second URDF, built from the first: checked on its own (here its size)."""
    text = (SCENARIOS / "thesis_sim1_flexible.toml").read_text().replace('"../', f'"{MODELS}/')
    (case / "f.toml").write_text(text.replace('model = "assumed-modes"', 'model = "segments"').replace(
        "segments = 20", "segments = 5000"))
    refused(capsys, ["impact", str(case / "f.toml")], ["flexible.segments = 5000", "<= 200"])


def test_the_checked_paths_are_the_ones_pinocchio_opens(tmp_path, monkeypatch):
    """The resolver against Pinocchio itself, over every kind of name: the files `check_urdf` lists
    are the geometry's mesh paths (made absolute from the current folder, as meshcat opens them)."""
    import pinocchio as pin

    from vmscap.urdfcheck import check_urdf

    urdf_dir, cwd, packages = tmp_path / "u", tmp_path / "cwd", tmp_path / "p"
    for folder in (urdf_dir / "meshes", cwd, packages / "pk" / "meshes", packages / "other"):
        folder.mkdir(parents=True)
    for path in (urdf_dir / "m.obj", urdf_dir / "meshes" / "m.obj", cwd / "m.obj", packages / "pk" / "meshes" / "m.obj",
                 packages / "other" / "m.obj"):
        path.write_text(OBJ)
    (packages / "pk" / "package.xml").write_text("<package/>")
    monkeypatch.chdir(cwd)
    names = ["m.obj", "meshes/m.obj", "file://m.obj", f"file://{cwd / 'm.obj'}", str(cwd / "m.obj"),
             "package://pk/meshes/m.obj", "model://pk/meshes/m.obj", "pk/meshes/m.obj", "package://other/m.obj",
             "package://p/other/m.obj", "package://pk/../other/m.obj"]
    found = 0
    for env in ({}, {"ROS_PACKAGE_PATH": str(packages)}, {"ROS_PACKAGE_PATH": f"{packages / 'pk'}:{packages}"},
                {"AMENT_PREFIX_PATH": str(tmp_path / "nowhere")}):
        for key in ("ROS_PACKAGE_PATH", "AMENT_PREFIX_PATH"):
            monkeypatch.delenv(key, raising=False)
        for key, value in env.items():
            monkeypatch.setenv(key, value)
        for name in names:
            text = (f'<robot name="r"><link name="a"><visual><geometry><mesh filename="{name}"/></geometry></visual>'
                    "</link></robot>")
            try:
                visual = pin.buildGeomFromUrdfString(pin.buildModelFromXML(text), text, pin.GeometryType.VISUAL,
                                                     package_dirs=[str(urdf_dir)])
                opened = [Path(os.path.abspath(o.meshPath)) for o in visual.geometryObjects]
            except (RuntimeError, ValueError):
                opened = None  # Pinocchio finds no such file
            try:
                checked = list(check_urdf(text, "test", [tmp_path], [urdf_dir]).files)
            except Exception as exc:  # noqa: BLE001
                checked = None if "no such file" in str(exc) else exc
            expected = None if opened is None else [p.resolve() for p in opened]
            assert checked == expected, (name, env, checked, opened)
            found += expected is not None
    assert found >= 25  # most names resolve somewhere: the comparison is not of two "not found"s


# --- structure: what would crash or stall the C++ parser ------------------------------------------


def chain_urdf(n: int, star: bool = False) -> str:
    lim = '<limit lower="-1" upper="1" effort="1" velocity="1"/>'
    links = "".join(f'<link name="l{i}"/>' for i in range(n + 1))
    joints = "".join(f'<joint name="j{i}" type="revolute"><parent link="l{0 if star else i}"/><child link="l{i + 1}"/>'
                     f'<axis xyz="0 0 1"/>{lim}</joint>' for i in range(n))
    return f'<?xml version="1.0"?><robot name="chain">{links}{joints}</robot>'


def run_cli(args, stack_kb: int | None = None):
    """The command in a subprocess: a regression here would be a segfault, not a failed assert."""
    def limit():
        import resource

        resource.setrlimit(resource.RLIMIT_STACK, (stack_kb * 1024, resource.RLIM_INFINITY))

    return subprocess.run([sys.executable, "-m", "vmscap", *args], capture_output=True, text=True, timeout=120,
                          preexec_fn=limit if stack_kb else None)


def assert_refused(done, words):
    assert done.returncode == 2, (done.returncode, done.stderr[-2000:])
    assert done.stdout == "" and len(done.stderr.strip().splitlines()) == 1, done.stderr
    for word in words:
        assert word in done.stderr, (word, done.stderr)


@pytest.mark.parametrize("joint", [
    '<joint name="back" type="revolute"><parent link="link2"/><child link="link1"/><axis xyz="0 0 1"/>'
    '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>',
    '<joint name="back" type="fixed"><parent link="ee"/><child link="base_x"/></joint>',
], ids=["link with two parents", "back to the base"])
def test_a_loop_is_one_line_not_a_segfault(joint, case):
    done = run_cli(["impact", str(scenario(case, VMS.replace("</robot>", joint + "</robot>")))])
    assert_refused(done, ["arm.urdf", "back", "loop"])


def test_a_detached_cycle_and_a_self_loop(case, capsys):
    lim = '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/>'
    cycle = ('<link name="c1"/><link name="c2"/><joint name="a" type="revolute"><parent link="c1"/><child link="c2"/>'
             f'{lim}</joint><joint name="b" type="revolute"><parent link="c2"/><child link="c1"/>{lim}</joint>')
    refused(capsys, ["impact", str(scenario(case, VMS.replace("</robot>", cycle + "</robot>")))], ["not reachable", "loop"])
    own = f'<joint name="own" type="revolute"><parent link="ee"/><child link="ee"/>{lim}</joint>'
    refused(capsys, ["impact", str(scenario(case, VMS.replace("</robot>", own + "</robot>")))], ["own", "ee"])


def test_a_chain_of_ten_thousand_links(case):
    """The issue's segfault: urdfdom recurses once per link."""
    (case / "chain.urdf").write_text(chain_urdf(10_000))
    assert_refused(run_cli(["impact", str(scenario(case, chain_urdf(10_000)))]), ["more than 1000 links"])


def test_the_depth_limit_follows_the_stack(case):
    """With a 1 MB stack a 600-link chain would overflow it; the limit is a quarter of the stack."""
    done = run_cli(["impact", str(scenario(case, chain_urdf(600)))], stack_kb=1024)
    assert_refused(done, ["deep", "l1"])


def test_ten_thousand_links_do_not_hang_geometry_loading(case, capsys):
    refused(capsys, ["impact", str(scenario(case, chain_urdf(10_000, star=True)))], ["more than 1000 links"])


@pytest.mark.parametrize("edit, words", [
    (('<mass value="300.0"/>', '<mass value="-300.0"/>'), ["link1", "mass = -300", ">= 0"]),
    (('<mass value="300.0"/>', '<mass value="nan"/>'), ["link1", "mass", "finite"]),
    (('<mass value="300.0"/>', '<mass value="heavy"/>'), ["link1", "mass", "number"]),
    (('iyy="781.2025"', 'iyy="inf"'), ["link1", "iyy", "finite"]),
    (('ixy="0" ixz="0" iyy="781.2025"', 'ixy="5000" ixz="0" iyy="781.2025"'), ["link1", "positive semi-definite"]),
    (('<link name="link2">', '<link name="link1">'), ["link1", "twice"]),
    (('<parent link="base"/>', '<parent link="nowhere"/>'), ["nowhere", "not defined"]),
    (('<robot name="vms_planar">', '<!DOCTYPE r [<!ENTITY e "/etc/passwd">]><robot name="vms_planar">'), ["DOCTYPE"]),
    (('<robot name="vms_planar">', '<robot name="vms_planar">' + "<a>" * 100 + "</a>" * 100), ["nested"]),
    (('<robot name="vms_planar">', '<x:robot xmlns:x="urn:x" name="vms_planar">'), ["x:robot"]),
])
def test_structure_and_inertias(edit, words, case, capsys):
    text = VMS.replace(*edit, 1)
    if edit[1].startswith("<x:robot"):
        text = text.replace("</robot>", "</x:robot>")
    refused(capsys, ["impact", str(scenario(case, text))], ["arm.urdf", *words])


def test_shipped_and_robot_data_urdfs_pass():
    """No false alarm on the URDFs vmscap ships or loads (example-robot-data's panda and UR5)."""
    from vmscap.paths import robot_data_roots
    from vmscap.urdfcheck import check_urdf

    share = robot_data_roots()[0].parent.parent
    for path in [*MODELS.glob("*.urdf"), *robot_data_roots()[0].glob("panda_description/urdf/panda.urdf"),
                 *robot_data_roots()[0].glob("ur_description/urdf/ur5_robot.urdf")]:
        checked = check_urdf(path, "test", robot_data_roots(), [share, share / "example-robot-data"])
        assert checked.links >= 2
