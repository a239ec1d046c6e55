"""The files behind a recording: one writer, crash-safe publishing, reading back.

Rerun writes the footer only when the stream is closed, and a file whose
last message was cut short is unreadable (the viewer and
:class:`rerun.chunk.RrdReader` both reject it). So rerun's file sink writes a
hidden *live* file (``recording.rrd.work/live.rrd``), and every
:meth:`Publisher.publish` publishes a copy: the bytes logged since are
appended to the older of two copies, which then becomes ``recording.rrd`` by
an atomic rename of a hard link. The published file is not written while it
is published, so after a ``kill -9`` ``recording.rrd`` is the state of the
last publish: a valid RRD without footer, which the viewer and
``RrdReader(path).stream()`` read (``.store()`` needs the footer). A publish
costs the bytes logged since that copy was last published (the last two
commits' worth), not the size of the file.
:meth:`Publisher.finish` renames the live file (with its footer) over
``recording.rrd``. A lock in the work folder keeps one writer per recording.
"""

from __future__ import annotations

import os
import re
import shutil
import warnings
from pathlib import Path
from typing import Any, NamedTuple

from itnn_mujoco.errors import RecordingError

__all__ = ["Publisher", "read_chunks", "read_rows"]

_FOLDER_SUFFIX = ".work"
_LOCK = "lock"
ITER_PART = re.compile(r"^it(\d+)$")
"""The last part of a per-trial entity path, ``it<i>``."""


class _Files(NamedTuple):
    """The files behind one recording."""

    published: Path  # recording.rrd
    folder: Path  # recording.rrd.work/
    live: Path  # what rerun writes
    copies: tuple[Path, Path]  # alternately published


def _files(path: Path) -> _Files:
    folder = path.with_name(path.name + _FOLDER_SUFFIX)
    return _Files(path, folder, folder / "live.rrd", (folder / "copy0.rrd", folder / "copy1.rrd"))


def _append(src: Path, dst: Path, start: int, stop: int) -> None:
    """Append bytes [start, stop) of ``src`` to ``dst`` (in the kernel where it can)."""
    with (
        open(src, "rb") as fin,
        open(dst, "r+b") as fout,
    ):  # not "ab": O_APPEND forbids copy_file_range
        fout.seek(0, os.SEEK_END)
        pos, end = start, stop
        try:
            while pos < end:
                n = os.copy_file_range(fin.fileno(), fout.fileno(), end - pos, pos)
                if n == 0:
                    break
                pos += n
        except (AttributeError, OSError):  # no copy_file_range here: copy in Python
            fin.seek(pos)
            while pos < end:
                buf = fin.read(min(end - pos, 1 << 22))
                if not buf:
                    break
                fout.write(buf)
                pos += len(buf)
        if pos != end:
            raise RecordingError(f"{src}: ended at {pos} bytes: expected {end}")


class Publisher:
    """The work folder of ``path`` (held locked) and the publishing of its live file.

    Raises:
        RecordingError: the folder cannot be written, or another process holds
            its lock.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.files = _files(self.path)
        self._lens = [0, 0]  # bytes in each copy
        self._current = 1  # copy published last; the next publish appends to the other
        self._hardlinks = True
        self._fd = self._lock()

    @property
    def live(self) -> Path:
        """The file rerun's file sink writes."""
        return self.files.live

    def _lock(self) -> int:
        folder = self.files.folder
        try:
            folder.mkdir(parents=True, exist_ok=True)
            fd = os.open(folder / _LOCK, os.O_CREAT | os.O_RDWR, 0o644)
        except OSError as exc:
            raise RecordingError(f"{folder}: cannot prepare the recording: {exc}") from exc
        try:
            import fcntl

            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except ImportError:  # no flock on this platform: no guard
            pass
        except OSError:
            os.close(fd)
            raise RecordingError(
                f"{self.path}: another process is writing this recording "
                f"({folder / _LOCK} is locked): expected one run per run folder"
            ) from None
        return fd

    def clear(self) -> None:
        """Remove what a crashed run left in the work folder; start empty copies."""
        for stale in self.files.folder.iterdir():
            if stale.name != _LOCK:
                stale.unlink()
        for c in self.files.copies:
            c.touch()

    def release(self, *, remove: bool = False) -> None:
        """Let go of the lock (after a failed start); ``remove`` the work folder."""
        if remove:
            shutil.rmtree(self.files.folder, ignore_errors=True)
        os.close(self._fd)

    def publish(self) -> None:
        """Make ``recording.rrd`` what the live file holds now (flushed by the caller)."""
        f = self.files
        size = f.live.stat().st_size
        if self._hardlinks:
            target = 1 - self._current
            _append(f.live, f.copies[target], self._lens[target], size)
            self._lens[target] = size
            tmp = f.folder / "publish.tmp"
            try:
                tmp.unlink(missing_ok=True)
                os.link(f.copies[target], tmp)
            except OSError:
                self._hardlinks = False  # e.g. a file system without hard links
            else:
                os.replace(tmp, f.published)
                self._current = target
        if not self._hardlinks:
            tmp = f.folder / "publish.tmp"
            shutil.copyfile(f.live, tmp)
            os.replace(tmp, f.published)

    def finish(self) -> None:
        """The closed live file becomes ``recording.rrd``; the work folder goes."""
        f = self.files
        if f.live.exists():
            os.replace(f.live, f.published)
        self.release(remove=True)


def read_chunks(path: Path) -> tuple[str, list[Any]]:
    """Recording id and every chunk of the recording in ``path`` (crash-left files too).

    Raises:
        RecordingError: the file is not a readable RRD, or holds no recording.
    """
    from rerun.chunk import RrdReader

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "no footer": expected after a crash
            reader = RrdReader(path)
            entries = reader.recordings()
            if not entries:
                raise RecordingError(f"{path}: holds no recording: expected one to resume")
            chunks = list(reader.stream(store=entries[0]))
    except (OSError, RuntimeError, ValueError) as exc:
        raise RecordingError(f"{path}: cannot read the recording to resume: {exc}") from exc
    return entries[0].recording_id, chunks


def read_rows(path: str | Path, *, static: bool = False) -> dict[str, int]:
    """Rows per entity path of a recording: temporal rows, or static ones if ``static``.

    Works on a finished recording and on one left behind by a crash (no
    footer). Meant for tests and checks.

    Raises:
        RecordingError: the file is missing or not a readable RRD.
    """
    from rerun.chunk import RrdReader

    rows: dict[str, int] = {}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "no footer": expected after a crash
            for chunk in RrdReader(path).stream():
                if chunk.is_static == static:
                    rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
    except (OSError, RuntimeError, ValueError) as exc:
        raise RecordingError(f"{path}: cannot read the recording: {exc}") from exc
    return rows
