"""The environment's fast path per control step, compiled: controls in, state out.

:meth:`~.environment.PickPlaceTask.apply_action` clips the torque, writes it
and the finger targets of instant k into ``mjData.ctrl``;
:meth:`~.environment.PickPlaceEnvironment.step_state` reads x = (q, q̇) back.
Compiled with numba (``cache=True``) each is one call instead of four or five
numpy calls; MuJoCo's step itself stays the bindings' ``mj_step2`` /
``mj_step`` / ``mj_step1`` (their errors, their GIL release). ``ITNN_KERNEL=0``
(or no numba) runs the numpy versions beside them, the same bits: the clip is
``min(max(u, lo), hi)`` both ways, NaN kept (MuJoCo then flags the control).
"""

from __future__ import annotations

import numpy as np

from itnn_mujoco.core.kernel import enabled  # the one ITNN_KERNEL switch

__all__ = ["bound", "read_state_numpy", "write_controls_numpy"]


def write_controls_numpy(action, lo, hi, applied, ctrl, arm, targets, row, fingers) -> None:
    """``applied`` = action clipped to [lo, hi]; ``ctrl[arm]`` = applied and, if
    ``row`` ≥ 0, ``ctrl[fingers]`` = ``targets[row]``."""
    np.minimum(np.maximum(action, lo, out=applied), hi, out=applied)
    ctrl[arm] = applied
    if row >= 0:
        ctrl[fingers] = targets[row]


def read_state_numpy(qpos, qadr, qvel, dadr) -> np.ndarray:
    """x = (qpos[qadr], qvel[dadr]), a new array."""
    return np.concatenate((qpos[qadr], qvel[dadr]))


def _write_controls(action, lo, hi, applied, ctrl, arm, targets, row, fingers):  # pragma: no cover
    for j in range(action.shape[0]):
        v = action[j]
        if v < lo[j]:  # as np.maximum: v unless below (NaN stays NaN)
            v = lo[j]
        if v > hi[j]:  # as np.minimum: v unless above
            v = hi[j]
        applied[j] = v
        ctrl[arm[j]] = v
    if row >= 0:
        for j in range(fingers.shape[0]):
            ctrl[fingers[j]] = targets[row, j]


def _read_state(qpos, qadr, qvel, dadr):  # pragma: no cover (compiled)
    n = qadr.shape[0]
    x = np.empty(n + dadr.shape[0])
    for j in range(n):
        x[j] = qpos[qadr[j]]
    for j in range(dadr.shape[0]):
        x[n + j] = qvel[dadr[j]]
    return x


def _compile():
    try:
        import numba
    except ImportError:  # pragma: no cover - numba is a dependency
        return None
    try:
        jit = numba.njit(cache=True, nogil=True)
        return jit(_write_controls), jit(_read_state)
    except RuntimeError:  # pragma: no cover - no writable cache location: per process
        jit = numba.njit(cache=False, nogil=True)
        return jit(_write_controls), jit(_read_state)


_COMPILED = _compile() if enabled() else None


def bound() -> tuple:
    """(write_controls, read_state) for an environment: compiled, or the numpy pair with
    ``ITNN_KERNEL=0`` (read when the environment is made)."""
    if _COMPILED is not None and enabled():
        return _COMPILED
    return write_controls_numpy, read_state_numpy
