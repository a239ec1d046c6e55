"""The layering holds: the core imports no simulator; modules import only downward; no circles."""

from __future__ import annotations

import ast
import graphlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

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
    if hasattr(mod, "__path__"):  # a package: every module in it, nested packages too
        names += [m.name for m in pkgutil.walk_packages(mod.__path__, package + ".")]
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


def _module_name(path: Path, top: Path = PACKAGE.parent) -> str:
    """``itnn_mujoco/training/recording/writer.py`` → ``itnn_mujoco.training.recording.writer``."""
    parts = path.relative_to(top).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path, top: Path = PACKAGE.parent) -> set[str]:
    """Every module ``path`` imports, anywhere in it: at the top, in a function, under
    ``if TYPE_CHECKING:`` (an import hidden there still ties the two modules together).
    ``from a.b import c`` names ``a.b.c`` too, since ``c`` may be a module; relative imports
    are made absolute."""
    tree = ast.parse(path.read_text())
    package = _module_name(path.parent / "__init__.py", top)
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[: len(anchor) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            out.add(base)
            out.update(f"{base}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return out


def _subpackages() -> list[Path]:
    """Every folder of the package that is a Python package, at any depth."""
    return sorted(p.parent for p in PACKAGE.rglob("__init__.py"))


def test_every_subpackage_is_found_at_any_depth():
    """The checks below can only be as good as this walk: nested packages are in it."""
    names = {_module_name(p / "__init__.py") for p in _subpackages()}
    assert {"itnn_mujoco.core", "itnn_mujoco.training.recording"} <= names


def test_layers_import_only_downward():
    """core → testbed → controllers → training → studies: never up, never sideways into cli.
    Every module of a layer counts, in its nested packages too (``training/recording/``)."""
    for i, layer in enumerate(LAYERS):
        above = {f"itnn_mujoco.{lay}" for lay in LAYERS[i + 1 :]} | {"itnn_mujoco.cli"}
        for path in (PACKAGE / layer).rglob("*.py"):
            bad = {m for m in _imports(path) if any(m == a or m.startswith(a + ".") for a in above)}
            assert not bad, f"{path.relative_to(PACKAGE.parent)} imports {bad} (a layer above)"


def _import_graph(root: Path, top: Path = PACKAGE.parent) -> dict[str, set[str]]:
    """Module → the modules of the same tree (``root``, at any depth) it imports."""
    paths = {_module_name(p, top): p for p in root.rglob("*.py")}
    return {name: (_imports(path, top) & paths.keys()) - {name} for name, path in paths.items()}


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    try:
        graphlib.TopologicalSorter(graph).prepare()
    except graphlib.CycleError as err:
        return err.args[1]
    return None


def test_the_cycle_finder_finds_a_cycle_through_type_checking(tmp_path):
    """The check below can fail: a circle closed only under ``if TYPE_CHECKING:`` is found."""
    pkg = tmp_path / "itnn_mujoco" / "demo"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from itnn_mujoco.demo.b import B\n")
    (pkg / "b.py").write_text("from itnn_mujoco.demo import c\n")
    (pkg / "c.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .a import A\n"
    )
    cycle = _cycle(_import_graph(pkg, top=tmp_path))
    assert cycle is not None and set(cycle) == {f"itnn_mujoco.demo.{m}" for m in "abc"}


@pytest.mark.parametrize("root", _subpackages(), ids=lambda p: _module_name(p / "__init__.py"))
def test_no_import_cycle_inside_a_subpackage(root):
    """No module of a subpackage (nested ones included) imports itself back through others,
    not even for annotations under ``TYPE_CHECKING``: a circle means the modules are one
    module in several files, and none of them can be read (or tested) alone."""
    cycle = _cycle(_import_graph(root))
    assert cycle is None, "import cycle: " + " → ".join(cycle or [])
