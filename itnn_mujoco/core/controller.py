"""The iterative-training NN controller: local networks run trials and learn from them.

The :class:`IterativeNNController` holds the N local networks of a
:class:`~itnn_mujoco.core.problem.TrackingProblem` and runs trials:

    h = ctrl.start_trial()                  # horizon from segmented training
    for k in range(h):
        u = ctrl.act(k, x)                  # law (25) (or (11))
        x = plant(x, clip(u))               # the applied torque
        if ctrl.observe(k, clip(u), x):     # error left Ω: stop here
            break
    report = ctrl.end_trial()               # batched update (6)–(10)

What it is made of, each in its own module:

- the modification's rule (:mod:`~itnn_mujoco.core.rules`): what Ḡ law (25) inverts;
- the update with its data window (:mod:`~itnn_mujoco.core.fit`);
- the departures that act at a trial's boundaries, as stages
  (:mod:`~itnn_mujoco.core.stages`): ``start_trial`` and ``end_trial`` are
  loops over them;
- the compiled per-step path (:mod:`~itnn_mujoco.core.kernel`).

It imports no MuJoCo: any plant that gives states and takes controls can be driven.
"""

from __future__ import annotations

import numpy as np

from itnn_mujoco.core import kernel as _kernel
from itnn_mujoco.core import stages as _stages
from itnn_mujoco.core.basis import Basis, make_basis
from itnn_mujoco.core.config import ControllerConfig
from itnn_mujoco.core.fit import Fit, window_offsets
from itnn_mujoco.core.identification import Update
from itnn_mujoco.core.law import control
from itnn_mujoco.core.modification import Modified
from itnn_mujoco.core.network import LocalNetworks, coupling, drift
from itnn_mujoco.core.problem import TrackingProblem
from itnn_mujoco.core.report import TrialReport
from itnn_mujoco.core.rules import build_rule
from itnn_mujoco.core.segmentation import Segmenter, SegmentState, judged_error
from itnn_mujoco.core.stages import Stage
from itnn_mujoco.core.stages.probing import MAX_PROBE_VISITS, Probing
from itnn_mujoco.core.trial import Trial, TrialEnd

__all__ = [
    "MAX_PROBE_VISITS",
    "IterativeNNController",
    "TrackingProblem",
    "TrialReport",
    "window_offsets",
]

_CORE_KEYS = ("W", "F", "trained", "e_prev", "z_offset")


class IterativeNNController:
    """Local networks along the trajectory, trained along the iteration axis.

    Args:
        problem: the tracking problem.
        config: the controller settings.
        networks: starting networks (default: zero weights, F = κγ I).
        kernel: run the per-step path compiled (:mod:`~itnn_mujoco.core.kernel`):
            None (default) when the kernel covers the rule and is enabled
            (``ITNN_KERNEL`` not 0), False never (the numpy reference), True
            required (ValueError if it does not cover ``config``). Both paths
            agree to round-off.

    Attributes:
        rule: the modification's rule (its ``metric`` the floor's, if measured).
        stages: the departures acting at the trial's boundaries, in hook order.
        fit: the update (6)–(10) with its window.
        z_offset: (N+1, n) the target offset (``position_learning``).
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
        # F(k, 0) = κγ I; the floor's trial-0 coupling keeps cγ (rules.Floor)
        prior = config.prior_scale * config.gamma
        self.networks = networks or LocalNetworks.zeros(N, n, self.basis.size, prior)
        if self.networks.W.shape != (N, (n + 1) * self.basis.size, n):
            raise ValueError(f"networks have shape {self.networks.W.shape}")
        self.K = config.gain_vector(n)
        self.segmenter = Segmenter(N, config.segments)
        self.iteration = 0
        self.e_prev = np.zeros((N + 1, n))  # e(k, i−1), 0 on trial 0
        self._target0 = problem.x_d @ problem.C.T  # (N+1, n) z_d from the desired states
        self.z_offset = np.zeros((N + 1, n))
        self.target = self._target0.copy()  # z_d + offset: the output target of law (25)
        self._inv_scale = 1.0 / self.basis.scale
        self._err_idx = np.asarray(problem.error_index)
        self._trial: Trial | None = None
        self.fit = Fit(config, problem, self.basis, self.networks)
        self.rule = build_rule(config)
        self.stages: list[Stage] = _stages.build(config, problem, self.rule)
        covered = _kernel.covers(self.rule, self.basis.kind) and _kernel.available()
        if kernel and not covered:
            raise ValueError("the compiled kernel does not cover this configuration")
        self.uses_kernel = covered and (kernel or (kernel is None and _kernel.enabled()))
        self._ws = _kernel.Workspace(n, self.basis.size, problem.m) if self.uses_kernel else None
        self._kstep: tuple = ()  # the compiled step's arguments (a StepArgs' fields)
        self._kobs: tuple = ()  # and observing's (an ObserveArgs'), per trial
        self._kact = self._kobserve_act = None  # their entry points (kernel.bound), per trial

    def stage(self, name: str) -> Stage | None:
        """The stage of departure ``name`` (its config field), or None if it is off."""
        return next((s for s in self.stages if s.name == name), None)

    @property
    def probing(self) -> bool:
        """The probe measures the floor's metric (``probe`` > 0 with the floor)."""
        return self.stage("probe") is not None

    @property
    def P(self) -> np.ndarray | None:
        """(N, n, n) the probe's coupling P(k), or None without the probe."""
        probe = self.stage("probe")
        return probe.P if isinstance(probe, Probing) else None

    @property
    def measured(self) -> np.ndarray | None:
        """(N,) bool, the instants whose probe window measured P(k), or None."""
        probe = self.stage("probe")
        return probe.measured if isinstance(probe, Probing) else None

    def carry(self, rows: np.ndarray, sources: np.ndarray) -> None:
        """Networks ``rows`` now start from those of ``sources``: every stage hears it."""
        for s in self.stages:
            s.carry(self, rows, sources)

    def retarget(self) -> None:
        """The target z_d + offset after the offset changed (in place: the kernel holds it)."""
        self.target[:] = self._target0 + self.z_offset

    # ---------------------------------------------------------------- state
    def state_dict(self) -> dict:
        """Everything needed to continue bit-for-bit (see :meth:`load_state_dict`)."""
        net = self.networks
        state = {
            "W": net.W,
            "F": net.F,
            "trained": net.trained,
            "e_prev": self.e_prev,
            "z_offset": self.z_offset,
            "iteration": np.array(self.iteration),
            "horizon": np.array(self.segmenter.state.horizon),
            "splits": np.array(self.segmenter.state.splits, dtype=int),
        }
        for s in self.stages:
            state.update(s.state())
        return state

    def load_state_dict(self, state: dict) -> None:
        """Continue from a :meth:`state_dict` (checked before anything changes)."""
        if self.config.position_learning == 0 and np.any(state.get("z_offset", 0)):
            raise ValueError("z_offset: a target correction, but position_learning = 0")
        net = self.networks
        targets = (net.W, net.F, net.trained, self.e_prev, self.z_offset)
        for key, arr in zip(_CORE_KEYS, targets, strict=True):
            if np.shape(state[key]) != arr.shape:
                raise ValueError(f"{key}: shape {np.shape(state[key])}, expected {arr.shape}")
        for s in self.stages:
            s.check(state)
        for key, arr in zip(_CORE_KEYS, targets, strict=True):
            arr[...] = state[key]
        for s in self.stages:
            s.load(state)
        self.retarget()
        self.iteration = int(state["iteration"])
        self.segmenter.state = SegmentState(
            int(state["horizon"]), tuple(int(s) for s in np.atleast_1d(state["splits"]))
        )

    # ---------------------------------------------------------------- trial
    def start_trial(self) -> int:
        """Prepare a trial with the weights of the last one; returns its horizon."""
        N, n, m = self.problem.N, self.problem.n, self.problem.m
        h = self.segmenter.horizon
        self._trial = tr = Trial.empty(self.iteration, h, N, n, m)
        for s in self.stages:
            s.start_trial(self, tr)
        if self._ws is not None:  # the compiled step's arguments for this trial
            self._kstep, self._kobs = st, ob = _kernel.pack(self, tr, self._ws)
            u, x = np.zeros(n), np.zeros(self.problem.m)  # typed as act's and observe's
            self._kact = _kernel.bound(_kernel.control_step, 0, x, st)
            self._kobserve_act = _kernel.bound(_kernel.observe_act, 0, u, x, True, ob, st)
        return h

    def act(self, k: int, x: np.ndarray) -> np.ndarray:
        """The control at instant k for state x(k, i) (law (25), or (11))."""
        if self._ws is not None:
            x = np.ascontiguousarray(x, dtype=float)
            step = self._kact if x.ndim == 1 else _kernel.control_step  # (else: numba's check)
            if step(int(k), x, self._kstep) == _kernel.OK:
                return self._ws.u.copy()
            # singular or not handled by the kernel: the reference decides (and raises)
        return self._act_numpy(k, x)

    def modified(self, k: int, phi: np.ndarray, *, with_W_bar: bool = False) -> Modified:
        """The modification (the rule's) of instant k's weights at basis values phi (L,):
        what law (25) inverts, with its diagnostics."""
        net = self.networks
        return self.rule.modify(net.W[k], net.F[k], phi, k, self.floor_level(phi), with_W_bar)

    @property
    def dither(self) -> np.ndarray:
        """(N, n) the excitation d(k) of the trial last started (zeros where an instant
        is not probed, and everywhere when not probing); read-only view."""
        tr = self._trial
        d = tr.dither if tr is not None and tr.dither is not None else None
        v = (d if d is not None else np.zeros((self.problem.N, self.problem.n))).view()
        v.flags.writeable = False
        return v

    def floor_coefficients(self) -> tuple[float, float]:
        """(a, b) of the floor's level g₀ = a + b‖φ‖ (the rule's; 0, 0: no floor). The
        one definition of g₀: :meth:`floor_level` (the numpy path) and the compiled
        kernel (which computes ‖φ‖ itself from these two numbers, read at each
        start_trial) both use it."""
        return self.rule.coefficients()

    def floor_level(self, phi: np.ndarray) -> float:
        """g₀ of the floor at basis values phi (see :meth:`floor_coefficients`)."""
        a, b = self.floor_coefficients()
        return a + b * float(np.linalg.norm(phi))

    def _act_numpy(self, k: int, x: np.ndarray) -> np.ndarray:
        """act() by the numpy reference path."""
        tr = self._trial
        tr.x[k] = x
        phi = self.basis((x - self.problem.x_d[k]) * self._inv_scale)
        W = self.networks.W[k]
        if self.rule.modifies:
            mod = self.modified(k, phi)
            G, f, p = mod.G_bar, mod.f_bar, mod.p
            tr.diag[:, k] = mod.sigma[-1], mod.bound, mod.absdet
            sigma = mod.sigma if p == len(mod.sigma) else None
        else:
            G, f = coupling(W, phi), drift(W, phi)
            sigma = np.linalg.svd(G, compute_uv=False)
            p = int(np.count_nonzero(sigma > self.rule.threshold))
            tr.diag[0, k] = sigma[-1]
            tr.diag[2, k] = float(np.prod(sigma))
        tr.p[k] = p
        z = self.problem.C @ x
        # law (25): Ḡ⁻¹((z_d(k+1) − z)/τ − f̄ + K e(k+1, i−1)); plus the probe's d(k)
        u = control(
            G,
            f,
            z,
            self.target[k + 1],
            self.problem.tau,
            self.K,
            self.e_prev[k + 1],
            k=k,
            sigma=sigma,
        )
        if tr.dither is not None:
            u = u + tr.dither[k]
            tr.u_req[k] = u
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
                return self._trial.stopped, None
            return False, self._act_numpy(k + 1, x_next)
        tr = self._trial
        x_next = np.ascontiguousarray(x_next, dtype=float)
        u_applied = np.ascontiguousarray(u_applied, dtype=float)
        # the entry point bound at start_trial for 1-D vectors (else numba's dispatch checks)
        step = self._kobserve_act if x_next.ndim == 1 == u_applied.ndim else _kernel.observe_act
        stop, status, _ = step(int(k), u_applied, x_next, bool(act_next), self._kobs, self._kstep)
        tr.reached = k + 1
        if stop:
            tr.stopped = True
            return True, None
        if status == -1:
            return False, None
        if status == _kernel.OK:
            return False, self._ws.u.copy()
        return False, self._act_numpy(k + 1, x_next)

    def observe(self, k: int, u_applied: np.ndarray, x_next: np.ndarray) -> bool:
        """Record the applied control and the next state; True if the trial must stop."""
        tr = self._trial
        tr.u[k] = u_applied
        tr.x[k + 1] = x_next
        err = float(np.max(np.abs(x_next - self.problem.x_d[k + 1])[self._err_idx]))
        tr.err[k + 1] = err
        tr.reached = k + 1
        if self.segmenter.exits(err):
            tr.stopped = True
            return True
        return False

    def end_trial(self, *, learn: bool = True, reached: int | None = None) -> TrialReport:
        """Finish the trial: the stages' gates, the batched update of every instant
        reached between the stages' hooks, e(·, i), segmentation.

        Args:
            learn: update the networks (False: a frozen evaluation trial).
            reached: use only the samples up to this one (e.g. a trial cut by a
                fault: its bad samples never reach the weights). Default: all.
        """
        tr = self._trial
        if tr is None:
            raise RuntimeError("end_trial() without start_trial()")
        end = self._trial_end(tr, learn, reached)
        update = learn and all([s.gate(self, end) for s in self.stages])  # every gate runs
        W_before = self.networks.W[: end.K].copy() if update and end.K else None
        if W_before is not None:
            for s in self.stages:
                s.before_update(self, end)
            for s in self.stages:
                out = s.exclude(self, end)
                if out is not None:
                    end.excluded |= out
            end.update = self._update(end.x, end.u, end.excluded)
            for s in self.stages:
                s.after_update(self, end)
        if learn:
            # the error of this trial, e(k, i), for the next trial's K term; samples
            # it did not reach (past a split or a fault) count as 0, like e(·, 0)
            K = end.K
            self.e_prev[:] = 0.0
            self.e_prev[: K + 1] = self.target[: K + 1] - end.z
            end.events = self.segmenter.end_trial(self.iteration, K, end.max_error)
            for s in self.stages:
                s.after_trial(self, end)
        report = self._report(end, W_before)
        if learn:
            self.iteration += 1
        self._trial = None
        return report

    def _trial_end(self, tr: Trial, learn: bool, reached: int | None) -> TrialEnd:
        """The record the end of trial ``tr`` hands its stages."""
        K = tr.reached if reached is None else min(reached, tr.reached)
        err = tr.err[: K + 1]
        max_err = float(err[1:].max()) if K else 0.0
        x = tr.x[: K + 1]
        if K and self.config.segments.reset_allowance:
            max_err = judged_error(self.problem, self.config.lambda_vector(self.problem.n), x)
        seg = self.config.segments
        tracks = K == self.problem.N and (not seg.enabled or max_err <= seg.omega_d)
        probed = np.zeros(K, bool) if tr.dither is None else np.any(tr.dither[:K] != 0, axis=1)
        return TrialEnd(
            trial=tr,
            K=K,
            learn=learn,
            max_error=max_err,
            tracks=tracks,
            x=x,
            u=tr.u[:K],
            z=x @ self.problem.C.T,
            err=err,
            probed=probed,
            excluded=np.zeros(K, bool),
            retracted=np.zeros(K, bool),
        )

    def _report(self, end: TrialEnd, W_before: np.ndarray | None) -> TrialReport:
        tr, K, res = end.trial, end.K, end.update
        zeros = np.zeros(K)
        if res is not None:
            step = self.networks.W[:K] - W_before  # (K, d, n)
            updated, w2, delta2 = res.updated, res.w2, res.delta2
            e2 = np.einsum("kn,kn->k", res.E, res.E)
            dW = np.sqrt(np.einsum("kij,kij->k", step, step))
        else:
            updated, w2, delta2, e2, dW = np.zeros(K, bool), zeros, zeros, zeros, zeros
        return TrialReport(
            iteration=tr.iteration,
            horizon=tr.horizon,
            reached=K,
            stopped=bool(tr.stopped),
            x=end.x.copy(),
            u=end.u.copy(),
            error=end.err.copy(),
            p=tr.p[:K].copy(),
            sigma_min=tr.smin[:K].copy(),
            bound=tr.bound[:K].copy(),
            absdet=tr.absdet[:K].copy(),
            updated=updated,
            w2=w2,
            delta2=delta2,
            events=end.events,
            dW=dW,
            trace_F=np.trace(self.networks.F[:K], axis1=1, axis2=2),
            e2=e2,
            one_off=end.excluded,
            retracted=end.retracted,
        )

    def _update(self, x: np.ndarray, u: np.ndarray, rejected: np.ndarray | None = None) -> Update:
        """Eqs. (6)–(10) for instants 0 … K−1 with x (K+1, m), u (K, n) (:class:`Fit`);
        ``rejected`` (K,) bool: samples that enter no instant's update."""
        return self.fit.update(x, u, rejected)
