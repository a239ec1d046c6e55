"""The MuJoCo model as Rerun sees it: visual geoms, meshes, bodies, the camera.

What :class:`~.recorder.Recorder` logs under ``scene/``: every visual geom of
the model once (static: real meshes from ``mesh_vert``/``mesh_face``, the
primitives as Rerun primitives) and the bodies' poses.
"""

from __future__ import annotations

import re
from collections.abc import Collection
from typing import Any, NamedTuple

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

__all__ = [
    "GeomVisual",
    "body_entities",
    "entity_part",
    "eye_for",
    "log_geom",
    "mesh_arrays",
    "moving_bodies",
    "scene_geoms",
    "xyzw",
]

# MuJoCo geom types (mjtGeom), kept as ints so the module works on any mujoco.
_PLANE, _HFIELD, _SPHERE, _CAPSULE, _ELLIPSOID, _CYLINDER, _BOX, _MESH = range(8)
_INFINITE_PLANE_HALF_SIZE = 2.0  # [m] drawn half-size of a plane declared infinite (size 0)


def entity_part(name: str, fallback: str) -> str:
    """An entity path part for a MuJoCo name.

    Composer prefixes names with ``/`` (``jaco_arm/jaco_hand/pinch``), which
    would nest entities and so compose their transforms: slashes become dots.
    Characters other than letters, digits, ``_``, ``-`` and ``.`` become ``_``.
    An empty name gives ``fallback``.
    """
    text = name.strip("/").replace("/", ".")
    text = re.sub(r"[^A-Za-z0-9_.\-]", "_", text)
    return text or fallback


def xyzw(quat_wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo quaternions (w, x, y, z) → Rerun's (x, y, z, w), shape (..., 4)."""
    return np.ascontiguousarray(np.asarray(quat_wxyz, dtype=np.float32)[..., [1, 2, 3, 0]])


def mesh_arrays(model: Any, mesh_id: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertices (nv, 3), triangles (nf, 3) and vertex normals (nv, 3) of a mesh.

    Vertices are in the mesh frame, which MuJoCo has already aligned with the
    geom frame (geom_pos/geom_quat place it on the body). Normals are area
    weighted averages of the face normals.
    """
    v0, nv = int(model.mesh_vertadr[mesh_id]), int(model.mesh_vertnum[mesh_id])
    f0, nf = int(model.mesh_faceadr[mesh_id]), int(model.mesh_facenum[mesh_id])
    verts = np.asarray(model.mesh_vert[v0 : v0 + nv], dtype=np.float32)
    faces = np.asarray(model.mesh_face[f0 : f0 + nf], dtype=np.uint32)
    tri = verts[faces]  # (nf, 3, 3)
    face_n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # (nf, 3), |n| = 2·area
    normals = np.zeros_like(verts)
    for c in range(3):
        np.add.at(normals, faces[:, c], face_n)
    norm = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.where(norm > 0, normals / np.maximum(norm, 1e-12), np.float32([0, 0, 1]))
    return verts, faces, normals.astype(np.float32)


class GeomVisual(NamedTuple):
    """One visual geom of a model, as :func:`scene_geoms` finds it."""

    geom_id: int
    body_id: int
    entity: str  # "scene/<body>/<geom>"
    kind: int  # mjtGeom
    pos: np.ndarray  # (3,) in the body frame [m]
    quat: np.ndarray  # (4,) w, x, y, z in the body frame
    size: np.ndarray  # (3,) geom_size [m]
    rgba: tuple[int, int, int, int]
    mesh_id: int  # -1 unless kind is a mesh


def _name(model: Any, kind: str, i: int) -> str:
    import mujoco

    return mujoco.mj_id2name(model, getattr(mujoco.mjtObj, kind), i) or ""


def body_entities(model: Any) -> list[str]:
    """Entity path ``scene/<body>`` of every body (index = body id), unique."""
    seen: set[str] = set()
    out = []
    for b in range(model.nbody):
        part = "world" if b == 0 else entity_part(_name(model, "mjOBJ_BODY", b), f"body{b}")
        if part in seen:
            part = f"{part}_{b}"
        seen.add(part)
        out.append(f"scene/{part}")
    return out


def _geom_rgba(model: Any, g: int) -> tuple[int, int, int, int]:
    rgba = np.asarray(model.geom_rgba[g], dtype=float)
    mat = int(model.geom_matid[g])
    # MuJoCo's renderer uses the material colour when the geom keeps the default rgba.
    if mat >= 0 and np.allclose(rgba, (0.5, 0.5, 0.5, 1.0)):
        rgba = np.asarray(model.mat_rgba[mat], dtype=float)
    return tuple(round(255 * min(max(c, 0.0), 1.0)) for c in rgba)  # type: ignore[return-value]


def scene_geoms(model: Any, groups: Collection[int] = (0, 1, 2)) -> list[GeomVisual]:
    """The geoms a viewer should draw: visual groups, not transparent, drawable types.

    ``groups`` are the geom groups MuJoCo's viewer shows by default (0, 1, 2);
    collision-only geoms conventionally live in groups 3 to 5. Height fields
    and SDF geoms are skipped.
    """
    bodies = body_entities(model)
    seen: set[str] = set()
    out = []
    for g in range(model.ngeom):
        kind = int(model.geom_type[g])
        if kind not in (_PLANE, _SPHERE, _CAPSULE, _ELLIPSOID, _CYLINDER, _BOX, _MESH):
            continue
        if int(model.geom_group[g]) not in groups:
            continue
        rgba = _geom_rgba(model, g)
        if rgba[3] == 0:
            continue
        b = int(model.geom_bodyid[g])
        part = entity_part(_name(model, "mjOBJ_GEOM", g), f"geom{g}")
        entity = f"{bodies[b]}/{part}"
        if entity in seen:
            entity = f"{entity}_{g}"
        seen.add(entity)
        out.append(
            GeomVisual(
                geom_id=g,
                body_id=b,
                entity=entity,
                kind=kind,
                pos=np.array(model.geom_pos[g], dtype=np.float32),
                quat=np.array(model.geom_quat[g], dtype=np.float32),
                size=np.array(model.geom_size[g], dtype=np.float32),
                rgba=rgba,
                mesh_id=int(model.geom_dataid[g]) if kind == _MESH else -1,
            )
        )
    return out


def moving_bodies(model: Any) -> np.ndarray:
    """Ids of bodies that can move relative to the world (not welded, or mocap)."""
    weld = np.asarray(model.body_weldid)
    mocap = np.asarray(model.body_mocapid)
    ids = [b for b in range(1, model.nbody) if weld[b] != 0 or mocap[b] >= 0]
    return np.asarray(ids, dtype=int)


def eye_for(model: Any) -> rrb.EyeControls3D:
    """A 3D camera that frames the model: MuJoCo's ``stat.center`` seen from
    the front left, above, at 1.8 × ``stat.extent``."""
    center = np.asarray(model.stat.center, dtype=float)
    dist = 1.8 * float(model.stat.extent)
    az, el = np.deg2rad(-150.0), np.deg2rad(28.0)
    offset = dist * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    return rrb.EyeControls3D(
        kind=rrb.Eye3DKind.Orbital,
        position=(center + offset).tolist(),
        look_target=center.tolist(),
        eye_up=[0.0, 0.0, 1.0],
    )


def log_geom(rec: rr.RecordingStream, model: Any, gv: GeomVisual) -> None:
    """Log one visual geom, static: its pose in the body frame and its shape."""
    log = rec.log
    log(
        gv.entity,
        rr.Transform3D(translation=gv.pos, quaternion=xyzw(gv.quat)),
        static=True,
    )
    solid = rr.components.FillMode.Solid
    color = [gv.rgba]
    sx, sy, sz = (float(s) for s in gv.size)
    if gv.kind == _MESH:
        verts, faces, normals = mesh_arrays(model, gv.mesh_id)
        arch: Any = rr.Mesh3D(
            vertex_positions=verts,
            triangle_indices=faces,
            vertex_normals=normals,
            albedo_factor=gv.rgba,
        )
    elif gv.kind == _PLANE:
        hx = sx if sx > 0 else _INFINITE_PLANE_HALF_SIZE
        hy = sy if sy > 0 else _INFINITE_PLANE_HALF_SIZE
        arch = rr.Mesh3D(
            vertex_positions=[[-hx, -hy, 0], [hx, -hy, 0], [hx, hy, 0], [-hx, hy, 0]],
            triangle_indices=[[0, 1, 2], [0, 2, 3]],
            vertex_normals=[[0, 0, 1]] * 4,
            albedo_factor=gv.rgba,
        )
    elif gv.kind == _BOX:
        arch = rr.Boxes3D(half_sizes=[[sx, sy, sz]], colors=color, fill_mode=solid)
    elif gv.kind == _SPHERE:
        arch = rr.Ellipsoids3D(half_sizes=[[sx, sx, sx]], colors=color, fill_mode=solid)
    elif gv.kind == _ELLIPSOID:
        arch = rr.Ellipsoids3D(half_sizes=[[sx, sy, sz]], colors=color, fill_mode=solid)
    elif gv.kind == _CAPSULE:  # Rerun's capsule starts at its origin and runs along +z
        arch = rr.Capsules3D(
            lengths=[2 * sy],
            radii=[sx],
            translations=[[0, 0, -sy]],
            colors=color,
            fill_mode=solid,
        )
    else:  # cylinder, centred
        arch = rr.Cylinders3D(
            lengths=[2 * sy], radii=[sx], centers=[[0, 0, 0]], colors=color, fill_mode=solid
        )
    log(gv.entity, arch, static=True)
