"""Browser replay: a self-contained meshcat HTML that a real headless Chromium renders and plays."""

from __future__ import annotations

import os
import re
import shutil
import subprocess

import numpy as np
import pytest
from conftest import SCENARIOS, assert_one_line_error

import vmscap
from vmscap.cli import main

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
OFFLINE_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--disable-default-apps", "--window-size=800,600"]


@pytest.fixture(scope="module")
def html(tmp_path_factory):
    sc = vmscap.Scenario.load(SCENARIOS / "thesis_sim1.toml")
    traj = sc.simulate(duration=10.0, output_step=0.05)
    return traj.replay(tmp_path_factory.mktemp("replay") / "sim1.html", title="Simulation 1")  # as the traj.replay(path)


def test_html_is_self_contained(html):
    text = html.read_text()
    assert 200_000 < len(text) < 5_000_000
    # nothing is fetched from a network: no external scripts, styles or images
    assert not re.search(r'(src|href)\s*=\s*["\']\s*(https?:)?//', text)
    assert "set_animation" in text and "vmscap-clock" in text


def _no_network_prefix() -> list[str]:
    """`unshare -n`: run the browser in a network namespace with no interface at all, where the
    system allows it (root in CI); otherwise the flags alone keep it off the network."""
    unshare = shutil.which("unshare")
    if unshare and subprocess.run([unshare, "-n", "true"], capture_output=True).returncode == 0:
        return [unshare, "-n"]
    return []


def _screenshot(html, budget_ms, out, profile):
    subprocess.run([*_no_network_prefix(), CHROMIUM, *OFFLINE_FLAGS, f"--user-data-dir={profile}", f"--screenshot={out}",
                    f"--virtual-time-budget={budget_ms}", html.as_uri()],
                   capture_output=True, timeout=180, check=False)
    from PIL import Image

    return np.asarray(Image.open(out).convert("RGB"), dtype=float)


@pytest.mark.skipif(CHROMIUM is None and not os.environ.get("CI"), reason="chromium is not installed (.ci/run installs it)")
def test_headless_chromium_renders_and_plays_it(html, tmp_path):
    assert CHROMIUM is not None, "chromium must be installed in CI (.ci/run)"
    early = _screenshot(html, 300, tmp_path / "early.png", tmp_path / "p1")
    late = _screenshot(html, 3000, tmp_path / "late.png", tmp_path / "p2")
    for shot in (early, late):
        assert shot.shape[0] >= 500 and shot.shape[1] >= 700
        scene = shot[60:, :]  # below the clock
        assert scene.std() > 10  # not a blank page: the background gradient and the arm
        # the arm's colours (URDF materials: blue and green links) are on screen
        blue = (scene[..., 2] > 150) & (scene[..., 0] < 90) & (scene[..., 1] < 130)
        green = (scene[..., 1] > 140) & (scene[..., 0] < 120) & (scene[..., 2] < 140)
        assert blue.sum() > 50 and green.sum() > 50
    assert np.abs(early[60:] - late[60:]).mean() > 0.05  # the animation moved the arm


def test_replay_command_and_bad_trajectory(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "--duration", "2", "--out", str(out), "--replay", str(out / "a.html")]) == 0
    capsys.readouterr()
    assert (out / "a.html").stat().st_size > 100_000
    assert main(["replay", str(out / "trajectory.csv"), "--out", str(tmp_path / "b.html")]) == 0
    capsys.readouterr()
    assert (tmp_path / "b.html").is_file()
    text = (out / "trajectory.csv").read_text().splitlines()
    bad = {
        "wrong columns": "\n".join([text[0].replace("q2,", "elbow,", 1)] + text[1:]),
        "short row": "\n".join(text[:5] + [text[5].rsplit(",", 3)[0]] + text[6:]),
        "one sample": "\n".join(text[:2]),
    }
    for name, content in bad.items():
        path = tmp_path / f"{name.replace(' ', '_')}.csv"
        path.write_text(content + "\n")
        target = tmp_path / f"{name.replace(' ', '_')}.html"
        code = main(["replay", str(path), "--out", str(target)])
        out_, err = capsys.readouterr()
        assert_one_line_error(code, out_, err, [str(path)])
        assert not target.exists()  # no HTML written


def _trajectory(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "--duration", "1", "--out", str(out)]) == 0
    capsys.readouterr()
    return out / "trajectory.csv"


def _serve(csv):
    """`vmscap replay --serve` in its own session (as from a terminal of its own); returns the
    process, the printed URL and meshcat's server process (vmscap's child)."""
    import sys

    import psutil

    env = {**os.environ, "PYTHONFAULTHANDLER": "1"}  # a hang dumps its threads' stacks on SIGABRT
    proc = subprocess.Popen([sys.executable, "-m", "vmscap", "replay", str(csv), "--serve"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, start_new_session=True)
    line = proc.stdout.readline()
    assert line.startswith("serving http://127.0.0.1:"), (line, proc.stderr.read() if proc.poll() else "")
    (server,) = psutil.Process(proc.pid).children(recursive=True)
    return proc, line.split()[1], server


def _listening(process) -> list:
    """The addresses a process listens on, read from the kernel (not from what it prints)."""
    import psutil

    return [c.laddr for c in process.net_connections(kind="inet") if c.status == psutil.CONN_LISTEN]


def _gone(process, timeout=30.0) -> bool:
    """The process ended (reaped, or a zombie nobody reaps: it holds no socket either way)."""
    import time

    import psutil

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            if process.status() == psutil.STATUS_ZOMBIE:
                return True
        except psutil.NoSuchProcess:
            return True
        time.sleep(0.1)
    return False


def _refused(port: int, pid: int) -> bool:
    """Nothing answers on the port, or what listens there now is another process (a server a
    parallel test started may take a port as soon as it is free): the dead server holds none."""
    import socket

    import psutil

    with socket.socket() as s:
        if s.connect_ex(("127.0.0.1", port)) != 0:
            return True
    owners = {c.pid for c in psutil.net_connections(kind="inet")
              if c.status == psutil.CONN_LISTEN and c.laddr.port == port}
    return pid not in owners


def _other_addresses() -> list[str]:
    import ipaddress

    import psutil

    return [a.address for addrs in psutil.net_if_addrs().values() for a in addrs
            if a.family.name == "AF_INET" and not ipaddress.ip_address(a.address).is_loopback]


@pytest.mark.parametrize("how", ["SIGINT", "SIGHUP", "SIGKILL"])
def test_live_server_listens_on_loopback_only_and_dies_with_vmscap(how, tmp_path, capsys):
    """The sockets themselves: every listening socket of meshcat's server is on 127.0.0.1 (its
    HTTP and its ZMQ port), a connection to another address of this machine is refused, and the
    server is gone after Ctrl-C, a hang-up (the terminal closed) or kill -9 of vmscap."""
    import signal
    import socket
    import urllib.request

    proc, url, server = _serve(_trajectory(tmp_path, capsys))
    try:
        addresses = _listening(server)
        assert len(addresses) >= 2, addresses  # the web server and the ZMQ socket
        assert all(a.ip == "127.0.0.1" for a in addresses), addresses
        assert _listening(__import__("psutil").Process(proc.pid)) == []  # vmscap itself listens on nothing
        assert b"meshcat" in urllib.request.urlopen(url, timeout=10).read().lower()
        for address in _other_addresses():
            for port in {a.port for a in addresses}:
                with socket.socket() as s:
                    s.settimeout(5)
                    assert s.connect_ex((address, port)) != 0, (address, port)
        proc.send_signal(getattr(signal, how))
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGABRT)
            proc.wait(timeout=10)
            raise AssertionError(f"{how} did not stop vmscap; its stacks:\n" + proc.stderr.read()[-4000:]) from None
        if how != "SIGKILL":
            assert proc.returncode == 0, proc.stderr.read()
            assert "stopped" in proc.stdout.read()
        assert _gone(server), f"meshcat's server outlived vmscap ({how})"
        assert all(_refused(a.port, server.pid) for a in addresses)
    finally:
        for p in (proc, server):
            with __import__("contextlib").suppress(Exception):
                p.kill()
        proc.wait()


def test_html_export_starts_no_public_server(tmp_path, capsys, monkeypatch):
    """Writing an HTML file runs the same loopback server, stopped afterwards."""
    import vmscap.replay as replay

    started = []
    real = replay.start_server

    def spy():
        proc, url = real()
        import psutil

        started.append((psutil.Process(proc.pid), _listening(psutil.Process(proc.pid))))
        return proc, url

    monkeypatch.setattr(replay, "start_server", spy)
    csv = _trajectory(tmp_path, capsys)
    assert main(["replay", str(csv), "--out", str(tmp_path / "r.html")]) == 0
    (server, addresses), = started
    assert addresses and all(a.ip == "127.0.0.1" for a in addresses)
    assert _gone(server, timeout=10)
