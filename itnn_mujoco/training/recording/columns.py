"""Columns of many entities in one Arrow record batch: one call to Rerun per batch.

Rerun stores one chunk per entity whichever call made it; what costs is the
call. ``send_columns`` converts its columns through the archetype classes and
hands each chunk to the stream's batcher thread: ≈ 0.1 ms of CPU per entity,
and a fully logged Jaco trial has ~80 entities (a joint's q, error and
torque, each moving body's pose, each figure of the trial views). Rerun's
own :meth:`rerun.chunk.Chunk.from_record_batch` reads one record batch whose
columns name their entity and component in Rerun's field metadata
(``rerun:entity_path``, ``rerun:component``, ``rerun:component_type``,
``rerun:archetype``) and makes the same chunks, one per entity, in one call;
:meth:`rerun.RecordingStream.send_chunks` sends them. :class:`Columns` builds
such a batch: the values through Rerun's component batch classes (so the
Arrow types are Rerun's), the component descriptors from Rerun's archetypes,
the per-row lists around them from numpy offsets (no Python lists). The
chunks hold what ``send_columns`` (or ``log`` for one row) would have sent:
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

__all__ = ["Columns", "components", "series_style"]

_SCALARS = rr.Scalars.descriptor_scalars()
_TRANSLATION = rr.Transform3D.descriptor_translation()
_QUATERNION = rr.Transform3D.descriptor_quaternion()


_FIELDS: dict[tuple[str, str, pa.DataType], pa.Field] = {}
"""Fields made so far: a run sends the same entities (metrics, poses) every trial."""


def _field(entity: str, descriptor: Any, array: pa.Array) -> pa.Field:
    key = (entity, descriptor.component, array.type)
    field = _FIELDS.get(key)
    if field is None:
        if len(_FIELDS) > 8192:  # a long run's it<i> entities: start over
            _FIELDS.clear()
        field = _FIELDS[key] = _new_field(entity, descriptor, array)
    return field


def _new_field(entity: str, descriptor: Any, array: pa.Array) -> pa.Field:
    meta = {
        b"rerun:kind": b"data",
        b"rerun:entity_path": entity.encode(),
        b"rerun:component": descriptor.component.encode(),
    }
    if descriptor.archetype:
        meta[b"rerun:archetype"] = descriptor.archetype.encode()
    if descriptor.component_type:
        meta[b"rerun:component_type"] = descriptor.component_type.encode()
    return pa.field(f"{entity}:{descriptor.component}", array.type, metadata=meta)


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


def series_style(
    names: str | Sequence[str], colors: Sequence[Sequence[int]], width: float
) -> list[tuple[Any, pa.Array]]:
    """The components of ``rr.SeriesLines(names=names, colors=colors, widths=width)``,
    built directly (a trial styles ~24 new entities; the archetype converts slowly).

    ``colors`` are RGB or RGBA (0-255), packed as Rerun's 0xRRGGBBAA.
    """
    rgba = np.array([(*c, 255)[:4] for c in colors], dtype=np.uint32).reshape(-1, 4)
    packed = (rgba[:, 0] << 24) | (rgba[:, 1] << 16) | (rgba[:, 2] << 8) | rgba[:, 3]
    return [
        (_COLORS, pa.array(packed, pa.uint32())),
        (_WIDTHS, pa.array([width], pa.float32())),
        (_NAMES, pa.array([names] if isinstance(names, str) else list(names), pa.utf8())),
    ]


class Columns:
    """One record batch of components of many entities on the same index.

    Args:
        indexes: Timeline name → sequence values (int), one per row; None
            for static data (then ``rows`` rows, 1 by default: a static
            chunk with more rows shows only its last).
        rows: The number of rows when ``indexes`` is None.

    Add components with :meth:`scalars`, :meth:`transforms` or
    :meth:`archetypes`, then :meth:`send` them (one call for every entity).
    """

    def __init__(self, indexes: Mapping[str, Any] | None = None, *, rows: int = 1) -> None:
        self._index_names: list[str] | None = None
        self._fields: list[pa.Field] = []
        self._arrays: list[pa.Array] = []
        if indexes is not None:
            self._index_names = list(indexes)
            for name, values in indexes.items():
                arr = pa.array(np.asarray(values, dtype=np.int64))
                self._fields.append(pa.field(name, pa.int64(), nullable=False))
                self._arrays.append(arr)
            rows = len(self._arrays[0]) if self._arrays else 0
            if any(len(a) != rows for a in self._arrays):
                raise RecordingError(
                    f"Columns: index lengths {[len(a) for a in self._arrays]}: expected equal"
                )
        self.rows = int(rows)
        self._unit = pa.array(np.arange(self.rows + 1, dtype=np.int32))  # one instance per row
        self._names: set[str] = set()

    def __len__(self) -> int:
        """The number of component columns added."""
        return len(self._arrays) - len(self._index_names or ())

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
        column = pa.ListArray.from_arrays(offsets, values)
        field = _field(entity, descriptor, column)
        if field.name in self._names:
            raise RecordingError(f"Columns: {field.name} added twice: expected once per batch")
        self._names.add(field.name)
        self._fields.append(field)
        self._arrays.append(column)

    def scalars(self, entity: str, values: np.ndarray) -> None:
        """``rr.Scalars`` of ``entity``: (rows,) one series, or (rows, m) m series."""
        arr = np.ascontiguousarray(values, dtype=np.float64)
        per_row = 1 if arr.ndim == 1 else arr.shape[1]
        self.add(entity, _SCALARS, pa.array(arr.reshape(-1)), per_row)

    def transforms(self, entity: str, translation: np.ndarray, quaternion: np.ndarray) -> None:
        """``rr.Transform3D`` of ``entity``: translations (rows, 3), quaternions (x, y, z, w)."""
        t = rr.components.Translation3DBatch(translation).as_arrow_array()
        self.add(entity, _TRANSLATION, t)
        self.add(entity, _QUATERNION, rr.components.RotationQuatBatch(quaternion).as_arrow_array())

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

    def send(self, rec: rr.RecordingStream) -> None:
        """Send every entity's chunk to ``rec`` (nothing if no component was added)."""
        if not len(self):
            return
        batch = pa.RecordBatch.from_arrays(self._arrays, schema=pa.schema(self._fields))
        rec.send_chunks(Chunk.from_record_batch(batch, index=self._index_names))
