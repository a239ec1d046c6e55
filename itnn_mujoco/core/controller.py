"""The iterative-training NN controller: problem, controller and trial report.

A :class:`TrackingProblem` says what to track: desired states x_d(k),
k = 0 … N, the output map z = C x and the period τ. The
:class:`IterativeNNController` holds the N local networks and runs trials:

    h = ctrl.start_trial()                  # horizon from segmented training
    for k in range(h):
        u = ctrl.act(k, x)                  # law (25) (or (11))
        x = plant(x, clip(u))               # the applied torque
        if ctrl.observe(k, clip(u), x):     # error left Ω: stop here
            break
    report = ctrl.end_trial()               # batched update (6)–(10)

It imports no MuJoCo: any plant that gives states and takes controls can be
driven. The robot mapping of ALGORITHM.md §1 is
:meth:`TrackingProblem.for_robot` (x = (q, q̇), z = q̇ + Λ q).

Size: the controller, its problem and its trial report stay together
(about 530 lines) because act, observe and end_trial share the trial's
buffers; the mathematics lives in the modules it calls.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from itnn_mujoco.core import kernel as _kernel
from itnn_mujoco.core.basis import Basis, make_basis
from itnn_mujoco.core.config import ControllerConfig
from itnn_mujoco.core.identification import (
    Update,
    dead_zone_update,
    discount,
    windowed_update,
)
from itnn_mujoco.core.law import control
from itnn_mujoco.core.modification import Modified, modify
from itnn_mujoco.core.network import LocalNetworks, coupling, drift, regressor
from itnn_mujoco.core.one_off import events, one_offs
from itnn_mujoco.core.probe import Probe, excitation, make_probe, prior_coupling
from itnn_mujoco.core.probe_scale import dither_factors
from itnn_mujoco.core.retraction import Retraction, tainted
from itnn_mujoco.core.segmentation import Event, Segmenter, SegmentState
from itnn_mujoco.core.settle import Settle

__all__ = ["IterativeNNController", "TrackingProblem", "TrialReport"]

_NO_METRIC = np.zeros((1, 1, 1))  # the kernel's metric argument when not probing (unused)

#: an instant is probed on at most this many × ``ControllerConfig.probe_trials`` visits
MAX_PROBE_VISITS = 3


def window_offsets(w: int) -> list[int]:
    """The samples instant k learns from with ``window`` w, as offsets from k in the order
    they enter its update: neighbours far to near, the instant's own sample last."""
    return [o for j in range(w, 0, -1) for o in (-j, j)] + [0]


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclasses.dataclass(frozen=True)
class TrackingProblem:
    """What to track.

    Attributes:
        x_d: (N+1, m) desired states at samples k = 0 … N.
        C: (n, m) output map z = C x.
        tau: sampling period τ (s).
        error_index: state components whose max absolute error is the
            segmentation measure (for a robot: the joint positions).
        u_max: (n,) the plant's declared input limits (a robot: its torque
            limits), or None; the probe (``ControllerConfig.probe``) needs them.
    """

    x_d: np.ndarray
    C: np.ndarray
    tau: float
    error_index: tuple[int, ...]
    u_max: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "x_d", _frozen(self.x_d))
        object.__setattr__(self, "C", _frozen(self.C))
        if self.x_d.ndim != 2 or self.C.ndim != 2 or self.C.shape[1] != self.x_d.shape[1]:
            raise ValueError(f"shapes: x_d {self.x_d.shape}, C {self.C.shape}")
        if not self.tau > 0:
            raise ValueError(f"tau must be > 0, got {self.tau}")
        if self.u_max is not None:
            u_max = _frozen(np.asarray(self.u_max, float))
            if u_max.shape != (self.C.shape[0],) or not np.all(u_max > 0):
                raise ValueError(f"u_max must be {self.C.shape[0]} positive limits, got {u_max}")
            object.__setattr__(self, "u_max", u_max)

    @property
    def N(self) -> int:
        return self.x_d.shape[0] - 1

    @property
    def n(self) -> int:
        return self.C.shape[0]

    @property
    def m(self) -> int:
        return self.x_d.shape[1]

    @classmethod
    def for_robot(
        cls,
        q_d: np.ndarray,
        qd_d: np.ndarray,
        tau: float,
        Lambda: np.ndarray,
        u_max: np.ndarray | None = None,
    ) -> TrackingProblem:
        """Robot mapping: x = (q, q̇) ∈ R^{2n}, z = q̇ + Λ q, error on q; u_max: torque limits."""
        q_d = np.asarray(q_d, float)
        n = q_d.shape[1]
        C = np.hstack([np.diag(np.broadcast_to(Lambda, (n,))), np.eye(n)])
        return cls(np.hstack([q_d, qd_d]), C, tau, tuple(range(n)), u_max)

    @classmethod
    def for_state(cls, x_d: np.ndarray, tau: float) -> TrackingProblem:
        """First-order plant of the paper: z = x, error on all of x."""
        x_d = np.asarray(x_d, float)
        return cls(x_d, np.eye(x_d.shape[1]), tau, tuple(range(x_d.shape[1])))


@dataclasses.dataclass
class TrialReport:
    """What one trial did. Arrays cover the samples the trial reached.

    Attributes:
        iteration: trial index i.
        horizon: instants the trial was allowed to run.
        reached: last sample reached (the trial ran instants 0 … reached−1).
        stopped: the trial left Ω and stopped early.
        x: (reached+1, m) states; u: (reached, n) applied controls.
        error: (reached+1,) max absolute tracking error per sample (rad).
        p, sigma_min, bound, absdet: (reached,) modification diagnostics per step.
        updated: (reached,) bool, instants the update moved (outside the dead zone).
        w2, delta2: (reached,) augmented error w² (9) and dead-zone width δ̄² (7)
            of each instant's (last) sample; zeros for a frozen trial.
        e2: (reached,) the prediction error's part ‖E‖² (8) of that w²; zeros for
            a frozen trial.
        events: segmentation events.
        u_requested: (reached, n) controls the law asked for, before the plant's
            clipping (``u`` is what was applied); filled in by the trial loop
            (:func:`itnn_mujoco.training.loop.run_trial`), which does the clipping.
        dW: (reached,) size of the update ‖Ŵ(k, i+1) − Ŵ(k, i)‖_F per instant;
            zeros for a frozen trial.
        trace_F: (reached,) tr F(k) after the update.
        one_off: (reached,) bool, the samples kept out of the update as one-off events
            (``one_off_ratio``); all False for a frozen trial or with the setting off.
        retracted: (reached,) bool, the instants whose estimate this trial's end
            replaced by the one without their probed samples (``retraction``).
    """

    iteration: int
    horizon: int
    reached: int
    stopped: bool
    x: np.ndarray
    u: np.ndarray
    error: np.ndarray
    p: np.ndarray
    sigma_min: np.ndarray
    bound: np.ndarray
    absdet: np.ndarray
    updated: np.ndarray
    events: list[Event]
    w2: np.ndarray | None = None
    delta2: np.ndarray | None = None
    u_requested: np.ndarray | None = None
    dW: np.ndarray | None = None
    trace_F: np.ndarray | None = None
    e2: np.ndarray | None = None
    one_off: np.ndarray | None = None
    retracted: np.ndarray | None = None

    @property
    def n_updated(self) -> int:
        return int(np.count_nonzero(self.updated))

    @property
    def n_modified(self) -> int:
        return int(np.count_nonzero(self.p < self.u.shape[1])) if self.u.size else 0

    @property
    def max_error(self) -> float:
        return float(self.error[1:].max()) if self.reached else 0.0


class IterativeNNController:
    """Local networks along the trajectory, trained along the iteration axis.

    Args:
        problem: the tracking problem.
        config: the controller settings.
        networks: starting networks (default: zero weights, F = γ I).
        kernel: run the per-step path compiled (:mod:`~itnn_mujoco.core.kernel`):
            None (default) when the kernel covers ``config`` and is enabled
            (``ITNN_KERNEL`` not 0), False never (the numpy reference), True
            required (ValueError if it does not cover ``config``). Both paths
            agree to round-off.
    """

    def __init__(
        self,
        problem: TrackingProblem,
        config: ControllerConfig,
        networks: LocalNetworks | None = None,
        *,
        kernel: bool | None = None,
    ) -> None:
        self.problem = problem
        self.config = config
        self.basis: Basis = make_basis(config.basis, problem.m)
        n, N = problem.n, problem.N
        # F(k, 0) = κγ I; the floor's trial-0 coupling keeps cγ (floor_coefficients)
        prior = config.prior_scale * config.gamma
        self.networks = networks or LocalNetworks.zeros(N, n, self.basis.size, prior)
        if self.networks.W.shape != (N, (n + 1) * self.basis.size, n):
            raise ValueError(f"networks have shape {self.networks.W.shape}")
        self.K = config.gain_vector(n)
        self.segmenter = Segmenter(N, config.segments)
        self.iteration = 0
        self.e_prev = np.zeros((N + 1, n))  # e(k, i−1), 0 on trial 0
        self._z_d0 = problem.x_d @ problem.C.T  # (N+1, n) z_d from the desired states
        # target offset learned from the position error (config.position_learning)
        self.z_offset = np.zeros((N + 1, n))
        self._z_d = self._z_d0.copy()  # z_d + offset: the output target of law (25)
        C_pos = np.zeros_like(problem.C)
        idx = list(problem.error_index)
        C_pos[:, idx] = problem.C[:, idx]
        self._C_pos = C_pos  # (n, m): the position part of the output map
        self._inv_scale = 1.0 / self.basis.scale
        self._err_idx = np.asarray(problem.error_index)
        self._trial: dict | None = None
        # the error level of each instant's last learned sample (config.error_weighting)
        self._level = np.full(N, np.nan)
        # which samples of the last learning trial carried an event (config.one_off_ratio)
        self._events = np.zeros(N, bool)
        # the networks stop updating once the learning no longer lowers the error
        self.settle = Settle(config.settle, config.settle_gain) if config.settle > 0 else None
        covered = _kernel.covers(config) and _kernel.available()
        if kernel and not covered:
            raise ValueError("the compiled kernel does not cover this configuration")
        self.uses_kernel = covered and (kernel or (kernel is None and _kernel.enabled()))
        self._ws = _kernel.Workspace(n, self.basis.size, problem.m) if self.uses_kernel else None
        self._kact: tuple = ()  # control_step's arguments after (k, x), per trial
        self._kobs_act: tuple = ()  # observe_act's after (k, u_applied, x_next, act_next)
        # the floor's metric measured by the probe (core/probe.py); None: Ḡ ≥ g₀ I
        if config.probe > 0 and problem.u_max is None:
            raise ValueError(
                f"probe = {config.probe}: the probe sizes its excitation by the plant's "
                "input limits, and this problem declares none (TrackingProblem.u_max); "
                "declare them, or set probe = 0 (the floor's scale is then cγ)"
            )
        self.probing = config.floor > 0 and config.probe > 0
        self.probe: Probe | None = None
        self._metric: np.ndarray | None = None
        self._dither = np.zeros((N, n))
        if self.probing:
            self.probe = make_probe(
                config.probe_axis, N, n, window=10 * n, run_floor=config.probe_run_floor
            )
            e_omega = config.segments.omega * np.abs(C_pos).sum(axis=1)
            self._P0 = prior_coupling(e_omega, problem.u_max, problem.tau)
            self._set_metric()
        # the tainted instants' estimates without their probed samples (config.retraction)
        self.retraction: Retraction | None = None
        if self.probing and config.retraction > 0:
            self.retraction = Retraction(self.networks.d, n)

    # ---------------------------------------------------------------- state
    def state_dict(self) -> dict:
        """Everything needed to continue bit-for-bit (see :meth:`load_state_dict`)."""
        net = self.networks
        return {
            "W": net.W,
            "F": net.F,
            "trained": net.trained,
            "e_prev": self.e_prev,
            "z_offset": self.z_offset,
            "iteration": np.array(self.iteration),
            "horizon": np.array(self.segmenter.state.horizon),
            "splits": np.array(self.segmenter.state.splits, dtype=int),
            **({"error_level": self._level} if self.config.error_weighting else {}),
            **({"events": self._events} if self.config.one_off_ratio > 0 else {}),
            **(self.retraction.state() if self.retraction is not None else {}),
            **(self.settle.state() if self.settle is not None else {}),
            **({**self.probe.state(), "probe_prior": self._P0} if self.probe is not None else {}),
        }

    def load_state_dict(self, state: dict) -> None:
        if self.config.position_learning == 0 and np.any(state.get("z_offset", 0)):
            raise ValueError("z_offset: a target correction, but position_learning = 0")
        net = self.networks
        targets = (
            ("W", net.W),
            ("F", net.F),
            ("trained", net.trained),
            ("e_prev", self.e_prev),
            ("z_offset", self.z_offset),
        )
        for key, arr in targets:  # check everything before changing anything
            if np.shape(state[key]) != arr.shape:
                raise ValueError(f"{key}: shape {np.shape(state[key])}, expected {arr.shape}")
        pending = None
        if self.retraction is not None:
            pending = Retraction(self.networks.d, self.problem.n)
            pending.load(state, self.problem.N)  # (checked before anything changes, too)
        for key, arr in targets:
            arr[...] = state[key]
        if pending is not None:
            self.retraction = pending
        if self.probe is not None:
            self.probe.load(state)
            if "probe_prior" in state:
                self._P0 = np.array(state["probe_prior"], dtype=float).reshape(self._P0.shape)
            self._set_metric()
        if "error_level" in state:
            self._level[:] = state["error_level"]
        if "events" in state:
            self._events[:] = state["events"]
        if self.settle is not None and "settle_history" in state:
            self.settle.load(state)
        self._z_d[:] = self._z_d0 + self.z_offset
        self.iteration = int(state["iteration"])
        self.segmenter.state = SegmentState(
            int(state["horizon"]), tuple(int(s) for s in np.atleast_1d(state["splits"]))
        )

    # ---------------------------------------------------------------- trial
    def start_trial(self) -> int:
        """Prepare a trial with the weights of the last one; returns its horizon."""
        if self.config.init == "neighbour":
            self._fill_from_neighbours()
        N, n, m = self.problem.N, self.problem.n, self.problem.m
        h = self.segmenter.horizon
        diag = np.zeros((3, N))  # σ_min, bound, |det Ḡ| per step
        self._trial = tr = {
            "h": h,
            "x": np.zeros((N + 1, m)),
            "u": np.zeros((N, n)),
            "err": np.zeros(N + 1),
            "p": np.full(N, n, dtype=np.int64),
            "smin": diag[0],
            "bound": diag[1],
            "absdet": diag[2],
            "reached": 0,
            "stopped": False,
        }
        if self.probing:
            # an instant is probed on its first probe_trials visits, and until its window
            # is measured (holds enough samples the plant applied as requested), but on no
            # more than MAX_PROBE_VISITS × probe_trials visits (an instant whose torque
            # stays at the limits cannot be measured)
            cfg = self.config
            want = (self.probe.visits < cfg.probe_trials) | ~self.measured
            fresh = want & (self.probe.visits < MAX_PROBE_VISITS * cfg.probe_trials)  # (N,)
            signs = excitation(0, self.iteration, N, n)
            self._dither = signs * (self.config.probe * self.problem.u_max) * fresh[:, None]
            if cfg.probe_scale:  # the dither by the response it causes (core/probe_scale.py)
                phi0 = self.basis(np.zeros(self.problem.m))
                g_at = lambda k: self.modified(k, phi0).G_bar  # noqa: E731
                self._dither *= dither_factors(g_at, self.floor_level(phi0) * self._P0, fresh)
            self._u_req = np.full((N, n), np.nan)
        if self._ws is not None:
            self._kernel_args(tr, diag)
        return h

    def _set_metric(self) -> None:
        """The floor's metric: Cholesky factors of the probe's P(k), (N, n, n)."""
        P, self.measured = self.probe.coupling(self._P0)
        self.P = P
        self._metric = np.linalg.cholesky(P)

    def _kernel_args(self, tr: dict, diag: np.ndarray) -> None:
        """The compiled step's arguments for this trial (arrays shared, not copied)."""
        cfg, prob, basis, ws = self.config, self.problem, self.basis, self._ws
        m = prob.m
        centres = basis._centres if basis._centres is not None else np.zeros((1, m))
        exps = basis._exponents if basis._exponents is not None else np.zeros((1, m))
        kargs = (
            prob.x_d,
            self._inv_scale,
            prob.C,
            self._z_d,
            self.e_prev,
            self.K,
            self.networks.W,
            self.networks.F,
            _kernel.BASIS_KINDS[basis.kind],
            centres,
            float(basis._width),
            exps,
            float(prob.tau),
            float(cfg.threshold),
            float(cfg.c),
            *(float(v) for v in self.floor_coefficients()),
            # the floor's metric (Cholesky factors, as modified() uses it), the probe's
            # excitation and the controls requested
            int(self._metric is not None),
            self._metric if self._metric is not None else _NO_METRIC,
            int(self.probing),
            self._dither,
            self._u_req if self.probing else self._dither,
            int(cfg.modification),
            ws.f,
            ws.i,
            ws.u,
        )
        seg = cfg.segments
        # one tuple per call (one star-unpack per step)
        self._kact = (*kargs, tr["x"], tr["p"], diag)
        self._kobs_act = (
            *(self._err_idx, bool(seg.enabled), float(seg.omega)),
            *kargs,
            *(tr["u"], tr["x"], tr["err"], tr["p"], diag),
        )

    def act(self, k: int, x: np.ndarray) -> np.ndarray:
        """The control at instant k for state x(k, i) (law (25), or (11))."""
        if self._ws is not None:
            x = np.asarray(x, dtype=float)
            if _kernel.control_step(k, x, *self._kact) == _kernel.OK:
                return self._ws.u.copy()
            # singular or not handled by the kernel: the reference decides (and raises)
        return self._act_numpy(k, x)

    def modified(self, k: int, phi: np.ndarray, *, with_W_bar: bool = False) -> Modified:
        """The modification (12)–(24) (or the floor, or the blend) of instant k's weights
        at basis values phi (L,): what law (25) inverts, with its diagnostics."""
        cfg = self.config
        return modify(
            self.networks.W[k],
            self.networks.F[k],
            phi,
            threshold=cfg.threshold,
            c=cfg.c,
            with_W_bar=with_W_bar,
            align=cfg.svd_alignment,
            blend=cfg.blend,
            floor=self.floor_level(phi),
            metric=None if self._metric is None else self._metric[k],
        )

    @property
    def dither(self) -> np.ndarray:
        """(N, n) the probe's excitation d(k) of the trial last started (zeros where an
        instant is not probed, and everywhere when not probing); read-only view."""
        v = self._dither.view()
        v.flags.writeable = False
        return v

    def floor_coefficients(self) -> tuple[float, float]:
        """(a, b) of the floor's level g₀ = a + b‖φ‖ (ControllerConfig.floor; g₀ = 0: the
        threshold rule): b = ϑ in the probe's metric, else ϑcγ; a = 0. The one definition
        of g₀: :meth:`floor_level` (the numpy path, :meth:`modified`) and the compiled
        kernel (which computes ‖φ‖ itself from these two numbers, read at each
        start_trial) both use it."""
        cfg = self.config
        scale = 1.0 if self._metric is not None else cfg.c * cfg.gamma
        return 0.0, cfg.floor * scale

    def floor_level(self, phi: np.ndarray) -> float:
        """g₀ of the floor at basis values phi (see :meth:`floor_coefficients`)."""
        a, b = self.floor_coefficients()
        return a + b * float(np.linalg.norm(phi))

    def _act_numpy(self, k: int, x: np.ndarray) -> np.ndarray:
        """act() by the numpy reference path."""
        tr = self._trial
        cfg = self.config
        tr["x"][k] = x
        xi = (x - self.problem.x_d[k]) * self._inv_scale
        phi = self.basis(xi)
        W = self.networks.W[k]
        if cfg.modification:
            mod = self.modified(k, phi)
            G, f, p = mod.G_bar, mod.f_bar, mod.p
            tr["smin"][k] = mod.sigma[-1]
            tr["bound"][k] = mod.bound
            tr["absdet"][k] = mod.absdet
            sigma = mod.sigma if p == len(mod.sigma) else None
        else:
            G, f = coupling(W, phi), drift(W, phi)
            sigma = np.linalg.svd(G, compute_uv=False)
            p = int(np.count_nonzero(sigma > cfg.threshold))
            tr["smin"][k] = sigma[-1]
            tr["absdet"][k] = float(np.prod(sigma))
        tr["p"][k] = p
        z = self.problem.C @ x
        # law (25): Ḡ⁻¹((z_d(k+1) − z)/τ − f̄ + K e(k+1, i−1)); plus the probe's d(k)
        u = control(
            G,
            f,
            z,
            self._z_d[k + 1],
            self.problem.tau,
            self.K,
            self.e_prev[k + 1],
            k=k,
            sigma=sigma,
        )
        if self.probing:
            u = u + self._dither[k]
            self._u_req[k] = u
        return u

    def observe_act(
        self, k: int, u_applied: np.ndarray, x_next: np.ndarray, *, act_next: bool = True
    ) -> tuple[bool, np.ndarray | None]:
        """``observe(k, u_applied, x_next)`` and, unless it stops the trial, ``act(k + 1, x_next)``.

        One call per step for a trial loop (one compiled call on the kernel path).

        Returns:
            (stop, u): stop as :meth:`observe` returns it; u the control at k+1,
            None when stopping or when not ``act_next`` (the horizon's end).

        Raises:
            As :meth:`act` (for instant k+1), after the observation is recorded.
        """
        if self._ws is None:
            if self.observe(k, u_applied, x_next) or not act_next:
                return self._trial["stopped"], None
            return False, self._act_numpy(k + 1, x_next)
        tr = self._trial
        x_next = np.asarray(x_next, dtype=float)
        stop, status, _ = _kernel.observe_act(
            k, np.asarray(u_applied, dtype=float), x_next, act_next, *self._kobs_act
        )
        tr["reached"] = k + 1
        if stop:
            tr["stopped"] = True
            return True, None
        if status == -1:
            return False, None
        if status == _kernel.OK:
            return False, self._ws.u.copy()
        return False, self._act_numpy(k + 1, x_next)

    def observe(self, k: int, u_applied: np.ndarray, x_next: np.ndarray) -> bool:
        """Record the applied control and the next state; True if the trial must stop."""
        tr = self._trial
        tr["u"][k] = u_applied
        tr["x"][k + 1] = x_next
        err = float(np.max(np.abs(x_next - self.problem.x_d[k + 1])[self._err_idx]))
        tr["err"][k + 1] = err
        tr["reached"] = k + 1
        if self.segmenter.exits(err):
            tr["stopped"] = True
            return True
        return False

    def end_trial(self, *, learn: bool = True, reached: int | None = None) -> TrialReport:
        """Finish the trial: batched update of every instant reached, segmentation.

        Args:
            learn: update the networks (False: a frozen evaluation trial).
            reached: use only the samples up to this one (e.g. a trial cut by a
                fault: its bad samples never reach the weights). Default: all.
        """
        tr = self._trial
        if tr is None:
            raise RuntimeError("end_trial() without start_trial()")
        K = tr["reached"] if reached is None else min(reached, tr["reached"])
        updated = np.zeros(K, bool)
        w2 = delta2 = dW = e2 = np.zeros(K)
        rejected = np.zeros(K, bool)
        retracted = np.zeros(K, bool)
        err = tr["err"][: K + 1]
        max_err = float(err[1:].max()) if K else 0.0
        if K and self.config.segments.reset_allowance:
            max_err = self._judged_error(tr["x"][: K + 1])
        seg = self.config.segments
        tracks = K == self.problem.N and (not seg.enabled or max_err <= seg.omega_d)
        settle_change = None
        if learn and self.settle is not None:
            # judged with this trial: a trial that reopens the learning is learned from,
            # the one that settles it is not
            level = float(np.sqrt(np.mean(err[1:] ** 2))) if K else 0.0
            settle_change = self.settle.end_trial(tracks, level)
        settled = self.settle is not None and self.settle.settled
        if learn and K > 0 and not settled:
            W_before = self.networks.W[:K].copy()
            z = tr["x"][: K + 1] @ self.problem.C.T
            probed = np.any(self._dither[:K] != 0, axis=1)
            if self.probing and probed.any():  # (a trial that probed nothing changes no sum)
                # samples whose torque the plant applied as requested (not saturated)
                keep = np.all(np.abs(tr["u"][:K] - self._u_req[:K]) <= 1e-6 * self.problem.u_max, 1)
                self.probe.add(z, tr["u"][:K], self._dither[:K], self.problem.tau, keep)
                if np.mean(~keep[probed]) > 0.5:
                    # most probed steps saturated: the prior's feedback is too stiff for
                    # this arm (it chatters against the limits); soften it for the next trial
                    self._P0 = 2.0 * self._P0
                self._set_metric()
            if self.probing and self.config.one_off_ratio > 0:
                # judged with this trial's P: the probe is updated first (it does not
                # depend on the networks)
                rejected = self._one_offs(z, tr["u"][:K])
            taint = np.zeros(K, bool)
            if self.retraction is not None and probed.any():
                # the second estimate starts from the instants' estimates before this
                # visit's samples
                taint = self._taint(z, tr["u"][:K], probed)
                rows = np.flatnonzero(taint)
                self.retraction.add(rows, self.networks.W[rows], self.networks.F[rows])
            rho = None
            if self.config.error_weighting:
                rho = self._weigh_by_error(tr["err"][: K + 1])
            res = self._update(tr["x"][: K + 1], tr["u"][:K], rejected)
            if self.retraction is not None and len(self.retraction):
                retracted = self._retract(
                    tr["x"][: K + 1], tr["u"][:K], rejected, probed, taint, rho
                )
            updated, w2, delta2 = res.updated, res.w2, res.delta2
            e2 = np.einsum("kn,kn->k", res.E, res.E)
            step = self.networks.W[:K] - W_before  # (K, d, n)
            dW = np.sqrt(np.einsum("kij,kij->k", step, step))
        events: list[Event] = []
        if learn:
            # the error of this trial, e(k, i), for the next trial's K term; samples
            # it did not reach (past a split or a fault) count as 0, like e(·, 0)
            self.e_prev[:] = 0.0
            self.e_prev[: K + 1] = self._z_d[: K + 1] - tr["x"][: K + 1] @ self.problem.C.T
            beta = self.config.position_learning
            if beta > 0 and tracks:
                # z = q̇ + Λq tracked at the samples leaves a repeatable position error
                # (the integrator's, between samples); once a whole trial is within Ω_D,
                # integrate it into the target
                e_pos = (self.problem.x_d[1 : K + 1] - tr["x"][1 : K + 1]) @ self._C_pos.T
                leak = self.config.position_leakage
                self.z_offset[1 : K + 1] = (1.0 - leak) * self.z_offset[1 : K + 1] + beta * e_pos
                self._z_d[:] = self._z_d0 + self.z_offset
            events = self.segmenter.end_trial(self.iteration, K, max_err)
            if settle_change is not None:
                level = self.settle.level if settle_change == "settled" else max_err
                events = [*events, Event(settle_change, self.iteration, K, tr["h"], level)]
            if self.config.init == "neighbour":
                for ev in events:
                    if ev.kind == "extend":
                        # past the segment, start from its last trained network
                        self._copy_forward(ev.at)
        report = TrialReport(
            iteration=self.iteration,
            horizon=tr["h"],
            reached=K,
            stopped=bool(tr["stopped"]),
            x=tr["x"][: K + 1].copy(),
            u=tr["u"][:K].copy(),
            error=err.copy(),
            p=tr["p"][:K].copy(),
            sigma_min=tr["smin"][:K].copy(),
            bound=tr["bound"][:K].copy(),
            absdet=tr["absdet"][:K].copy(),
            updated=updated,
            w2=w2,
            delta2=delta2,
            events=events,
            dW=dW,
            trace_F=np.trace(self.networks.F[:K], axis1=1, axis2=2),
            e2=e2,
            one_off=rejected,
            retracted=retracted,
        )
        if learn:
            self.iteration += 1
        self._trial = None
        return report

    def _weigh_by_error(self, err: np.ndarray) -> np.ndarray:
        """Forget the earlier trials of instants 0 … K−1 by how much closer to x_d this one ran.

        Weighted least squares with weights 1/max(e, Ω_D)² is recursive least squares
        in which F(k) is divided by ρ = w_{i−1}/w_i before trial i's samples enter;
        every eigenvalue of F is kept ≤ κγ, the prior's (no wind-up, and the
        forgetting acts on the directions the samples excite; identification.discount).
        Within Ω_D, ρ = 1: plain least squares. err: (K+1,) the trial's errors e(k).
        Returns ρ (K,).
        """
        K = err.shape[0] - 1
        od = self.config.segments.omega_d
        level = np.maximum(np.maximum(err[:-1], err[1:]), od)  # sample k: x(k) → x(k+1)
        prev = self._level[:K]
        rho = np.where(np.isfinite(prev), np.minimum(1.0, (level / prev) ** 2), 1.0)
        forget = rho < 1.0  # ρ = 1 leaves F as it is, bit for bit
        if forget.any():
            F = self.networks.F[:K]
            F[forget] = discount(F[forget], rho[forget], self.networks.gamma)
        self._level[:K] = level
        return rho

    def _fill_from_neighbours(self) -> None:
        """Never-trained instants start from the last trained instant before them
        (``init = neighbour``), and from its second estimate too while it has one
        (``retraction``), as :meth:`_copy_forward` does past a segment."""
        src = self.networks.neighbour_sources()
        filled = self.networks.fill_from_neighbours()
        if self.retraction is not None and filled.any():
            rows = np.flatnonzero(filled)
            self.retraction.carry(rows, src[rows])

    def _copy_forward(self, at: int) -> None:
        """Instants at … N−1 start from instant at−1's network (``init = neighbour``
        past a segment), and from its second estimate too while it has one
        (``retraction``): what they hold of a probed visit is then what at−1 holds."""
        self.networks.copy_forward(at)
        if self.retraction is not None and 0 < at < self.problem.N:
            rows = np.arange(at, self.problem.N)
            self.retraction.carry(rows, np.full(rows.size, at - 1))

    def _retract(
        self,
        x: np.ndarray,
        u: np.ndarray,
        rejected: np.ndarray | None,
        probed: np.ndarray,
        taint: np.ndarray,
        rho: np.ndarray | None,
    ) -> np.ndarray:
        """The second estimates (``retraction``) of the pending instants this trial
        reached: discounted by the same ρ and updated with the trial's samples, but
        for an instant this trial tainted, without its probed samples; an instant
        this trial visited unprobed takes its second estimate. x: (K+1, m); u: (K,
        n); probed, taint: (K,) bool; rho: (K,) or None (no discount).
        Returns (K,) bool, the instants whose estimate was replaced."""
        K = u.shape[0]
        ret, net = self.retraction, self.networks
        sel = np.flatnonzero(ret.within(K))
        ks = ret.rows[sel]
        W, F = ret.W[sel], ret.F[sel]
        if rho is not None:
            forget = rho[ks] < 1.0
            if forget.any():
                F[forget] = discount(F[forget], rho[ks][forget], net.gamma)
        now = taint[ks]  # tainted by this visit: its probed samples stay out
        for group, out in ((now, probed), (~now, None)):
            if group.any():
                if rejected is not None:
                    out = rejected if out is None else (rejected | out)
                res = self._fit(x, u, out, ks[group], W[group], F[group])
                W[group], F[group] = res.W, res.F
        ret.W[sel], ret.F[sel] = W, F
        keep = np.ones(len(ret), bool)
        keep[sel[~probed[ks]]] = False
        rows, W2, F2 = ret.take(keep)
        net.W[rows], net.F[rows] = W2, F2
        retracted = np.zeros(K, bool)
        retracted[rows] = True
        return retracted

    def _taint(self, z: np.ndarray, u: np.ndarray, probed: np.ndarray) -> np.ndarray:
        """The instants this trial taints (``retraction``): probed, with an event within
        the learning window + 1 samples, judged with this trial's P like the one-offs.
        z: (K+1, n); u, probed: (K, n), (K,). Returns (K,) bool."""
        K = u.shape[0]
        ev = events(z, u, self.P[:K], self.problem.tau, self.config.retraction)
        return tainted(ev, probed, self.config.window + 1)

    def _one_offs(self, z: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The samples of this trial that carry a one-off event (``one_off_ratio``).

        An event (core/one_off.events: a residual against the probe's P that the
        noise floor does not explain) is a one-off unless the previous learning trial
        had one within the learning window (+1 sample) of it. z: (K+1, n); u: (K, n).
        Returns (K,) bool, the samples to keep out of the update.
        """
        K = u.shape[0]
        ev = events(z, u, self.P[:K], self.problem.tau, self.config.one_off_ratio)
        out = one_offs(ev, self._events[:K], self.config.window + 1)
        self._events[:] = False
        self._events[:K] = ev
        return out

    def _judged_error(self, x: np.ndarray) -> float:
        """max over k ≥ 1 and joints of |e_j(k)| − |e_j(0)| e^{−λ_j kτ} (reset allowance).

        With the output tracked exactly (e_z = 0), ė_q = −Λ e_q: an initial joint
        error e_j(0) decays as e_j(0) e^{−λ_j t} whatever the controller learns.
        Only what exceeds that decay is the controller's: in general
        |e_j(t)| ≤ |e_j(0)| e^{−λ_j t} + sup|e_z,j| / λ_j, so the judged error
        ≤ Ω_D bounds the part of the error the learning is responsible for.
        On a plant that is not a robot (z = x) the plain maximum is returned.
        """
        prob = self.problem
        idx = self._err_idx
        e = np.abs(x - prob.x_d[: x.shape[0]])[:, idx]  # (K+1, n_err)
        if len(idx) != prob.n:
            return float(e[1:].max())
        lam = self.config.lambda_vector(prob.n)
        t = np.arange(x.shape[0])[:, None] * prob.tau
        allowed = e[0] * np.exp(-lam * t)
        return float((e[1:] - allowed[1:]).max())

    # --------------------------------------------------------------- update
    def _update(self, x: np.ndarray, u: np.ndarray, rejected: np.ndarray | None = None) -> Update:
        """Eqs. (6)–(10) for instants 0 … K−1 with x (K+1, m), u (K, n).

        ``rejected`` (K,) bool: samples that enter no instant's update (one-offs).
        """
        net = self.networks
        K = u.shape[0]
        res = self._fit(x, u, rejected, np.arange(K), net.W[:K], net.F[:K])
        net.W[:K] = res.W
        net.F[:K] = res.F
        net.trained[:K] |= res.updated
        return res

    def _fit(
        self,
        x: np.ndarray,
        u: np.ndarray,
        rejected: np.ndarray | None,
        ks: np.ndarray,
        W: np.ndarray,
        F: np.ndarray,
    ) -> Update:
        """The update (6)–(10) of the instants ``ks`` (r,) ⊆ 0 … K−1 from estimates
        W (r, d, n), F (r, d, d), with a trial's x (K+1, m), u (K, n); ``rejected``
        (K,) bool or None: samples that enter no update. Changes nothing."""
        cfg, net, prob = self.config, self.networks, self.problem
        K = u.shape[0]
        z = x @ prob.C.T  # (K+1, n)
        dz = np.diff(z, axis=0)  # (K, n)
        kw = dict(
            tau=prob.tau,
            eta=cfg.eta,
            mu=cfg.mu,
            epsilon=cfg.epsilon,
            alpha=net.alpha,
            forgetting=cfg.forgetting,
            variance_limit=net.gamma,  # F ≤ F(k, 0) = κγ I per direction
        )
        w = cfg.window
        if w == 0:
            phi = self.basis((x[ks] - prob.x_d[ks]) * self._inv_scale)  # (r, L)
            if rejected is not None and rejected.any():
                kw["active"] = ~rejected[ks]
            return dead_zone_update(W, F, regressor(phi, u[ks]), dz[ks], **kw)
        offsets = window_offsets(w)
        js = ks[:, None] + np.asarray(offsets)[None, :]  # (r, S)
        valid = (js >= 0) & (js < K)
        jc = np.clip(js, 0, K - 1)
        if rejected is not None:
            valid &= ~rejected[jc]
        # φ of sample j seen from instant k's desired state
        phi = self.basis((x[jc] - prob.x_d[ks][:, None, :]) * self._inv_scale)
        Y = regressor(phi, u[jc])  # (r, S, d)
        return windowed_update(W, F, Y, dz[jc], valid, **kw)
