"""The probe: the plant's input coupling G measured from the run's own data.

The floor of the modification (docs/algorithm.md §9, ``floor``) needs a
reference coupling P(k) with P ≈ G: every eigenvalue of G Ḡ⁻¹ then lies near
(0, 1/ϑ], so the per-step propagation δz(k+1) = (I − G Ḡ⁻¹) δz(k) is a
contraction, and the floor does not override what the networks learn (it sits
at G, not far above or below it). The paper's networks cannot give P: with one
sample per instant and trial, and torques that repeat from trial to trial, f
and G are confounded (§8). The probe adds a small known excitation to the
torque the first times an instant is run and measures G with it as an
instrument:

    a(k) = (z(k+1) − z(k)) / τ = f(k, x(k)) + G(k) u(k),    u(k) = u_law(k) + d(k)

d(k) is a random sign per joint times a fraction of the joint's declared torque
limit, drawn independently of everything before instant k. x(k) (so f and the
feedback part of u) depends only on d(j < k), so d(k) is uncorrelated with all
of it, and with Δa(k) = a(k) − a(k−1), Δu(k) = u(k) − u(k−1) (differencing
removes the slowly varying f(k) and the feedforward):

    E[Δa(k) d(k)ᵀ] = G E[Δu(k) d(k)ᵀ]      ⇒   P = Σ Δa dᵀ (Σ Δu dᵀ)⁻¹

over the samples j of a window around k (G varies slowly along the motion).
Using the applied Δu (not d) in the second sum makes it exact under torque
saturation. P is symmetrised and its eigenvalues kept ≥ ``rel_floor`` × the
largest (a torque-driven arm's G ≈ M⁻¹ is symmetric positive definite), or,
with ``clamp = "confidence"``, each kept ≥ Z = 2 standard errors of its own
measurement, or with ``"resolved"`` ≥ the lower of the two (:meth:`Probe._estimate`;
docs/algorithm.md §9).

That is the ``time`` axis (:class:`TimeProbe`). It leaves in Δa whatever
jumps between neighbouring instants (a grasp closing, a box set down, dry
friction changing sign). The ``iteration`` axis (:class:`IterationProbe`)
differences instead the same instant of two probed trials,

    Δa(k) = a_i(k) − a_{i−1}(k) = G Δu(k) + f(x_i(k)) − f(x_{i−1}(k)),

which cancels everything that repeats at instant k; f's change depends on
x(k), i.e. only on the excitation of instants before k, so Δd(k) is an
instrument for the applied Δu(k): P = Σ Δa Zᵀ (Σ X Zᵀ)⁻¹ (first block) with
X = [Δu(k); Δd(k−1); Δd(k−2)], Z = [Δd(k); Δd(k−1); Δd(k−2)] (the lagged
differences are exogenous controls: they explain the response to earlier
excitation). Regressing on the applied Δu keeps it unbiased when the learning
changes u between the two trials. Pairs in which either torque saturated are
not used (the excitation did not act there).

Where no data are yet available (instants not yet reached), the prior P₀ is
what the robot declares: the coupling at which an output error of Ω (the
segmentation region) commands the full torque limit,
P₀ = diag(e_Ω,j / (τ ū_j)). It is the softest feedback that keeps an arm
inside Ω against any load its motors can carry: static error e_z = τ P₀ u
≤ e_Ω for |u| ≤ ū.

Shapes: N instants, n inputs (= outputs).
"""

from __future__ import annotations

import numpy as np

__all__ = ["IterationProbe", "Probe", "TimeProbe", "excitation", "make_probe", "prior_coupling"]


def excitation(seed: int, iteration: int, N: int, n: int) -> np.ndarray:
    """Random signs ±1 of trial ``iteration``, shape (N, n); reproducible from (seed, iteration)."""
    rng = np.random.default_rng([seed, iteration, 0x5EED])
    return np.where(rng.random((N, n)) < 0.5, -1.0, 1.0)


#: half-width (samples) over which the residual level of a sample is averaged
SMOOTH = 10

#: how P is kept positive definite (``ControllerConfig.probe_clamp``)
CLAMPS = ("relative", "confidence", "resolved")

#: standard errors an eigenvalue of P is kept above (``clamp = "confidence"``)
CONFIDENCE_Z = 2.0

#: with ``clamp = "confidence"``, the numerical guard: eigenvalues ≥ this × the largest
NUMERICAL_FLOOR = 1e-8

#: how much softer than "an output error of Ω commands the torque limit" the prior is
PRIOR_SOFTNESS = 1.0


def prior_coupling(e_omega: np.ndarray, u_max: np.ndarray, tau: float) -> np.ndarray:
    """P₀ = s · diag(e_Ω,j / (τ ū_j)), shape (n, n), s = PRIOR_SOFTNESS.

    At s = 1 an output error e_Ω (the region Ω) commands the limit ū: the
    static sag under any load the motors can carry stays within Ω, and the
    first steps are a contraction for every arm whose acceleration authority
    ū_j λ(M⁻¹) stays below 2 e_Ω/τ (400 rad/s² at Λ = 10/s, Ω = 0.2 rad,
    τ = 10 ms). Softer priors (s > 1) were tried during development: they sag
    out of Ω early and slowed training on every shipped arm.
    """
    e = np.asarray(e_omega, float) / (tau * np.asarray(u_max, float))
    return np.diag(PRIOR_SOFTNESS * e)


class Probe:
    """Accumulated instrument sums per instant and the coupling they measure (the base of
    :class:`TimeProbe` and :class:`IterationProbe`, which differ in :meth:`add`).

    Args:
        N: instants; n: inputs.
        window: half-width h of the window of samples k−h … k+h that measure P(k).
        lags: excitations d(k), d(k−1), … in the regression.
        rel_floor: eigenvalues of P kept ≥ rel_floor × its largest (``clamp = "relative"``).
        clamp: ``"relative"`` (that); ``"confidence"``: each eigenvalue kept ≥
            CONFIDENCE_Z standard errors s of its own measurement; ``"resolved"``: ≥
            min(CONFIDENCE_Z s, rel_floor × the largest), the relative clamp only
            where the data do not resolve the eigenvalue (both: time axis only).
        run_floor: c ≥ 0: a window's P(k) is kept ≥ c P̄ in the Loewner order, P̄ the
            estimate over every probed sample of the run (:func:`lift_to`); 0: off.

    Attributes:
        S_aD: (N, n, lags·n) Σ of Δa(k) Zᵀ (Z the instruments).
        S_DD: (N, lags·n, lags·n) Σ of X Zᵀ (X the regressors; X = Z on the time axis).
        visits: (N,) probed trials that ran instant k.
        applied: (N,) of those, the trials whose torque at k was applied as requested
            (not saturated). A window counts as measured by these, not by visits
            (a window of saturated visits holds too few samples to measure G).
            An upper bound on the samples the sums hold: the time axis also
            needs k−1 unsaturated and drops whole trials too short to weigh,
            the iteration axis needs a previous probed trial at k.
    """

    def __init__(
        self,
        N: int,
        n: int,
        *,
        window: int,
        lags: int = 3,
        rel_floor: float = 0.05,
        run_floor: float = 0.0,
        clamp: str = "relative",
    ) -> None:
        if clamp not in CLAMPS:
            raise ValueError(f"clamp = {clamp!r}: expected one of {CLAMPS}")
        self.N, self.n, self.window, self.lags, self.rel_floor = N, n, window, lags, rel_floor
        self.run_floor, self.clamp = run_floor, clamp
        r = lags * n
        self.S_aD = np.zeros((N, n, r))
        self.S_DD = np.zeros((N, r, r))
        # the residual's sums (clamp = "confidence"): Σ w Δa Δaᵀ and the samples counted
        self.S_aa = np.zeros((N, n, n))
        self.S_m = np.zeros(N)
        self.visits = np.zeros(N, dtype=np.int64)
        self.applied = np.zeros(N, dtype=np.int64)

    def add(
        self, z: np.ndarray, u: np.ndarray, d: np.ndarray, tau: float, keep: np.ndarray
    ) -> None:  # pragma: no cover - each axis defines it
        raise NotImplementedError

    def _count(self, d: np.ndarray, keep: np.ndarray) -> np.ndarray:
        """Count one trial's probed visits (and those applied as requested) of instants
        0 … K−1, d (K, n) its excitation; returns which instants it probed, (K,)."""
        K = d.shape[0]
        probed = np.any(d != 0, axis=1)
        self.visits[:K] += probed
        self.applied[:K] += probed & keep[:K]
        return probed

    def _weights(self, da: np.ndarray, D: np.ndarray) -> np.ndarray:
        """Per-sample weights 1/σ²(k) from the local residual level (weighted least squares).

        Contacts (a grasp closing, a box set down) make Δa jump by far more than
        the excitation does, over tens of samples. One regression over the
        trial gives residuals; their level, averaged over ±``SMOOTH`` samples
        and normalised per joint, is σ²(k); w = 1/σ² (at most 1, so quiet
        stretches count fully and noisy ones little).
        """
        theta, *_ = np.linalg.lstsq(D, da, rcond=None)
        r2 = (da - D @ theta) ** 2  # (S, n)
        r2 = r2 / np.maximum(np.median(r2, axis=0), 1e-300)
        level = r2.mean(axis=1)
        S = level.shape[0]
        cs = np.concatenate([[0.0], np.cumsum(level)])
        lo = np.clip(np.arange(S) - SMOOTH, 0, S)
        hi = np.clip(np.arange(S) + SMOOTH + 1, 0, S)
        local = (cs[hi] - cs[lo]) / (hi - lo)
        return 1.0 / np.maximum(local, 1.0)

    def coupling(self, prior: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """P(k) for every instant, (N, n, n) symmetric positive definite, and (N,) measured.

        An instant whose window holds fewer than 4·lags·n applied probed visits
        (``applied``) takes the estimate from every probed sample of the run (G
        averaged along the motion, P̄), or the prior while there are too few of
        those too. With ``run_floor`` c > 0 a measured window's P(k) is lifted to
        ≥ c P̄ in every direction.
        """
        N, n, h = self.N, self.n, self.window
        need = 4 * self.lags * n
        P = np.broadcast_to(prior, (N, n, n)).copy()
        measured = np.zeros(N, bool)
        if self.applied.sum() < need:
            return P, measured
        whiten = 1.0 / np.sqrt(np.diag(prior))  # the prior's (diagonal) metric
        overall = self._estimate(
            self.S_aD.sum(0)[None],
            self.S_DD.sum(0)[None],
            whiten,
            self.S_aa.sum(0)[None],
            self.S_m.sum(0)[None],
        )
        if overall is None:
            return P, measured
        P[:] = overall[0]
        cs_aD = np.concatenate([np.zeros((1, *self.S_aD.shape[1:])), np.cumsum(self.S_aD, 0)])
        cs_DD = np.concatenate([np.zeros((1, *self.S_DD.shape[1:])), np.cumsum(self.S_DD, 0)])
        cs_aa = np.concatenate([np.zeros((1, n, n)), np.cumsum(self.S_aa, 0)])
        cs_m = np.concatenate([[0.0], np.cumsum(self.S_m)])
        cs_v = np.concatenate([[0], np.cumsum(self.applied)])
        lo = np.clip(np.arange(N) - h, 0, N)
        hi = np.clip(np.arange(N) + h + 1, 0, N)
        idx = np.flatnonzero(cs_v[hi] - cs_v[lo] >= need)
        if idx.size:
            est = self._estimate(
                cs_aD[hi[idx]] - cs_aD[lo[idx]],
                cs_DD[hi[idx]] - cs_DD[lo[idx]],
                whiten,
                cs_aa[hi[idx]] - cs_aa[lo[idx]],
                cs_m[hi[idx]] - cs_m[lo[idx]],
            )
            if est is not None:
                ok = np.all(np.isfinite(est), axis=(1, 2))
                if self.run_floor > 0 and ok.any():
                    est[ok] = lift_to(est[ok], overall[0], self.run_floor)
                P[idx[ok]] = est[ok]
                measured[idx[ok]] = True
        return P, measured

    def _estimate(
        self,
        A: np.ndarray,
        B: np.ndarray,
        whiten: np.ndarray,
        C: np.ndarray | None = None,
        m: np.ndarray | None = None,
    ) -> np.ndarray | None:
        """G from the sums A (M, n, r), B (M, r, r): the first block of A B⁻¹, made SPD.

        Symmetrised, in the metric diag(whiten) (the torque limits': what the robot
        declares), and its eigenvalues clamped from below: ``clamp = "relative"``
        at rel_floor × the largest; ``"confidence"`` each at CONFIDENCE_Z times its
        own standard error (``"resolved"``: at the lower of that and the relative
        level), from the residual sums C = Σ w Δa Δaᵀ (M, n, n) over m
        (M,) samples (:func:`eigen_standard_errors`). Windows whose B is singular, or
        whose estimate has no positive eigenvalue, come back as NaN; None if all do.
        """
        n = self.n
        out = np.full((A.shape[0], n, n), np.nan)
        ok = np.linalg.cond(B) < 1e10
        if not ok.any():
            return None
        # [G, H₁, …] = A B⁻¹  ⇔  Bᵀ θᵀ = Aᵀ; G is the first block
        theta = np.swapaxes(
            np.linalg.solve(np.swapaxes(B[ok], 1, 2), np.swapaxes(A[ok], 1, 2)), 1, 2
        )
        G = theta[:, :, :n]
        Gw = whiten[:, None] * G * whiten[None, :]
        lam, V = np.linalg.eigh(0.5 * (Gw + np.swapaxes(Gw, 1, 2)))
        top = lam[:, -1]
        if self.clamp != "relative" and C is not None and m is not None:
            se = eigen_standard_errors(A[ok], B[ok], C[ok], m[ok], theta, V, whiten)
            low = CONFIDENCE_Z * se
            if self.clamp == "resolved":  # the relative clamp only where the data do not resolve
                low = np.minimum(low, self.rel_floor * np.abs(top)[:, None])
            low = np.maximum(low, NUMERICAL_FLOOR * np.abs(top)[:, None])
        else:
            low = self.rel_floor * np.abs(top)[:, None]
        lam = np.maximum(lam, low)
        Pw = np.einsum("kij,kj,klj->kil", V, lam, V)
        Pm = Pw / whiten[:, None] / whiten[None, :]
        Pm[top <= 0] = np.nan
        out[ok] = Pm
        return out if np.isfinite(out).any() else None

    def _arrays(self) -> dict[str, np.ndarray]:
        out = {
            "probe_S_aD": self.S_aD,
            "probe_S_DD": self.S_DD,
            "probe_visits": self.visits,
            "probe_applied": self.applied,
        }
        if self.clamp != "relative":  # (only then: the relative clamp's state is as before)
            out |= {"probe_S_aa": self.S_aa, "probe_S_m": self.S_m}
        return out

    def state(self) -> dict[str, np.ndarray]:
        return self._arrays()

    def load(self, state: dict) -> None:
        for key, arr in self._arrays().items():
            if key in state:
                if np.shape(state[key]) != arr.shape:
                    raise ValueError(f"{key}: shape {np.shape(state[key])}, expected {arr.shape}")
                arr[...] = state[key]
        if "probe_visits" in state and "probe_applied" not in state:
            # a checkpoint from before ``applied`` was kept: every visit counted as applied
            self.applied[...] = self.visits


class TimeProbe(Probe):
    """The probe on the time axis: Δa(k) = a(k) − a(k−1) within each probed trial."""

    def add(
        self, z: np.ndarray, u: np.ndarray, d: np.ndarray, tau: float, keep: np.ndarray
    ) -> None:
        """Add one trial: z (K+1, n) outputs, u (K, n) applied, d (K, n) excitation,
        keep (K,) samples to use (e.g. not saturated: the applied torque is the requested one).

        Sample k contributes Δa(k) Dᵀ and D Dᵀ with D = [d(k); d(k−1); …] (the
        lagged excitations: their effect on Δa(k), through the feedback and the
        integration, is estimated alongside G instead of left as noise).
        """
        K = u.shape[0]
        self._count(d[:K], keep)
        if K < 2:
            return
        n, lags = self.n, self.lags
        a = np.diff(z, axis=0) / tau  # (K, n)
        da = a[1:] - a[:-1]  # Δa(k), k = 1 … K−1
        D = np.zeros((K - 1, lags * n))
        for lag in range(lags):  # row r is sample k = r + 1: D[r, lag block] = d(k − lag)
            r0 = max(0, lag - 1)
            D[r0:, lag * n : (lag + 1) * n] = d[r0 + 1 - lag : K - lag]
        live = np.any(d[1:] != 0, axis=1) & keep[1:] & keep[:-1]
        if np.count_nonzero(live) <= 2 * D.shape[1]:
            # a trial too short to judge its own noise level (one that left Ω within a
            # few steps is the violent kind): its samples are not used
            return
        w = self._weights(da[live], D[live])
        ks = np.arange(1, K)[live]
        self.S_aD[ks] += np.einsum("k,ki,kj->kij", w, da[live], D[live])
        self.S_DD[ks] += np.einsum("k,ki,kj->kij", w, D[live], D[live])
        if self.clamp != "relative":
            self.S_aa[ks] += np.einsum("k,ki,kj->kij", w, da[live], da[live])
            self.S_m[ks] += 1.0


class IterationProbe(Probe):
    """The probe on the iteration axis: the same instant k of two probed trials.

    Attributes (besides :class:`Probe`'s): last_a, last_u, last_d (N, n) and
    last_keep (N,) of the last probed trial that ran each instant (there is one
    where ``visits`` > 0). Arguments as :class:`Probe`'s.
    """

    def __init__(self, N: int, n: int, **settings: float) -> None:
        if settings.get("clamp", "relative") != "relative":
            raise ValueError(
                f"clamp = {settings['clamp']!r} needs the time axis (its residual sums)"
            )
        super().__init__(N, n, **settings)
        self.last_a = np.zeros((N, n))
        self.last_u = np.zeros((N, n))
        self.last_d = np.zeros((N, n))
        self.last_keep = np.zeros(N, bool)

    def add(
        self, z: np.ndarray, u: np.ndarray, d: np.ndarray, tau: float, keep: np.ndarray
    ) -> None:
        """Add one trial: z (K+1, n) outputs, u (K, n) applied, d (K, n) excitation,
        keep (K,) samples whose applied torque is the requested one (not saturated).

        Instant k contributes Δa Zᵀ and X Zᵀ (module docstring) where both this trial
        and the last probed trial that ran it were probed and unsaturated there.
        """
        K = u.shape[0]
        d = d[:K]
        has_last = self.visits[:K] > 0  # an earlier probed trial ran the instant
        probed = self._count(d, keep)
        if K == 0:
            return
        n, lags = self.n, self.lags
        a = np.diff(z, axis=0) / tau  # (K, n)
        ks = np.flatnonzero(probed & keep[:K] & has_last & self.last_keep[:K])
        if ks.size:
            dd = d - self.last_d[:K]  # Δd (K, n)
            X = np.zeros((ks.size, lags * n))
            Z = np.zeros((ks.size, lags * n))
            X[:, :n] = u[ks] - self.last_u[ks]  # the applied Δu(k)
            Z[:, :n] = dd[ks]
            for lag in range(1, lags):  # Δd(k − lag), 0 before the first instant
                j = ks - lag
                blk = np.where((j >= 0)[:, None], dd[np.maximum(j, 0)], 0.0)
                X[:, lag * n : (lag + 1) * n] = blk
                Z[:, lag * n : (lag + 1) * n] = blk
            da = a[ks] - self.last_a[ks]
            w = self._weights(da, X) if ks.size > 2 * X.shape[1] else np.ones(ks.size)
            self.S_aD[ks] += np.einsum("k,ki,kj->kij", w, da, Z)
            self.S_DD[ks] += np.einsum("k,ki,kj->kij", w, X, Z)
        self.last_a[:K][probed] = a[probed]
        self.last_u[:K][probed] = u[probed]
        self.last_d[:K][probed] = d[probed]
        self.last_keep[:K][probed] = keep[:K][probed]

    def _arrays(self) -> dict[str, np.ndarray]:
        return {
            **super()._arrays(),
            "probe_last_a": self.last_a,
            "probe_last_u": self.last_u,
            "probe_last_d": self.last_d,
            "probe_last_keep": self.last_keep,
        }


def lift_to(P: np.ndarray, ref: np.ndarray, c: float) -> np.ndarray:
    """P (M, n, n) symmetric, each lifted to ≥ c · ref (ref (n, n) SPD) in the Loewner order.

    In ref's metric (ref = L Lᵀ, T = L⁻¹ P L⁻ᵀ) every eigenvalue of T below c is
    raised to c: the smallest change of P (in that metric) with P ⪰ c ref. A P
    already ⪰ c ref is returned unchanged in value (up to rounding).
    """
    L = np.linalg.cholesky(ref)
    Li = np.linalg.inv(L)
    T = Li @ P @ Li.T
    lam, V = np.linalg.eigh(0.5 * (T + np.swapaxes(T, 1, 2)))
    low = lam[:, 0] < c
    out = np.array(P, dtype=float, copy=True)
    if low.any():
        Tl = np.einsum("kij,kj,klj->kil", V[low], np.maximum(lam[low], c), V[low])
        out[low] = L @ Tl @ L.T
    return out


def eigen_standard_errors(
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    m: np.ndarray,
    theta: np.ndarray,
    V: np.ndarray,
    whiten: np.ndarray,
) -> np.ndarray:
    """Standard error of vⱼᵀ G_w vⱼ for each eigenvector vⱼ (columns of V, (M, n, n)).

    Least squares Δa = θ D + ε with weights w (the time axis: X = Z = D, B = Σ w D Dᵀ
    symmetric): the residual covariance is Σ_ε = (C − θ Aᵀ) / (m − r) (C − A B⁻¹ Aᵀ,
    the weighted residual sum) and Cov(G_ij, G_kl) = Σ_ε,ik (B⁻¹)_jl (G's block of B⁻¹).
    In the whitened metric G_w = W G W both factors take W on each side, so
    Var(vᵀ G_w v) = (vᵀ W Σ_ε W v)(vᵀ W B⁻¹_GG W v). Returns (M, n), ≥ 0.
    """
    n, r = V.shape[1], B.shape[1]
    rss = C - np.einsum("kir,kjr->kij", theta, A)
    sig = rss / np.maximum(m - r, 1.0)[:, None, None]
    Bi = np.linalg.inv(B)[:, :n, :n]
    W = whiten[:, None] * whiten[None, :]
    q_e = np.einsum("kij,kil,klj->kj", V, sig * W, V)
    q_b = np.einsum("kij,kil,klj->kj", V, Bi * W, V)
    return np.sqrt(np.maximum(q_e, 0.0) * np.maximum(q_b, 0.0))


def make_probe(
    axis: str,
    N: int,
    n: int,
    *,
    window: int,
    run_floor: float = 0.0,
    clamp: str = "relative",
) -> Probe:
    """The probe of ``ControllerConfig.probe_axis`` (``run_floor``: ``probe_run_floor``,
    ``clamp``: ``probe_clamp``)."""
    if axis == "time":
        return TimeProbe(N, n, window=window, run_floor=run_floor, clamp=clamp)
    if axis == "iteration":
        return IterationProbe(N, n, window=window, run_floor=run_floor, clamp=clamp)
    raise ValueError(f"probe_axis = {axis!r}: expected 'time' or 'iteration'")
