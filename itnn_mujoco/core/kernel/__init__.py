"""The controller's per-step path compiled with numba: basis, modification (12)–(24), law (25).

Three modules, by concern: ``linalg.py`` (the hand-written small-matrix linear
algebra), ``step.py`` (the step functions and their packed arguments,
:class:`StepArgs`) and ``coverage.py`` (which configurations the kernel
implements: the modification's rule answers). :func:`pack` is the one place
that fills the arguments from a controller's parts.

The readable reference is the numpy code of :mod:`~itnn_mujoco.core.basis`,
:mod:`~itnn_mujoco.core.modification` and :mod:`~itnn_mujoco.core.law`; this
module computes the same quantities for one control step in one compiled
call, with the equation numbers beside the code, and agrees with the
reference to round-off (``tests/core/test_kernel.py``). What it does differently:

- no per-step allocation: every intermediate lives in work arrays made once
  per controller (:class:`Workspace`);
- only the SVD parts the modification needs: the singular values of Ĝ and,
  when p < n, the singular vectors of the n − p directions at or below T, the
  singular values of M and its polar factor λ = U₂V₂ᵀ (never U₂ S₂ V₂ᵀ in
  full, never W̄ = Ŵ + Fβ: the law needs only f̄ and Ḡ). The SVDs are
  one-sided Jacobi (Hestenes) sweeps, which for n ≤ 7 cost less than one
  LAPACK call's overhead;
- one LU factorisation of Ḡ serves both |det Ḡ| and the solve of law (25);
- the floor (``ControllerConfig.floor``, modification._modify_floor), for
  which Ḡ = V max(Λ, g₀) Vᵀ is unique for every Ĝ: a cyclic Jacobi
  eigendecomposition of (Ĝ + Ĝᵀ)/2, the singular values of Ĝ (for the
  record's σ_min) without vectors, one Cholesky solve with AᵀA for
  f̄ = f̂ + X (AᵀA)⁻¹ Aᵀ F[:, :L] φ, and law (25) solved with the same
  eigendecomposition (Ḡ⁻¹ = V max(Λ, g₀)⁻¹ Vᵀ, |det Ḡ| = Π max(λ, g₀)).
  The level g₀ = a + b‖φ‖ comes in as the caller's two numbers (the
  controller's ``floor_coefficients``); the kernel computes ‖φ‖. With the
  probe (``ControllerConfig.probe``) the floor is taken in its metric P(k)
  (the caller's Cholesky factors: two triangular solves more) and its
  excitation d(k) is added to the control;
- observe (the error of the next sample) and act (the control at it) fused in
  one call for a trial loop (:func:`observe_act`);
- the controller calls both through their compiled entry points, bound once per
  trial for its argument types (:func:`bound`): numba's dispatch, which types
  every one of the ~30 packed arguments at each call, runs once per trial.

Covered (:func:`covers`; anything else runs the numpy path): every basis kind,
and every rule of :mod:`~itnn_mujoco.core.rules` whose ``compiled`` is true (law
(11), the threshold rule without ``svd_alignment``, the floor, the floor in the
probe's metric). The departures that act at a trial's
boundaries (core/stages/) never touch the step. Where the SVD is not unique (singular
values exactly equal to zero, e.g. Ĝ = 0 at the first trial) the kernel picks
the null-space bases as LAPACK does for Ĝ = 0 (the identity) and otherwise any
orthonormal completion: Ḡ may then differ from the reference by more than
round-off, as it may between two LAPACK builds; Theorem 1 holds for both.
The floor has no such choice: the kernel finishes every step of it itself.
A step the kernel cannot finish (a non-finite input, a Jacobi sweep that does
not converge, a degenerate M, an AᵀA that is not numerically positive
definite) returns :data:`FALLBACK` and the caller runs the numpy path for
that step.

Compilation is cached on disk (numba ``cache=True``): in the package's
``__pycache__`` when it is writable, else (an installed, read-only tree) in
numba's user-wide cache directory (``~/.cache/numba``, or ``NUMBA_CACHE_DIR``).
The environment variable ``ITNN_KERNEL=0`` switches the kernel off.
"""

from __future__ import annotations

import os

import numpy as np

from itnn_mujoco.core.kernel.coverage import covers
from itnn_mujoco.core.kernel.linalg import numba
from itnn_mujoco.core.kernel.step import (
    BASIS_KINDS,
    FALLBACK,
    OK,
    SINGULAR_PIVOT,
    SINGULAR_SIGMA,
    ObserveArgs,
    StepArgs,
    Workspace,
    control_step,
    observe_act,
)

__all__ = [
    "BASIS_KINDS",
    "FALLBACK",
    "OK",
    "SINGULAR_PIVOT",
    "SINGULAR_SIGMA",
    "ObserveArgs",
    "StepArgs",
    "Workspace",
    "available",
    "bound",
    "control_step",
    "covers",
    "enabled",
    "observe_act",
    "pack",
]

_NO_METRIC = np.zeros((1, 1, 1))  # the metric argument without one (unused)


def available() -> bool:
    """Whether numba imported (the kernel can run at all)."""
    return numba is not None


def enabled() -> bool:
    """Whether the kernel is to be used: numba present and ``ITNN_KERNEL`` not ``0``."""
    return available() and os.environ.get("ITNN_KERNEL", "1").strip() not in ("0", "false", "no")


def bound(fn, *args):
    """The compiled entry point of ``fn`` (a step function) for arguments of the types
    of ``args``, compiled (or loaded from the cache) if not yet.

    Calling it skips numba's dispatch (typing every argument, then choosing the
    overload): about 1 µs a call with a step's ~30 packed arguments, measured. It
    checks no type: the caller passes arguments typed as ``args`` (the same packed
    tuples; k an int, vectors 1-D C-contiguous float64).
    """
    if numba is None:  # pragma: no cover
        return fn
    sig = tuple(numba.typeof(a) for a in args)
    if sig not in fn.overloads:
        fn.compile(sig)
    return fn.overloads[sig].entry_point


def pack(ctrl, trial, ws: Workspace) -> tuple[tuple, tuple]:
    """The step's arguments for one trial of ``ctrl`` (an IterativeNNController), its
    :class:`~itnn_mujoco.core.trial.Trial` and work arrays: arrays shared, not copied;
    the floor's level and metric as the controller has them now (read at each
    start_trial).

    Returns:
        (step, observe): a :class:`StepArgs` and an :class:`ObserveArgs` as plain
        tuples, what :func:`control_step` and :func:`observe_act` take
        (``StepArgs(*step)`` reads one back by name).
    """
    prob, basis, rule = ctrl.problem, ctrl.basis, ctrl.rule
    m = prob.m
    none = np.zeros((1, m))
    metric = rule.metric
    probing = trial.dither is not None
    g0_const, g0_per_norm = (float(v) for v in ctrl.floor_coefficients())
    step = StepArgs(
        x_d=prob.x_d,
        inv_scale=1.0 / basis.scale,
        C=prob.C,
        z_d=ctrl.target,
        e_prev=ctrl.e_prev,
        gain=ctrl.K,
        W=ctrl.networks.W,
        F=ctrl.networks.F,
        kind=BASIS_KINDS[basis.kind],
        centres=basis.centres if basis.centres is not None else none,
        width=float(basis.width),
        exponents=basis.exponents if basis.exponents is not None else none,
        tau=float(prob.tau),
        threshold=float(rule.threshold),
        c=float(rule.c),
        g0_const=g0_const,
        g0_per_norm=g0_per_norm,
        use_metric=int(metric is not None),
        metric=metric if metric is not None else _NO_METRIC,
        probing=int(probing),
        dither=trial.dither if probing else trial.u,  # (unused without probing)
        u_req=trial.u_req if probing else trial.u,
        modification=int(rule.modifies),
        ws_f=ws.f,
        ws_i=ws.i,
        u=ws.u,
        rec_x=trial.x,
        rec_p=trial.p,
        rec_diag=trial.diag,
    )
    seg = ctrl.config.segments
    err_idx = np.asarray(prob.error_index)
    observe = ObserveArgs(err_idx, bool(seg.enabled), float(seg.omega), trial.u, trial.err)
    return tuple(step), tuple(observe)
