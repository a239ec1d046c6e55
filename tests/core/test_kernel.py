"""The compiled per-step path (core/kernel/) against the numpy reference.

One control step (basis, modification (12)–(24), law (25)) must agree with
the reference to round-off for every p = 0 … n; where the SVD is not unique
(rank-deficient Ĝ) the kernel hands the step to the reference, so the two
agree exactly. The floor (Ḡ = V max(Λ, g₀) Vᵀ, unique for any Ĝ) the kernel
computes itself for every Ĝ: symmetric positive definite, indefinite,
rank-deficient, zero. Over a whole closed-loop trial round-off is amplified by the
plant and the learning: the kernel's difference from the reference must stay
of the size a one-ulp change of the reference's own input makes.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from itnn_mujoco.core import kernel
from itnn_mujoco.core.config import BasisConfig, ControllerConfig
from itnn_mujoco.core.controller import IterativeNNController, TrackingProblem

pytestmark = pytest.mark.skipif(not kernel.available(), reason="numba not installed")


def controllers(n: int, basis: BasisConfig, rng, **cfg):
    N = 20
    q_d = np.cumsum(rng.normal(size=(N + 1, n)) * 1e-2, axis=0)
    prob = TrackingProblem.for_robot(q_d, np.gradient(q_d, axis=0), 0.01, np.full(n, 10.0))
    cfg.setdefault("floor", 0.0)  # the threshold rule unless a test asks for the floor
    config = ControllerConfig(basis=basis, gain=(3.0,), **{"probe": 0.0, **cfg})
    ref = IterativeNNController(prob, config, kernel=False)
    ker = IterativeNNController(prob, config, kernel=True)
    return prob, ref, ker


def set_instant(ctrls, k, G, rng, L, phi_scale=1.0):
    """Ŵ(k) with W_g giving Ĝ = G for φ = [1, 0, …] (the taylor/constant basis at x = x_d)."""
    n = G.shape[0]
    d = (n + 1) * L
    W = rng.normal(size=(d, n)) * 0.3
    for j in range(n):
        W[L + j * L, :] = G[:, j] / phi_scale
    A = rng.normal(size=(d, d))
    F = 0.05 * A @ A.T + 0.1 * np.eye(d)  # symmetric positive definite
    e = rng.normal(size=n) * 1e-3
    for c in ctrls:
        c.networks.W[k] = W
        c.networks.F[k] = F
        c.e_prev[k + 1] = e


def with_singular_values(n, s, rng):
    U, _ = np.linalg.qr(rng.normal(size=(n, n)))
    V, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return U @ np.diag(s) @ V.T


def step_both(ref, ker, k, x):
    ref.start_trial()
    ker.start_trial()
    u_ref, u_ker = ref.act(k, x), ker.act(k, x)
    return u_ref, u_ker, ref._trial, ker._trial


@pytest.mark.parametrize("n", [1, 2, 6, 7])
@pytest.mark.parametrize("kind", ["constant", "taylor"])
def test_one_step_agrees_to_round_off_for_every_p(n, kind):
    rng = np.random.default_rng(n)
    basis = BasisConfig(kind=kind, scale=(0.05, 0.5))
    prob, ref, ker = controllers(n, basis, rng)
    L = ref.basis.size
    T = ref.config.threshold
    k = 5
    x = prob.x_d[k].copy()  # ξ = 0: φ = [1, 0, …], so Ĝ is what set_instant puts there
    for p in range(n + 1):
        for trial in range(5):
            s = np.sort(np.concatenate([T * (1.5 + rng.random(p) * 20), T * rng.random(n - p)]))
            s = s[::-1] * (1 if trial else 1e-3 ** (n - p > 0))  # one case far below T
            set_instant((ref, ker), k, with_singular_values(n, s, rng), rng, L)
            u_ref, u_ker, tr, tk = step_both(ref, ker, k, x + rng.normal(size=x.size) * 1e-4)
            assert tk.p[k] == tr.p[k]
            scale = np.abs(u_ref).max()
            np.testing.assert_allclose(u_ker, u_ref, rtol=0, atol=1e-12 * scale)
            for key in ("smin", "bound", "absdet"):
                np.testing.assert_allclose(
                    getattr(tk, key)[k], getattr(tr, key)[k], rtol=1e-12, atol=1e-300
                )


@pytest.mark.parametrize("kind", ["rbf", "fuzzy", "high_order"])
def test_other_bases_agree_to_round_off(kind):
    rng = np.random.default_rng(7)
    n = 3
    prob, ref, ker = controllers(n, BasisConfig(kind=kind, scale=(0.05, 0.5), degree=2), rng)
    for k in range(prob.N):
        d = ref.networks.d
        W = rng.normal(size=(d, n))
        A = rng.normal(size=(d, d))
        for c in (ref, ker):
            c.networks.W[k] = W
            c.networks.F[k] = 0.05 * A @ A.T + 0.1 * np.eye(d)
        x = prob.x_d[k] + rng.normal(size=prob.m) * 0.02
        u_ref, u_ker, tr, tk = step_both(ref, ker, k, x)
        assert tk.p[k] == tr.p[k]
        np.testing.assert_allclose(u_ker, u_ref, rtol=0, atol=1e-11 * np.abs(u_ref).max())


@pytest.mark.parametrize("rank", [0, 1, 3, 5])
def test_rank_deficient_coupling_takes_the_reference_choice(rank):
    """Ĝ of rank r < n: the null-space bases are LAPACK's choice, the step is the reference's."""
    rng = np.random.default_rng(rank)
    n = 6
    prob, ref, ker = controllers(n, BasisConfig(kind="constant"), rng)
    k = 3
    s = np.concatenate([0.05 + rng.random(rank), np.zeros(n - rank)])[::-1]
    s = np.sort(s)[::-1]
    set_instant((ref, ker), k, with_singular_values(n, s, rng), rng, 1)
    u_ref, u_ker, _, tk = step_both(ref, ker, k, prob.x_d[k] + 1e-3)
    if rank == 0:  # Ĝ = 0 exactly (the first trial): the kernel's choice is LAPACK's, U = V = I
        for c in (ref, ker):
            c.networks.W[k][1:] = 0.0
        u_ref, u_ker, _, tk = step_both(ref, ker, k, prob.x_d[k] + 1e-3)
        np.testing.assert_allclose(u_ker, u_ref, rtol=1e-13, atol=0)
    else:
        np.testing.assert_array_equal(u_ker, u_ref)
    assert tk.absdet[k] >= tk.bound[k] * (1 - 1e-9)  # Theorem 1


def test_theorem_1_bound_holds_on_the_kernel_path():
    """|det Ḡ| ≥ c^{n−p} T^p σ'_min^{n−p}, checked on the kernel's own numbers."""
    rng = np.random.default_rng(11)
    n = 6
    prob, ref, ker = controllers(n, BasisConfig(kind="constant"), rng)
    for p in range(n):
        T = ker.config.threshold
        s = np.sort(np.concatenate([T * (2 + rng.random(p)), T * 0.5 * rng.random(n - p)]))[::-1]
        set_instant((ref, ker), 2, with_singular_values(n, s, rng), rng, 1)
        ker.start_trial()
        ker.act(2, prob.x_d[2])
        tr = ker._trial
        assert tr.p[2] == p
        assert tr.absdet[2] >= tr.bound[2] > 0


def test_which_configurations_the_kernel_covers(monkeypatch):
    rng = np.random.default_rng(0)
    threshold_rule = ControllerConfig(probe=0.0, floor=0.0)
    assert kernel.covers(threshold_rule)
    assert kernel.covers(ControllerConfig.paper())
    assert kernel.covers(ControllerConfig(probe=0.0, modification=False, floor=0.0))
    assert kernel.covers(ControllerConfig())  # the tuned default: the floor
    # not compiled: the threshold rule's SVD tie-break runs the numpy path
    assert not kernel.covers(ControllerConfig(probe=0.0, floor=0.0, svd_alignment=True))
    # the rule answers: with the floor the tie-break (a threshold-rule setting) is not used
    assert kernel.covers(ControllerConfig(svd_alignment=True))
    assert kernel.covers(ControllerConfig(probe=0.2))  # the floor in the probe's metric
    # what happens at a trial's end only (numpy) leaves the step compiled
    assert kernel.covers(ControllerConfig(probe=0.2, probe_axis="iteration", probe_trials=2))
    assert kernel.covers(ControllerConfig(error_weighting=True))
    assert kernel.covers(ControllerConfig(prior_scale=100.0))
    aligned = ControllerConfig(probe=0.0, floor=0.0, svd_alignment=True)
    assert not kernel.covers(aligned)
    prob, _, _ = controllers(2, BasisConfig(), rng)
    assert not IterativeNNController(prob, aligned).uses_kernel
    with pytest.raises(ValueError, match="does not cover"):
        IterativeNNController(prob, aligned, kernel=True)
    assert IterativeNNController(prob, threshold_rule).uses_kernel
    assert IterativeNNController(prob, ControllerConfig(probe=0.0)).uses_kernel
    monkeypatch.setenv("ITNN_KERNEL", "0")
    assert not IterativeNNController(prob, threshold_rule).uses_kernel


def test_law_11_agrees_and_refuses_a_singular_coupling():
    from itnn_mujoco.errors import SingularCouplingError

    rng = np.random.default_rng(3)
    n = 4
    prob, ref, ker = controllers(n, BasisConfig(kind="constant"), rng, modification=False)
    s = np.array([2.0, 1.0, 0.3, 0.01])
    set_instant((ref, ker), 4, with_singular_values(n, s, rng), rng, 1)
    u_ref, u_ker, _, _ = step_both(ref, ker, 4, prob.x_d[4])
    np.testing.assert_allclose(u_ker, u_ref, rtol=0, atol=1e-12 * np.abs(u_ref).max())
    set_instant((ref, ker), 4, with_singular_values(n, np.array([1, 1, 1, 1e-14]), rng), rng, 1)
    for c in (ref, ker):
        c.start_trial()
        with pytest.raises(SingularCouplingError):
            c.act(4, prob.x_d[4])


# ------------------------------------------------------------------ the floor
def kernel_only(ker, monkeypatch):
    """Make a step the kernel hands to the numpy path fail: the kernel must finish it."""

    def refuse(k, x):
        raise AssertionError(f"the kernel handed step {k} to the numpy path")

    monkeypatch.setattr(ker, "_act_numpy", refuse)


def coupling_of_kind(kind, n, g0, rng):
    """Ĝ: 'spd' (eigenvalues of its symmetric part about g₀ on both sides), 'indefinite',
    'rank' (rank < n, not symmetric), 'skew' (a large antisymmetric part), 'zero'."""
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    if kind == "spd":
        lam = g0 * np.exp(rng.uniform(-3, 3, n))
        return (Q * lam) @ Q.T
    if kind == "indefinite":
        return (Q * (g0 * rng.uniform(-5, 5, n))) @ Q.T + 0.3 * g0 * rng.normal(size=(n, n))
    if kind == "rank":
        r = int(rng.integers(0, n))
        s = np.concatenate([g0 * rng.uniform(0.5, 10, r), np.zeros(n - r)])
        return with_singular_values(n, s, rng)
    if kind == "skew":
        B = rng.normal(size=(n, n)) * g0 * 5
        return (Q * (g0 * np.exp(rng.uniform(-1, 2, n)))) @ Q.T + (B - B.T)
    return np.zeros((n, n))


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(1, 7),
    kind=st.sampled_from(["spd", "indefinite", "rank", "skew", "zero"]),
    basis_kind=st.sampled_from(["constant", "taylor"]),
    seed=st.integers(0, 2**32 - 1),
)
def test_floor_one_step_agrees_to_round_off(n, kind, basis_kind, seed):
    """Ḡ = V max(Λ, g₀) Vᵀ, f̄ = f̂ + βᵀF[:, :L]φ and law (25), kernel vs modify(floor=g₀):
    u to 1e-13 relative, the same p = #{λ > g₀}, bound g₀ⁿ, |det Ḡ|, σ_min(Ĝ)."""
    rng = np.random.default_rng(seed)
    basis = BasisConfig(kind=basis_kind, scale=(0.05, 0.5))
    prob, ref, ker = controllers(n, basis, rng, floor=1.0)
    with pytest.MonkeyPatch.context() as mp:
        kernel_only(ker, mp)
        L = ref.basis.size
        k = 4
        x = prob.x_d[k].copy()  # ξ = 0: φ = [1, 0, …] and Ĝ is what set_instant puts there
        g0 = ref.floor_level(np.ones(1))
        G = coupling_of_kind(kind, n, g0, rng)
        set_instant((ref, ker), k, G, rng, L)
        if kind == "zero":
            for c in (ref, ker):
                c.networks.W[k][L:] = 0.0
        u_ref, u_ker, tr, tk = step_both(ref, ker, k, x)
    lam = np.linalg.eigvalsh(0.5 * (G + G.T))
    assert tk.p[k] == tr.p[k] == np.count_nonzero(lam > g0)
    np.testing.assert_allclose(u_ker, u_ref, rtol=0, atol=1e-13 * np.abs(u_ref).max())
    np.testing.assert_allclose(tk.bound[k], g0**n, rtol=1e-14)
    np.testing.assert_allclose(tk.absdet[k], tr.absdet[k], rtol=1e-13)
    smax = np.linalg.svd(G, compute_uv=False)[0]  # σ_min: to LAPACK's accuracy, ε σ_max
    np.testing.assert_allclose(tk.smin[k], tr.smin[k], rtol=0, atol=1e-13 * smax + 1e-300)


def test_floor_from_zero_weights_is_the_trial_0_coupling(monkeypatch):
    """W = 0, F = γI (trial 0): Ĝ = 0, f̂ = 0, and F[:, :L]φ ⊥ the columns of F_nLᵀΦ, so
    f̄ = 0 and Ḡ = g₀ I = ϑcγ‖φ‖ I: u = ((z_d(k+1) − z)/τ + K e(k+1, i−1)) / (ϑcγ‖φ‖)."""
    rng = np.random.default_rng(5)
    n = 4
    prob, _, ker = controllers(n, BasisConfig(kind="taylor", scale=(0.05, 0.5)), rng, floor=1.3)
    kernel_only(ker, monkeypatch)
    cfg = ker.config
    k = 7
    e = rng.normal(size=n) * 1e-3
    ker.e_prev[k + 1] = e
    x = prob.x_d[k] + rng.normal(size=prob.m) * 0.01
    phi = ker.basis((x - prob.x_d[k]) / ker.basis.scale)
    ker.start_trial()
    u = ker.act(k, x)
    g0 = 1.3 * cfg.c * cfg.gamma * np.linalg.norm(phi)
    expected = ((ker.target[k + 1] - prob.C @ x) / prob.tau + ker.K * e) / g0
    np.testing.assert_allclose(u, expected, rtol=1e-13)
    assert ker._trial.p[k] == 0
    np.testing.assert_allclose(ker._trial.absdet[k], g0**n, rtol=1e-13)


def test_floor_unfloored_but_ill_conditioned_coupling_is_refused_on_both_paths():
    """p = n (every eigenvalue of (Ĝ + Ĝᵀ)/2 above g₀): the numpy path hands σ(Ĝ) to law (25),
    which refuses σ_min ≤ σ_max · 1e-12. Ĝ = aI + K, K antisymmetric with eigenvalues
    0, ±iω: σ(Ĝ) = a, √(a² + ω²), √(a² + ω²); with ω = 1e13 a both paths refuse."""
    from itnn_mujoco.errors import SingularCouplingError

    rng = np.random.default_rng(2)
    n = 3
    prob, ref, ker = controllers(n, BasisConfig(kind="constant"), rng, floor=1.0)
    a = 2 * ref.floor_level(np.ones(1))
    w = 1e13 * a / np.sqrt(2)
    K = np.array([[0.0, w, w], [-w, 0.0, 0.0], [-w, 0.0, 0.0]])  # eigenvalues 0, ±i·√2·w
    set_instant((ref, ker), 3, a * np.eye(n) + K, rng, 1)
    for c in (ref, ker):
        c.start_trial()
        with pytest.raises(SingularCouplingError):
            c.act(3, prob.x_d[3])
        assert c._trial.p[3] == n


@settings(max_examples=30, deadline=None)
@given(
    n=st.integers(1, 7),
    kind=st.sampled_from(["spd", "indefinite", "rank", "skew", "zero"]),
    seed=st.integers(0, 2**32 - 1),
    probing=st.booleans(),
)
def test_floor_in_the_probes_metric_agrees_to_round_off(n, kind, seed, probing):
    """Ḡ ≥ g₀P with P = LLᵀ (the probe's metric, or one set from outside without probing,
    as scripts/metric_oracle.py does) and, probing, its excitation d(k), kernel vs
    modify(metric=L) (+ d(k)): u (and the recorded request) to 1e-13 relative, p, bound
    g₀ⁿ det P, |det Ḡ|."""
    rng = np.random.default_rng(seed)
    N = 20
    q_d = np.cumsum(rng.normal(size=(N + 1, n)) * 1e-2, axis=0)
    prob = TrackingProblem.for_robot(
        q_d, np.gradient(q_d, axis=0), 0.01, np.full(n, 10.0), u_max=np.full(n, 5.0)
    )
    probe = 0.2 if probing else 0.0
    config = ControllerConfig(basis=BasisConfig(kind="constant"), gain=(3.0,), probe=probe)
    ref = IterativeNNController(prob, config, kernel=False)
    ker = IterativeNNController(prob, config, kernel=True)
    assert ref.probing == ker.probing == probing and ker.uses_kernel
    B = rng.normal(size=(N, n, n))
    metric = np.linalg.cholesky(B @ B.transpose(0, 2, 1) + 0.5 * np.eye(n))
    for c in (ref, ker):
        c.rule.metric = metric.copy()
    k = 6
    g0 = ref.floor_level(np.ones(1))
    G = coupling_of_kind(kind, n, g0 * float(np.mean(np.diag(metric[k] @ metric[k].T))), rng)
    set_instant((ref, ker), k, G, rng, 1)
    if kind == "zero":
        for c in (ref, ker):
            c.networks.W[k][1:] = 0.0
    with pytest.MonkeyPatch.context() as mp:
        kernel_only(ker, mp)
        u_ref, u_ker, tr, tk = step_both(ref, ker, k, prob.x_d[k])
    assert tk.p[k] == tr.p[k]
    np.testing.assert_allclose(u_ker, u_ref, rtol=0, atol=1e-13 * np.abs(u_ref).max())
    if probing:
        assert np.any(ker._trial.dither[k] != 0)  # the first visits probe
        np.testing.assert_allclose(
            ker._trial.u_req[k], ref._trial.u_req[k], rtol=0, atol=1e-13 * np.abs(u_ref).max()
        )
    for key in ("bound", "absdet"):
        np.testing.assert_allclose(getattr(tk, key)[k], getattr(tr, key)[k], rtol=1e-12)


def test_floor_level_is_the_callers():
    """g₀ comes from the controller's floor_coefficients() on both paths: change it there
    and the kernel follows (it bakes in no formula of its own)."""
    rng = np.random.default_rng(9)
    n = 3
    prob, ref, ker = controllers(n, BasisConfig(kind="constant"), rng, floor=1.0)
    for c in (ref, ker):
        c.floor_coefficients = lambda: (0.7, 0.0)  # a level that does not scale with ‖φ‖
    G = coupling_of_kind("indefinite", n, 0.7, rng)
    set_instant((ref, ker), 2, G, rng, 1)
    u_ref, u_ker, tr, tk = step_both(ref, ker, 2, prob.x_d[2])
    assert tk.p[2] == tr.p[2] == np.count_nonzero(np.linalg.eigvalsh(G + G.T) > 1.4)
    np.testing.assert_allclose(tk.bound[2], 0.7**n, rtol=1e-14)
    np.testing.assert_allclose(u_ker, u_ref, rtol=0, atol=1e-13 * np.abs(u_ref).max())


# ------------------------------------------------------------------ full trials
def rel(a, b):
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(a)), 1e-300))


@pytest.mark.parametrize("rule", ["threshold", "floor", "probe"])
@pytest.mark.parametrize(("task_name", "warmup"), [("two_link", 3), ("jaco_pick_place", 12)])
def test_full_trial_agrees_as_round_off_does(task_name, warmup, rule):
    """One learning trial, kernel vs reference from the same networks: states, controls
    and the weights after the update differ by no more than a one-ulp change of Ŵ makes
    the reference differ from itself (and by ≤ 1e-8 relative: the per-step 1e-15 grows
    through the contacts and the feedback, as it does for any change of rounding)."""
    from itnn_mujoco.testbed.environment import make_environment
    from itnn_mujoco.testbed.task import load_task
    from itnn_mujoco.training.runner import make_controller, run_trial

    task = load_task(task_name)
    cfg = task.controller.for_scheme("tuned")  # the tuned default: the probe's floor
    if rule == "threshold":
        cfg = cfg.replace(floor=0.0, probe=0.0)
    if rule == "floor":  # the identity floor, g₀ = cγ
        cfg = cfg.replace(probe=0.0)
    if rule == "probe":  # the floor in the probe's measured metric, with its excitation
        cfg = cfg.replace(probe=0.2)
    env = make_environment(task)
    base = make_controller(env, cfg)
    prob = base.problem
    ref = IterativeNNController(prob, cfg, kernel=False)
    for _ in range(warmup):
        run_trial(env, ref)
    state = {k: np.copy(v) for k, v in ref.state_dict().items()}

    handed_over = []

    def trial(use_kernel, ulp=False):
        c = IterativeNNController(prob, cfg, kernel=use_kernel)
        if use_kernel:  # count the steps the kernel hands to the numpy path
            numpy_step = c._act_numpy
            c._act_numpy = lambda k, x: handed_over.append(k) or numpy_step(k, x)
        s = {k: np.copy(v) for k, v in state.items()}
        if ulp:
            s["W"] *= 1 + np.finfo(float).eps
        c.load_state_dict(s)
        report, _, _ = run_trial(env, c)
        return report, c.state_dict()

    (ra, sa), (rb, sb), (rc, sc) = trial(False), trial(True), trial(False, ulp=True)
    assert ra.reached == rb.reached == rc.reached
    if rule != "threshold":  # Ḡ is unique for every Ĝ: the kernel finishes every step itself
        assert handed_over == []
    if rule == "probe":
        assert ref.probing
    runs = {"reference": (ra, sa), "kernel": (rb, sb), "one ulp": (rc, sc)}
    for name in ("x", "u", "W", "F"):
        v = {
            key: r.x if name == "x" else r.u if name == "u" else s[name]
            for key, (r, s) in runs.items()
        }
        diff, one_ulp = rel(v["reference"], v["kernel"]), rel(v["reference"], v["one ulp"])
        print(f"{task_name} {rule} {name}: kernel {diff:.2e}, one ulp of W {one_ulp:.2e}")
        assert diff <= max(30 * one_ulp, 1e-13), name
        assert diff <= 1e-8, name


def test_act_and_observe_act_read_a_state_in_any_layout_bit_for_bit():
    """The entry points bound at start_trial (kernel.bound) take 1-D C float64 vectors: a
    list, a strided view or an integer-free copy of the same numbers gives the same control
    bit for bit, and the same as the numpy reference to round-off."""
    rng = np.random.default_rng(7)
    n = 6
    prob, ref, ker = controllers(n, BasisConfig(kind="taylor", scale=(0.05, 0.5)), rng, floor=1.0)
    k = 4
    set_instant(
        (ref, ker), k, with_singular_values(n, np.linspace(3.0, 0.5, n), rng), rng, 1 + 2 * n
    )
    x = prob.x_d[k] + rng.normal(size=prob.m) * 1e-3
    ref.start_trial()
    u_ref = ref.act(k, x)
    ker.start_trial()
    u = ker.act(k, x)
    np.testing.assert_allclose(u, u_ref, rtol=0, atol=1e-13 * np.abs(u_ref).max())
    strided = np.repeat(x, 2)[::2]
    assert not strided.flags.c_contiguous
    for variant in (list(x), strided, tuple(x)):
        ker.start_trial()
        assert np.array_equal(ker.act(k, variant), u)
    # observe(k − 1) then act(k): the same control from a strided x and a list u
    u_prev = rng.normal(size=n)
    ker.start_trial()
    stop, u_obs = ker.observe_act(k - 1, u_prev, x)
    assert not stop and np.array_equal(u_obs, u)
    ker.start_trial()
    stop, u_obs2 = ker.observe_act(k - 1, list(u_prev), strided)
    assert not stop and np.array_equal(u_obs2, u)
    assert np.array_equal(ker._trial.u[k - 1], u_prev) and np.array_equal(ker._trial.x[k], x)
