"""Every script in scripts/ starts: its imports follow the package, and --help works."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPTS = [  # the scripts (not the helper modules they import)
    p
    for p in sorted((Path(__file__).resolve().parents[1] / "scripts").glob("*.py"))
    if '__name__ == "__main__"' in p.read_text()
]


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_script_help(script):
    env = dict(os.environ, MUJOCO_GL="egl")
    out = subprocess.run(
        [sys.executable, str(script), "--help"],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert "usage" in out.stdout.lower()
