"""A non-editable install carries the models: the shipped scenarios load from outside the source tree."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile

import pytest
from conftest import ROOT

pytest.importorskip("hatchling")


def test_wheel_ships_models_and_runs_outside_the_checkout(tmp_path):
    dist = tmp_path / "dist"
    subprocess.run([sys.executable, "-m", "hatchling", "build", "-t", "wheel", "-d", str(dist)], cwd=ROOT,
                   check=True, capture_output=True, timeout=300)
    wheel = next(dist.glob("vmscap-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    for shipped in ("vmscap/models/vms_planar.urdf", "vmscap/models/satellite_disk.urdf",
                    "vmscap/models/scenarios/thesis_sim1.toml", "vmscap/models/scenarios/thesis_sim2.toml"):
        assert shipped in names
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-index", "--quiet", "--target",
                    str(target), str(wheel)], check=True, capture_output=True, timeout=300)
    env = dict(os.environ, PYTHONPATH=str(target))
    code = "import json, vmscap; h = vmscap.Scenario.load().impact(capture='pinv'); " \
           "print(json.dumps([vmscap.__file__, str(vmscap.models_dir()), h.vms_velocity.tolist()]))"
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    module, models, rates = json.loads(proc.stdout)
    assert module.startswith(str(target)) and models.startswith(str(target))
    assert abs(rates[3] + 0.157864) < 5e-7
