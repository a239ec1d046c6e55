"""Result files are written whole, with the mode the umask gives (not mkstemp's 0600)."""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import pytest

from itnn_mujoco.atomic import atomic_open, atomic_path


@pytest.fixture
def umask():
    """``umask(m)`` sets the process umask for the test; the old one comes back."""
    old = os.umask(0o022)
    os.umask(old)
    yield os.umask
    os.umask(old)


def mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


@pytest.mark.parametrize("mask,expected", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_atomic_files_honour_the_umask(tmp_path, umask, mask, expected):
    umask(mask)
    with atomic_open(tmp_path / "a.json") as fh:
        fh.write("{}")
    with atomic_open(tmp_path / "b.npz", "wb") as fh:
        fh.write(b"x")
    with atomic_path(tmp_path / "c.csv") as tmp:
        Path(tmp).write_text("a,b\n")
    for name in ("a.json", "b.npz", "c.csv"):
        assert mode(tmp_path / name) == expected, name
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "b.npz", "c.csv"]


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "summary.json"
    target.write_text("old")
    for ctx in (lambda: atomic_open(target), lambda: atomic_path(target)):
        with pytest.raises(KeyboardInterrupt), ctx() as out:
            if isinstance(out, Path):
                out.write_text("half")
            else:
                out.write("half")
            raise KeyboardInterrupt
        assert target.read_text() == "old"
        assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]


def test_a_run_folder_is_readable_by_others_under_umask_022(tmp_path, umask):
    """checkpoint, summary.json, trials.csv, the recording and the figure: 0644 with umask
    022 (a shared --root), 0600 with umask 077."""
    from itnn_mujoco.cli import main

    for mask, expected in ((0o022, 0o644), (0o077, 0o600)):
        umask(mask)
        name = f"u{mask:o}"
        argv = ["train", "two_link", "--iterations", "2", "--quiet", "--name", name]
        assert main([*argv, "--runs", str(tmp_path)]) == 0
        folder = tmp_path / name
        files = {p.name: mode(p) for p in folder.iterdir()}
        want = ["checkpoint.npz", "error_decay.png", "recording.rrd", "summary.json", "trials.csv"]
        assert sorted(files) == want
        assert files == dict.fromkeys(want, expected), files
        json.loads((folder / "summary.json").read_text())


def test_sweep_tables_honour_the_umask(tmp_path, umask):
    """table.csv, table.parquet and summary.md of a sweep, and its row files, are
    written by the same helper (studies.engine.assemble / _write_row)."""
    pd = pytest.importorskip("pandas")
    umask(0o022)
    table = pd.DataFrame({"a": [1, 2]})
    for name, write in (
        ("table.csv", lambda p: table.to_csv(p, index=False)),
        ("table.parquet", lambda p: table.to_parquet(p, index=False)),
    ):
        with atomic_path(tmp_path / name) as tmp:
            write(tmp)
        assert mode(tmp_path / name) == 0o644
    from itnn_mujoco.studies.engine import _write_row

    _write_row(tmp_path / "cells" / "x.json", {"key": "k"})
    assert mode(tmp_path / "cells" / "x.json") == 0o644
