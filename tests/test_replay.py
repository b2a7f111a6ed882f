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


def test_live_server_binds_loopback_and_stops_on_ctrl_c(tmp_path, capsys):
    import signal
    import sys
    import time
    import urllib.request
    from urllib.parse import urlparse

    out = tmp_path / "run"
    assert main(["simulate", "--duration", "1", "--out", str(out)]) == 0
    capsys.readouterr()
    env = {**os.environ, "PYTHONFAULTHANDLER": "1"}  # a hang dumps its threads' stacks on SIGABRT
    proc = subprocess.Popen([sys.executable, "-m", "vmscap", "replay", str(out / "trajectory.csv"), "--serve"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        line = proc.stdout.readline()
        assert line.startswith("serving http://127.0.0.1:"), (line, proc.stderr.read() if proc.poll() else "")
        url = line.split()[1]
        host, port = urlparse(url).hostname, urlparse(url).port
        assert host == "127.0.0.1"
        page = urllib.request.urlopen(url, timeout=10).read()
        assert b"meshcat" in page.lower()
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGABRT)
            proc.wait(timeout=10)
            raise AssertionError("Ctrl-C did not stop the server; its stacks:\n" + proc.stderr.read()[-4000:]) from None
        assert proc.returncode == 0
        assert "stopped" in proc.stdout.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    # the meshcat server went with it: nothing listens on its port any more
    time.sleep(0.5)
    import socket

    with socket.socket() as s:
        assert s.connect_ex(("127.0.0.1", port)) != 0
