"""The trial loop's per-step bookkeeping, one compiled call each (numpy reference beside it).

:func:`~itnn_mujoco.training.loop.run_trial` keeps, per control step, the
requested control, the clipped one it applies and the state reached, in rows
of arrays allocated once per trial (reduced once, after the loop). Two calls
do that per step (:func:`bound` gives the pair for a trial):

- ``clip_and_keep(k, u, lo, hi, torque, requested)``: is the control finite;
  clip it to the limits into ``torque[k]``, keep the request in ``requested[k]``;
- ``keep_state(i, x, states)``: keep x(k+1) in ``states[i]``; is it finite.

Compiled with numba (``cache=True``, as the controller's kernel) they cost
one call each instead of five numpy calls; ``ITNN_KERNEL=0`` (or no numba)
runs the numpy versions, :func:`clip_and_keep_numpy` and
:func:`keep_state_numpy`, which give the same values bit for bit (the clip
is ``min(max(u, lo), hi)`` in both; ``tests/training/test_loop_equivalence.py``).
Finite means no NaN or ±inf anywhere (the numpy versions test the sum,
which for values below ~1e307 is the same).
"""

from __future__ import annotations

import math

import numpy as np

from itnn_mujoco.core.kernel import enabled  # the one ITNN_KERNEL switch

__all__ = ["bound", "clip_and_keep_numpy", "compiled", "keep_state_numpy"]

_total = np.add.reduce  # as ndarray.sum, without its Python-level wrapper


def clip_and_keep_numpy(
    k: int, u: np.ndarray, lo: np.ndarray, hi: np.ndarray, torque: np.ndarray, requested: np.ndarray
) -> bool:
    """False if ``u`` is not finite (nothing kept); else ``torque[k]`` = u clipped to
    [lo, hi] and ``requested[k]`` = u."""
    if not math.isfinite(_total(u)):
        return False
    row = torque[k]
    np.minimum(np.maximum(u, lo, out=row), hi, out=row)
    requested[k] = u
    return True


def keep_state_numpy(i: int, x: np.ndarray, states: np.ndarray) -> bool:
    """``states[i]`` = x; whether x is finite."""
    states[i] = x
    return math.isfinite(_total(x))


def _clip_and_keep(k, u, lo, hi, torque, requested):  # pragma: no cover (compiled)
    n = u.shape[0]
    for j in range(n):
        if not math.isfinite(u[j]):
            return False
    for j in range(n):
        v = u[j]
        requested[k, j] = v
        # np.maximum(u, lo) keeps u unless u < lo, np.minimum(·, hi) unless above hi
        if v < lo[j]:
            v = lo[j]
        if v > hi[j]:
            v = hi[j]
        torque[k, j] = v
    return True


def _keep_state(i, x, states):  # pragma: no cover (compiled)
    finite = True
    for j in range(x.shape[0]):
        v = x[j]
        states[i, j] = v
        if not math.isfinite(v):
            finite = False
    return finite


def _compile():
    try:
        import numba
    except ImportError:  # pragma: no cover - numba is a dependency
        return None
    try:
        jit = numba.njit(cache=True, nogil=True)
        return jit(_clip_and_keep), jit(_keep_state)
    except RuntimeError:  # pragma: no cover - no writable cache location: per process
        jit = numba.njit(cache=False, nogil=True)
        return jit(_clip_and_keep), jit(_keep_state)


_COMPILED = _compile() if enabled() else None


def compiled() -> bool:
    """Whether the loop runs the compiled bookkeeping (numba present, ``ITNN_KERNEL`` not 0)."""
    return _COMPILED is not None and enabled()


def bound() -> tuple:
    """(clip_and_keep, keep_state) for one trial: the compiled pair or the numpy pair."""
    if compiled():
        return _COMPILED
    return clip_and_keep_numpy, keep_state_numpy
