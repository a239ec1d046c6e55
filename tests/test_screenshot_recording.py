"""scripts/screenshot_recording.py without a Vulkan driver: one line naming the package."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "screenshot_recording.py"


def test_driver_manifests_are_found_where_the_loader_looks(tmp_path, script):
    mod = script("screenshot_recording")
    icd = tmp_path / "vulkan" / "icd.d"
    icd.mkdir(parents=True)
    (icd / "lvp_icd.x86_64.json").write_text("{}")
    assert mod.vulkan_drivers({"VK_DRIVER_FILES": str(tmp_path / "none.json")}) == []
    listed = {"VK_ICD_FILENAMES": str(icd / "lvp_icd.x86_64.json")}
    assert mod.vulkan_drivers(listed) == [str(icd / "lvp_icd.x86_64.json")]
    found = mod.vulkan_drivers({"XDG_DATA_DIRS": str(tmp_path)})
    assert str(icd / "lvp_icd.x86_64.json") in found


def test_a_vulkan_panic_is_reported_as_the_missing_driver(script):
    mod = script("screenshot_recording")
    panic = "thread 'main' panicked at wgpu-core/src/instance.rs:\nNo suitable adapter found\n"
    msg = mod._viewer_failure(101, panic * 10)
    assert "apt-get install mesa-vulkan-drivers" in msg and "\n" not in msg


def test_no_driver_means_one_line_and_the_package_to_install(tmp_path):
    rrd = tmp_path / "x.rrd"
    rrd.write_bytes(b"")
    env = dict(os.environ, VK_DRIVER_FILES=str(tmp_path / "no_driver.json"))
    proc = subprocess.run(
        [sys.executable, str(SCRIPT), str(rrd), str(tmp_path / "shot.png")],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
    )
    assert proc.returncode != 0
    assert proc.stderr.strip().count("\n") == 0, proc.stderr
    assert "apt-get install mesa-vulkan-drivers" in proc.stderr
    assert not (tmp_path / "shot.png").exists()
