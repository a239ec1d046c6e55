"""scripts/render_scene.py runs offscreen (MUJOCO_GL=egl) and writes a picture of the grasp."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "render_scene.py"


def test_render_scene_writes_a_png(tmp_path):
    from PIL import Image

    out = tmp_path / "scene.png"
    args = ["--task", "two_link", "--out", str(out), "--width", "160", "--height", "120"]
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    run = subprocess.run(
        [sys.executable, str(SCRIPT), *args], env=env, capture_output=True, text=True, timeout=120
    )
    if run.returncode != 0 and ("OpenGL" in run.stderr or "EGL" in run.stderr):
        pytest.skip(f"no offscreen OpenGL here: {run.stderr.strip().splitlines()[-1]}")
    assert run.returncode == 0, run.stderr
    img = np.asarray(Image.open(out))
    assert img.shape == (120, 2 * 160 + 6, 3)
    assert img.std() > 5  # not a blank frame


def test_render_scene_refuses_a_bad_task(tmp_path, capsys, monkeypatch, script):
    # the script sets MUJOCO_GL if unset: keep that out of this test process
    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "egl"))
    module = script("render_scene")
    assert module.main(["--task", "no_such_task", "--out", str(tmp_path / "x.png")]) == 2
    assert "no_such_task" in capsys.readouterr().err
