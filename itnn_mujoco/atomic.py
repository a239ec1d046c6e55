"""Files written whole or not at all, with the permissions the user's umask gives.

Every result file of the package (checkpoint, ``summary.json``,
``trials.csv``, a sweep's row files, ``table.*`` and ``summary.md``) is
written here: to a temporary file beside its destination, flushed and
``fsync``-ed, then moved over the destination with :func:`os.replace` (and the
folder ``fsync``-ed), so a crash or Ctrl-C leaves the previous file or the
new one, never half a file. A failed write removes its temporary file.

The temporary file is created like :func:`open` creates a file (mode
``0o666`` masked by the umask): with umask 022 the result is ``0644``, readable
by the other users of a shared ``--root``; with umask 077 it is ``0600``.
(:func:`tempfile.mkstemp` creates ``0600`` whatever the umask.)
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

__all__ = ["atomic_open", "atomic_path", "fsync_folder"]


def _temporary(path: Path) -> tuple[int, Path]:
    """A new file beside ``path`` (``.NAME.XXXXXXXX.tmp``), mode 0o666 & ~umask."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
    for _ in range(100):
        tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"{path.parent}: no free temporary name for {path.name}")


def fsync_folder(folder: Path) -> None:
    """Make a rename in ``folder`` durable (where the platform allows it)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_open(path: str | Path, mode: str = "w", **kwargs: Any) -> Iterator[IO[Any]]:
    """``with atomic_open(path) as fh:`` write ``fh``; on a normal exit it becomes ``path``.

    ``mode`` is ``"w"`` or ``"wb"``; ``kwargs`` go to :func:`open` (``newline``,
    ``encoding``). On an exception (Ctrl-C included) ``path`` is unchanged and
    the temporary file is gone.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open: mode {mode!r}: expected 'w' or 'wb'")
    path = Path(path)
    fd, tmp = _temporary(path)
    try:
        with open(fd, mode, **kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    fsync_folder(path.parent)


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """``with atomic_path(path) as tmp:`` a writer that takes a path writes ``tmp``;
    on a normal exit ``tmp`` is ``fsync``-ed and becomes ``path`` (pandas' ``to_csv``,
    ``to_parquet``). On an exception ``path`` is unchanged and ``tmp`` is gone."""
    path = Path(path)
    fd, tmp = _temporary(path)
    os.close(fd)
    try:
        yield tmp
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    fsync_folder(path.parent)
