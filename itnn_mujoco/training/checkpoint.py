"""Atomic checkpoints: a run can be killed at any instant and resumed.

A checkpoint is one ``.npz`` file holding the controller's arrays
(:meth:`IterativeNNController.state_dict`) and a JSON document (``meta``):
the task, the configuration, the per-iteration history and a format
version. It is written to a temporary file in the same folder, flushed to
disk, and moved over the old one with :func:`os.replace`, so the file on disk
is always either the previous or the new complete checkpoint, never a torn
one (a ``kill -9`` at any instant loses at most the trial in flight).
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from itnn_mujoco.atomic import atomic_open
from itnn_mujoco.errors import CheckpointError

__all__ = ["FORMAT", "load_checkpoint", "save_checkpoint"]

FORMAT = "itnn_mujoco.training.checkpoint/1"


def save_checkpoint(path: str | Path, arrays: Mapping[str, np.ndarray], meta: dict) -> None:
    """Write ``arrays`` and ``meta`` to ``path`` atomically.

    Args:
        path: destination ``.npz`` file (its folder must exist).
        arrays: name → array (the controller's state).
        meta: JSON-serialisable document; ``"format"`` is added.
    """
    path = Path(path)
    doc = dict(meta, format=FORMAT)
    with atomic_open(path, "wb") as fh:  # tmp + fsync + os.replace; the umask's mode
        np.savez(
            fh,
            __meta__=np.frombuffer(json.dumps(doc).encode(), dtype=np.uint8),
            **{k: np.asarray(v) for k, v in arrays.items()},
        )


def load_checkpoint(path: str | Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Read a checkpoint written by :func:`save_checkpoint`.

    Returns:
        (arrays, meta).

    Raises:
        CheckpointError: missing, unreadable or of another format.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no checkpoint here (expected a file written by itnn train)")
    expected = "expected a checkpoint.npz written by itnn train"
    try:
        is_zip = zipfile.is_zipfile(path)
    except OSError as exc:
        raise CheckpointError(f"{path}: unreadable ({exc.strerror or exc})") from None
    if not is_zip:  # np.load would try it as a pickle and advise allow_pickle
        raise CheckpointError(f"{path}: not a checkpoint (not an .npz archive; {expected})")
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except ValueError as exc:
        what = (
            "it holds Python objects, which a checkpoint never does"
            if "pickle" in str(exc)
            else "an array in it cannot be read"
        )
        raise CheckpointError(f"{path}: not a checkpoint ({what}; {expected})") from None
    except (OSError, zipfile.BadZipFile, EOFError, KeyError) as exc:
        raise CheckpointError(
            f"{path}: not a checkpoint (a damaged .npz archive: {type(exc).__name__}; {expected})"
        ) from None
    raw = arrays.pop("__meta__", None)
    if raw is None:
        raise CheckpointError(f"{path}: not an itnn_mujoco checkpoint (no metadata)")
    try:
        meta = json.loads(raw.tobytes().decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"{path}: corrupt checkpoint metadata ({exc})") from None
    if meta.get("format") != FORMAT:
        raise CheckpointError(
            f"{path}: checkpoint format {meta.get('format')!r}, expected {FORMAT!r}"
        )
    return arrays, meta
