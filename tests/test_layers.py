"""The layering holds: the core imports no simulator; modules import only downward."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "itnn_mujoco"
LAYERS = ("core", "testbed", "controllers", "training", "studies")

BLOCKER = """
import importlib, importlib.abc, pkgutil, sys

class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("mujoco", "dm_control", "dm_env", "mink"):
            raise ImportError(f"{name} is blocked: the core must not need it")
        return None

sys.meta_path.insert(0, Block())
names = []
for package in PACKAGES:
    mod = importlib.import_module(package)
    names.append(package)
    if hasattr(mod, "__path__"):  # a package: every module in it
        names += [m.name for m in pkgutil.iter_modules(mod.__path__, package + ".")]
for name in names:
    importlib.import_module(name)
assert not any(m.split(".")[0] in ("mujoco", "dm_control") for m in sys.modules), "leaked"
print(len(names))
"""


def blocked_import(*packages: str) -> subprocess.CompletedProcess:
    """Import ``packages`` (all modules of a package) in a fresh Python without MuJoCo."""
    code = f"PACKAGES = {list(packages)!r}\n" + BLOCKER
    env = dict(os.environ, PYTHONPATH=str(PACKAGE.parent))
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=60
    )


def test_the_core_imports_without_mujoco_and_dm_control():
    out = blocked_import("itnn_mujoco.core")
    assert out.returncode == 0, out.stderr
    assert int(out.stdout.strip()) >= 9  # the package and basis … config


def test_the_blocker_does_block():
    """The check above can fail: a module that needs MuJoCo does not import under it."""
    out = blocked_import("itnn_mujoco.testbed")
    assert out.returncode != 0 and "is blocked" in out.stderr


def test_the_trial_loop_imports_without_mujoco_too():
    """A plant of your own runs through the same loop as the arm, with no simulator installed."""
    out = blocked_import("itnn_mujoco.training.loop", "itnn_mujoco.controllers.base")
    assert out.returncode == 0, out.stderr


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return out


def test_layers_import_only_downward():
    """core → testbed → controllers → training → studies: never up, never sideways into cli."""
    for i, layer in enumerate(LAYERS):
        above = {f"itnn_mujoco.{lay}" for lay in LAYERS[i + 1 :]} | {"itnn_mujoco.cli"}
        for path in (PACKAGE / layer).glob("*.py"):
            bad = {m for m in _imports(path) if any(m.startswith(a) for a in above)}
            assert not bad, f"{path.relative_to(PACKAGE.parent)} imports {bad} (a layer above)"
