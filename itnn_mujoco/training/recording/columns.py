"""Columns of many entities built at once and sent to Rerun in one call.

Rerun stores one chunk per entity whichever call made it; what costs is the
way there. ``send_columns`` converts its columns through the archetype
classes and hands each chunk to the stream's batcher thread: ≈ 0.1 ms of CPU
per entity, and a fully logged Jaco trial has ~100 entities (a joint's q,
error and torque, each moving body's pose, each figure of the trial views,
their legend styles). :class:`Columns` builds the columns from numpy arrays
(views, no Python lists) through Rerun's component batch classes (so the
Arrow types are Rerun's), with the component descriptors of Rerun's
archetypes, makes each entity's chunk with :meth:`rerun.chunk.Chunk.from_columns`
(what ``send_columns`` does, without the conversions) and sends them all with
one :meth:`rerun.RecordingStream.send_chunks`. The chunks hold what
``send_columns`` (or ``log`` for one row) would have sent:
``tests/training/test_recording_columns.py`` reads both back and compares
them row by row.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pyarrow as pa
import rerun as rr
from rerun.chunk import Chunk

from itnn_mujoco.errors import RecordingError

__all__ = ["Columns", "components", "line_strip", "send", "series_style"]

_SCALARS = rr.Scalars.descriptor_scalars()
_TRANSLATION = rr.Transform3D.descriptor_translation()
_QUATERNION = rr.Transform3D.descriptor_quaternion()
# Rerun's own Arrow types of a translation and a quaternion (fixed-size lists of float32)
_VEC3 = rr.components.Translation3DBatch(np.zeros((1, 3), np.float32)).as_arrow_array().type
_QUAT = rr.components.RotationQuatBatch(np.zeros((1, 4), np.float32)).as_arrow_array().type
_STRIP = rr.components.LineStrip3DBatch([np.zeros((2, 3), np.float32)]).as_arrow_array().type
_STRIPS = rr.LineStrips3D.descriptor_strips()
_STRIP_COLORS = rr.LineStrips3D.descriptor_colors()
_STRIP_RADII = rr.LineStrips3D.descriptor_radii()


class _Index:
    """A timeline column as :meth:`Chunk.from_columns` reads it."""

    __slots__ = ("array", "name")

    def __init__(self, name: str, array: pa.Array) -> None:
        self.name, self.array = name, array

    def timeline_name(self) -> str:
        return self.name

    def as_arrow_array(self) -> pa.Array:
        return self.array


class _Column:
    """A component column (one list of instances per row) as :meth:`Chunk.from_columns` reads it."""

    __slots__ = ("array", "descriptor")

    def __init__(self, descriptor: Any, array: pa.Array) -> None:
        self.descriptor, self.array = descriptor, array

    def component_descriptor(self) -> Any:
        return self.descriptor

    def as_arrow_array(self) -> pa.Array:
        return self.array


def components(*archetypes: Any) -> list[tuple[Any, pa.Array]]:
    """(descriptor, Arrow values) of every component of ``archetypes``: one row's worth."""
    return [
        (batch.component_descriptor(), batch.as_arrow_array())
        for arch in archetypes
        for batch in arch.as_component_batches()
    ]


_NAMES = rr.SeriesLines.descriptor_names()
_COLORS = rr.SeriesLines.descriptor_colors()
_WIDTHS = rr.SeriesLines.descriptor_widths()


def _packed(colors: Sequence[Sequence[int]]) -> pa.Array:
    """RGB or RGBA colours (0-255) as Rerun's 0xRRGGBBAA."""
    rgba = np.array([(*c, 255)[:4] for c in colors], dtype=np.uint32).reshape(-1, 4)
    return pa.array((rgba[:, 0] << 24) | (rgba[:, 1] << 16) | (rgba[:, 2] << 8) | rgba[:, 3])


def line_strip(
    points: np.ndarray, color: Sequence[int], radius: float
) -> list[tuple[Any, pa.Array]]:
    """The components of ``rr.LineStrips3D([points], colors=[color], radii=[radius])``,
    built directly (the archetype converts a 800-point strip in ≈ 0.9 ms)."""
    flat = pa.array(np.ascontiguousarray(points, dtype=np.float32).reshape(-1))
    vertices = pa.FixedSizeListArray.from_arrays(flat, type=_VEC3)
    strip = pa.ListArray.from_arrays(
        pa.array(np.array([0, len(vertices)], dtype=np.int32)), vertices, type=_STRIP
    )
    return [
        (_STRIPS, strip),
        (_STRIP_RADII, pa.array([radius], pa.float32())),
        (_STRIP_COLORS, _packed([color])),
    ]


def series_style(
    names: str | Sequence[str], colors: Sequence[Sequence[int]], width: float
) -> list[tuple[Any, pa.Array]]:
    """The components of ``rr.SeriesLines(names=names, colors=colors, widths=width)``,
    built directly (a trial styles ~24 new entities; the archetype converts slowly).

    ``colors`` are RGB or RGBA (0-255), packed as Rerun's 0xRRGGBBAA.
    """
    return [
        (_COLORS, _packed(colors)),
        (_WIDTHS, pa.array([width], pa.float32())),
        (_NAMES, pa.array([names] if isinstance(names, str) else list(names), pa.utf8())),
    ]


class Columns:
    """Components of many entities on the same index, sent in one call.

    Args:
        indexes: Timeline name → sequence values (int), one per row; None
            for static data (then ``rows`` rows, 1 by default: a static
            chunk with more rows shows only its last).
        rows: The number of rows when ``indexes`` is None.

    Add components with :meth:`scalars`, :meth:`transforms`,
    :meth:`archetypes` or :meth:`components`, then :meth:`send` them.
    """

    def __init__(self, indexes: Mapping[str, Any] | None = None, *, rows: int = 1) -> None:
        self._index: list[_Index] = []
        for name, values in (indexes or {}).items():
            self._index.append(_Index(name, pa.array(np.asarray(values, dtype=np.int64))))
        if self._index:
            lengths = [len(c.array) for c in self._index]
            if len(set(lengths)) > 1:
                raise RecordingError(f"Columns: index lengths {lengths}: expected equal")
            rows = lengths[0]
        self.rows = int(rows)
        self.static = indexes is None
        self._unit = pa.array(np.arange(self.rows + 1, dtype=np.int32))  # one instance per row
        self._entities: dict[str, dict[str, _Column]] = {}

    def __len__(self) -> int:
        """The number of entities with components."""
        return len(self._entities)

    def add(self, entity: str, descriptor: Any, values: pa.Array, per_row: int = 1) -> None:
        """Component ``descriptor`` of ``entity``: ``per_row`` instances of ``values`` a row.

        ``values`` is the flat Arrow array of ``rows · per_row`` instances (a
        Rerun component batch's ``as_arrow_array()``).
        """
        if len(values) != self.rows * per_row:
            raise RecordingError(
                f"Columns: {entity} {descriptor.component} has {len(values)} values: "
                f"expected {self.rows} rows × {per_row}"
            )
        if per_row == 1:
            offsets = self._unit
        else:
            offsets = pa.array(np.arange(self.rows + 1, dtype=np.int32) * np.int32(per_row))
        columns = self._entities.setdefault(entity, {})
        if descriptor.component in columns:
            raise RecordingError(
                f"Columns: {entity} {descriptor.component} added twice: expected once per batch"
            )
        columns[descriptor.component] = _Column(
            descriptor, pa.ListArray.from_arrays(offsets, values)
        )

    def scalars(self, entity: str, values: np.ndarray) -> None:
        """``rr.Scalars`` of ``entity``: (rows,) one series, or (rows, m) m series."""
        arr = np.ascontiguousarray(values, dtype=np.float64)
        per_row = 1 if arr.ndim == 1 else arr.shape[1]
        self.add(entity, _SCALARS, pa.array(arr.reshape(-1)), per_row)

    def transforms(self, entity: str, translation: np.ndarray, quaternion: np.ndarray) -> None:
        """``rr.Transform3D`` of ``entity``: translations (rows, 3), quaternions (x, y, z, w)."""
        for descriptor, kind, values in (
            (_TRANSLATION, _VEC3, translation),
            (_QUATERNION, _QUAT, quaternion),
        ):
            flat = pa.array(np.ascontiguousarray(values, dtype=np.float32).reshape(-1))
            self.add(entity, descriptor, pa.FixedSizeListArray.from_arrays(flat, type=kind))

    def archetypes(self, entity: str, *archetypes: Any) -> None:
        """Every component of ``archetypes`` (e.g. ``rr.SeriesLines(...)``) as ``entity``'s one row,
        as ``rr.log(entity, *archetypes)`` would log them."""
        self.components(entity, components(*archetypes))

    def components(self, entity: str, parts: Sequence[tuple[Any, pa.Array]]) -> None:
        """``entity``'s one row from :func:`components` (converted once, added to many)."""
        if self.rows != 1:
            raise RecordingError(f"Columns: {entity}: archetypes fill one row, not {self.rows}")
        for descriptor, values in parts:
            self.add(entity, descriptor, values, per_row=len(values))

    def chunks(self) -> list[Chunk]:
        """One chunk per entity."""
        return [
            Chunk.from_columns(entity, self._index, list(columns.values()))
            for entity, columns in self._entities.items()
        ]

    def send(self, rec: rr.RecordingStream) -> None:
        """Send every entity's chunk to ``rec`` in one call (nothing if none was added)."""
        send(rec, self)


def send(rec: rr.RecordingStream, *batches: Columns) -> None:
    """Send the chunks of all ``batches`` to ``rec`` in one call (nothing if all are empty)."""
    chunks = [c for batch in batches for c in batch.chunks()]
    if chunks:
        rec.send_chunks(chunks)
