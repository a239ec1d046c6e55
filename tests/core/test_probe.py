"""The probe (core/probe.py) and the floor in its metric (modification.modify(metric=...))."""

from __future__ import annotations

import numpy as np
import pytest

from itnn_mujoco.core.modification import modify
from itnn_mujoco.core.probe import (
    IterationProbe,
    TimeProbe,
    eigen_standard_errors,
    excitation,
    lift_to,
    prior_coupling,
)


def _spd(rng, n, lo, hi):
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return (Q * rng.uniform(lo, hi, n)) @ Q.T


def _closed_loop(G_of_k, N, n, tau, amp, seed=0):
    """z(k+1) = z(k) + τ (f(k) + G(k) u(k)), u = soft feedback + dither: a first-order plant."""
    rng = np.random.default_rng(seed)
    t = np.arange(N) * tau
    f = np.stack([np.sin(1.3 * t + j) * 3.0 for j in range(n)], axis=1)  # smooth drift
    d = amp * excitation(seed, 0, N, n)
    z = np.zeros((N + 1, n))
    u = np.zeros((N, n))
    for k in range(N):
        G = G_of_k(k)
        u_fb = -np.linalg.solve(5.0 * G, z[k] / tau + f[k])  # a soft, stable law
        u[k] = u_fb + d[k] + 0.01 * rng.standard_normal(n)  # unmodelled torque noise
        z[k + 1] = z[k] + tau * (f[k] + G @ u[k])
    return z, u, d


def test_probe_measures_a_constant_coupling():
    """With a known SPD G the instrument estimate P recovers it (the noise only adds variance)."""
    rng = np.random.default_rng(3)
    n, N, tau = 3, 600, 0.01
    G = _spd(rng, n, 0.5, 4.0)
    z, u, d = _closed_loop(lambda k: G, N, n, tau, amp=0.5)
    probe = TimeProbe(N, n, window=10 * n)
    probe.add(z, u, d, tau, np.ones(N, bool))
    P, measured = probe.coupling(np.eye(n))
    assert measured[20:-20].all()
    err = np.linalg.norm(P[20:-20] - G, axis=(1, 2)) / np.linalg.norm(G)
    assert np.median(err) < 0.05, np.median(err)


def test_probe_follows_a_slowly_varying_coupling():
    rng = np.random.default_rng(4)
    n, N, tau = 2, 1500, 0.01
    G0, G1 = _spd(rng, n, 0.5, 2.0), _spd(rng, n, 2.0, 8.0)

    def G_of_k(k):
        s = k / N
        return (1 - s) * G0 + s * G1

    z, u, d = _closed_loop(G_of_k, N, n, tau, amp=0.5)
    probe = TimeProbe(N, n, window=10 * n)
    probe.add(z, u, d, tau, np.ones(N, bool))
    P, _ = probe.coupling(np.eye(n))
    for k in (200, 750, 1300):
        rel = np.linalg.norm(P[k] - G_of_k(k)) / np.linalg.norm(G_of_k(k))
        assert rel < 0.1, (k, rel)


def test_unmeasured_instants_take_the_prior_then_the_run_wide_estimate():
    n, N, tau = 2, 300, 0.01
    G = np.diag([1.0, 2.0])
    z, u, d = _closed_loop(lambda k: G, 100, n, tau, amp=0.5)
    probe = TimeProbe(N, n, window=10 * n)
    prior = prior_coupling(np.array([2.0, 2.0]), np.array([10.0, 5.0]), tau)
    np.testing.assert_allclose(prior, np.diag([20.0, 40.0]))  # e_Ω / (τ ū)
    P, measured = probe.coupling(prior)
    assert not measured.any() and np.allclose(P, prior)  # no data: the prior
    probe.add(z, u, d, tau, np.ones(100, bool))
    P, measured = probe.coupling(prior)
    assert measured[10:80].all() and not measured[140:].any()
    # beyond the data: the estimate from every probed sample, close to G, not the prior
    assert np.allclose(P[140:], P[-1])
    assert np.linalg.norm(P[-1] - G) / np.linalg.norm(G) < 0.1


def test_lift_to_raises_only_the_directions_below_c_times_the_reference():
    rng = np.random.default_rng(11)
    # analytic: in the identity metric the eigenvalues below c become c, the rest stay
    P = np.array([[[0.1, 0.0], [0.0, 2.0]]])
    np.testing.assert_allclose(lift_to(P, np.eye(2), 1.0)[0], np.diag([1.0, 2.0]))
    for _ in range(20):
        n = int(rng.integers(2, 7))
        ref = _spd(rng, n, 0.2, 5.0)
        Ps = np.stack([_spd(rng, n, 0.01, 8.0) for _ in range(5)])
        c = float(rng.uniform(0.1, 1.0))
        out = lift_to(Ps, ref, c)
        Li = np.linalg.inv(np.linalg.cholesky(ref))
        for P, Q in zip(Ps, out, strict=True):
            T, TQ = Li @ P @ Li.T, Li @ Q @ Li.T
            # Q ⪰ c ref, Q ⪰ P, and its eigenvalues in ref's metric are max(λ(T), c)
            assert np.linalg.eigvalsh(TQ - c * np.eye(n)).min() > -1e-9
            assert np.linalg.eigvalsh(TQ - T).min() > -1e-9
            np.testing.assert_allclose(
                np.linalg.eigvalsh(TQ), np.maximum(np.linalg.eigvalsh(T), c), rtol=1e-9
            )
        # a P already above c ref is left as it is
        above = ref * 2.0 * c + _spd(rng, n, 0.0, 1.0)
        np.testing.assert_allclose(lift_to(above[None], ref, c)[0], above, rtol=1e-12)


def test_run_floor_keeps_every_window_at_least_the_run_wide_coupling():
    """G rises from G0 to G1 ⪰ G0 along the motion: with run_floor = 1 the windows where
    G is below the run's average read the average (softer, never stiffer than it), the
    windows where it is above read G as without the floor."""
    rng = np.random.default_rng(4)
    n, N, tau = 2, 1500, 0.01
    G0 = _spd(rng, n, 0.5, 1.0)
    G1 = 4.0 * G0

    def G_of_k(k):
        s = k / N
        return (1 - s) * G0 + s * G1

    z, u, d = _closed_loop(G_of_k, N, n, tau, amp=0.5)
    estimates = {}
    for c in (0.0, 1.0):
        probe = TimeProbe(N, n, window=10 * n, run_floor=c)
        probe.add(z, u, d, tau, np.ones(N, bool))
        estimates[c], measured = probe.coupling(np.eye(n))
    plain, lifted = estimates[0.0], estimates[1.0]
    probe = TimeProbe(N, n, window=10 * n)
    probe.add(z, u, d, tau, np.ones(N, bool))
    Pbar = probe._estimate(probe.S_aD.sum(0)[None], probe.S_DD.sum(0)[None], np.ones(n))[0]
    # the run-wide estimate sits between G0 and G1 (the average coupling ≈ 2.5 G0)
    assert 1.5 < np.linalg.eigvalsh(np.linalg.solve(G0, Pbar)).min() < 3.5
    Li = np.linalg.inv(np.linalg.cholesky(Pbar))
    for k in np.flatnonzero(measured):
        assert np.linalg.eigvalsh(Li @ (lifted[k] - Pbar) @ Li.T).min() > -1e-9, k
    # early (G ≈ G0, well below the average): lifted to about P̄, far above G
    assert np.linalg.norm(lifted[100] - Pbar) / np.linalg.norm(Pbar) < 0.1
    assert np.linalg.norm(plain[100] - G_of_k(100)) / np.linalg.norm(G_of_k(100)) < 0.15
    # late (G ≈ G1 ⪰ P̄): the window's own estimate, untouched
    np.testing.assert_allclose(lifted[1400], plain[1400])


def test_a_window_counts_only_the_samples_the_plant_applied():
    """Saturated samples never enter the sums, so a window is measured only once it
    holds enough applied ones (4·lags·n), however many trials visited it: where only
    two steps in twelve were applied, two trials leave it unmeasured (its P the estimate
    over every sample, not one from a handful), and a third, applied throughout,
    measures it."""
    n, N, tau = 2, 400, 0.01
    G = np.diag([1.0, 2.0])
    h = 10 * n
    probe = TimeProbe(N, n, window=h)
    keep = np.ones(N, bool)
    region = np.arange(150, 300)
    keep[region[region % 12 > 1]] = False  # saturated but for 2 steps in 12
    for trial in range(2):
        z, u, d = _closed_loop(lambda k: G, N, n, tau, amp=0.5, seed=trial)
        probe.add(z, u, d, tau, keep)
    assert (probe.visits == 2).all()
    inner = slice(150 + h, 300 - h)  # windows inside the saturated stretch
    P, measured = probe.coupling(np.eye(n))
    assert measured[: 150 - h].all() and not measured[inner].any()
    # there, the estimate over every sample (close to G), neither the prior nor a local fit
    assert np.allclose(P[inner], P[225])
    assert np.linalg.norm(P[225] - G) / np.linalg.norm(G) < 0.1
    z, u, d = _closed_loop(lambda k: G, N, n, tau, amp=0.5, seed=2)
    probe.add(z, u, d, tau, np.ones(N, bool))
    P, measured = probe.coupling(np.eye(n))
    assert measured[inner].all()
    assert np.linalg.norm(P[225] - G) / np.linalg.norm(G) < 0.1


def test_the_light_two_link_arm_is_learned_despite_saturated_probes(tmp_path, script):
    """The two-link model with 1/20 of its masses and torque limits and no armature
    (σ(M⁻¹) 112–1243, scripts/holds.py's light_two_link): its first probed trials
    saturate on many steps, and windows that never got measured were probed on every
    trial: it never got past the first split (219 of 350 samples in 300 trials). With
    probing bounded to 3 × probe_trials visits it converges within 20 trials."""

    from itnn_mujoco.controllers.nn import make_controller
    from itnn_mujoco.testbed.environment import make_environment
    from itnn_mujoco.testbed.overrides import apply_overrides
    from itnn_mujoco.testbed.task import load_task
    from itnn_mujoco.training.loop import run_trial
    from itnn_mujoco.training.result import converged_iteration

    holds = script("holds")
    task = apply_overrides(
        load_task("two_link"), [f"robot.model={holds.light_two_link_model(tmp_path)}"]
    )
    env = make_environment(task)
    ctrl = make_controller(env, task.controller)
    recs = [run_trial(env, ctrl)[1] for _ in range(25)]
    assert recs[0].saturated > 0  # the prior's feedback is too stiff for this arm at first
    conv = converged_iteration(recs, task.controller.segments.omega_d)
    assert conv is not None and conv <= 20, conv


def test_floor_in_a_metric_bounds_gbar_below_by_g0_p():
    """Ḡ ≥ g₀ P (Loewner) and, for P = G SPD, the eigenvalues of G Ḡ⁻¹ lie in (0, 1/g₀]."""
    rng = np.random.default_rng(5)
    n, L = 4, 1
    d = (n + 1) * L
    for _ in range(20):
        P = _spd(rng, n, 0.2, 30.0)
        Lc = np.linalg.cholesky(P)
        W = rng.standard_normal((d, n)) * rng.uniform(0, 3)
        F = _spd(rng, d, 0.1, 2.0)
        phi = np.ones(1)
        g0 = rng.uniform(0.5, 1.5)
        mod = modify(W, F, phi, threshold=0.1, c=0.5, floor=g0, metric=Lc)
        Li = np.linalg.inv(Lc)
        assert np.linalg.eigvalsh(Li @ mod.G_bar @ Li.T).min() >= g0 * (1 - 1e-10)
        ev = np.linalg.eigvals(P @ np.linalg.inv(mod.G_bar))
        assert np.all(ev.real > 0) and np.all(ev.real <= 1 / g0 + 1e-9)
        assert mod.absdet >= mod.bound * (1 - 1e-10)
        # the identity metric is the plain floor
        plain = modify(W, F, phi, threshold=0.1, c=0.5, floor=g0)
        same = modify(W, F, phi, threshold=0.1, c=0.5, floor=g0, metric=np.eye(n))
        np.testing.assert_allclose(same.G_bar, plain.G_bar, atol=1e-12)
        np.testing.assert_allclose(same.f_bar, plain.f_bar, atol=1e-12)


@pytest.mark.parametrize(("axis", "trials"), [("time", 1), ("iteration", 2)])
def test_probe_measures_the_two_link_arms_inverse_inertia(axis, trials):
    """Probed trials of the two-link arm in MuJoCo (one on the time axis, two on the
    iteration axis: one difference): P(k) against the true M(q_d(k))⁻¹."""
    from itnn_mujoco.controllers.nn import make_controller
    from itnn_mujoco.testbed.environment import make_environment
    from itnn_mujoco.testbed.overrides import apply_overrides
    from itnn_mujoco.testbed.task import load_task
    from itnn_mujoco.training.loop import run_trial

    sets = ["controller.probe=0.2", f"controller.probe_axis={axis}"]
    sets += [f"controller.probe_trials={trials}"]  # the iteration axis needs two
    task = apply_overrides(load_task("two_link"), sets)
    env = make_environment(task)
    ctrl = make_controller(env, task.controller)
    for _ in range(trials):
        rep, _, _ = run_trial(env, ctrl)
    assert rep.reached == ctrl.problem.N and ctrl.measured.mean() > 0.9
    arm = env.model_access()
    worst = []
    for k in range(30, ctrl.problem.N - 30, 10):
        G = np.linalg.inv(arm.mass_matrix_at(ctrl.problem.x_d[k, : ctrl.problem.n]))
        Li = np.linalg.inv(np.linalg.cholesky(ctrl.P[k]))
        ev = np.linalg.eigvalsh(Li @ G @ Li.T)  # eigenvalues of P⁻¹G: 1 if P = G
        worst.append(max(ev.max(), 1 / ev.min()))
    # the floor at ϑ = 1 stays a contraction while P is within 2× of G in every direction
    assert np.median(worst) < 1.3 and max(worst) < 2.0, (np.median(worst), max(worst))


def test_a_probe_that_could_not_act_is_refused():
    """Nothing silently off: the probe needs the floor and the plant's input limits."""
    import re

    import pytest

    from itnn_mujoco.core.config import ControllerConfig
    from itnn_mujoco.core.controller import IterativeNNController, TrackingProblem
    from itnn_mujoco.errors import ConfigError

    with pytest.raises(ConfigError, match=re.escape("probe = 0.2: expected 0 while floor = 0")):
        ControllerConfig(probe=0.2, floor=0.0)
    problem = TrackingProblem.for_state(np.zeros((11, 2)), 0.01)  # no u_max
    with pytest.raises(ValueError, match="declares none"):
        IterativeNNController(problem, ControllerConfig(probe=0.2))
    IterativeNNController(problem, ControllerConfig(probe=0.0))  # the identity floor needs none


def _contact_plant(G, N, n, tau, amp, trials, *, friction=0.0, learning=0.0, seed=0):
    """Trials of z(k+1) = z(k) + τ (f(k) + c(k) − μ sign(v(k) + z(k)) + G u(k)).

    c(k): contacts made at the same instants every trial (jumps of ~40, against a
    dither effect G d of ~1); μ sign(·): dry friction of the (nearly) same motion.
    Between trials the feedforward learns ``learning`` × what the trial's outcome asks
    (the dither's effect included: the echo an update leaves in the next trial's u).
    """
    rng = np.random.default_rng(seed)
    t = np.arange(N) * tau
    f = np.stack([np.sin(1.3 * t + j) * 3.0 for j in range(n)], axis=1)
    contacts = np.zeros((N, n))
    for s in range(25, N, 60):
        contacts[s : s + 6] = rng.normal(0, 40.0, n)
    v = np.stack([np.cos(0.9 * t + 2 * j) for j in range(n)], axis=1)
    u_ff = np.zeros((N, n))
    out = []
    for it in range(trials):
        d = amp * excitation(seed, it, N, n)
        z = np.zeros((N + 1, n))
        u = np.zeros((N, n))
        for k in range(N):
            u_fb = -np.linalg.solve(5.0 * G, z[k] / tau)
            u[k] = u_ff[k] + u_fb + d[k] + 0.01 * rng.standard_normal(n)
            dry = -friction * np.sign(v[k] + z[k])
            z[k + 1] = z[k] + tau * (f[k] + contacts[k] + dry + G @ u[k])
        out.append((z, u, d))
        a = np.diff(z, axis=0) / tau
        u_ff = u_ff - learning * np.linalg.solve(G, (a + z[:-1] / tau).T).T
    return out


def test_run_floor_keeps_the_step_a_contraction_where_contacts_corrupt_a_window():
    """Contacts make the time-axis windows around them under-read G (by up to ~5× here):
    there I − G P⁻¹, the step of law (25) at the floor Ḡ = P, has spectral radius
    above 1. Lifted to the run-wide estimate (≈ G: contacts are a few percent of the
    samples) every window is ⪰ G/2 and every step a contraction."""
    rng = np.random.default_rng(5)
    n, N, tau = 3, 900, 0.01
    G = _spd(rng, n, 0.5, 2.0)
    (z, u, d) = _contact_plant(G, N, n, tau, 0.5, 1)[0]
    radius = {}
    for c in (0.0, 1.0):
        probe = TimeProbe(N, n, window=10 * n, run_floor=c)
        probe.add(z, u, d, tau, np.ones(N, bool))
        P, measured = probe.coupling(np.eye(n))
        assert measured.mean() > 0.95
        step = np.eye(n) - G @ np.linalg.inv(P)
        radius[c] = np.abs(np.linalg.eigvals(step)).max(axis=1)
    assert (radius[0.0] > 1).sum() >= 3  # the corrupted windows: locally unstable
    assert radius[1.0].max() < 0.5


def _iteration_estimate(G, data, N, n, tau):
    probe = IterationProbe(N, n, window=10 * n)
    for z, u, d in data:
        probe.add(z, u, d, tau, np.ones(N, bool))
    P, measured = probe.coupling(np.eye(n))
    return P, measured


def test_iteration_probe_cancels_what_repeats_at_an_instant():
    """Contacts at the same instants and a feedforward that learned between the two trials
    (with the first trial's dither in it) leave the iteration-axis estimate exact up to
    the torque noise."""
    rng = np.random.default_rng(3)
    n, N, tau = 3, 600, 0.01
    G = _spd(rng, n, 0.5, 4.0)
    data = _contact_plant(G, N, n, tau, 0.5, 2, learning=0.5)
    P, measured = _iteration_estimate(G, data, N, n, tau)
    assert measured.all()
    err = np.linalg.norm(P - G, axis=(1, 2)) / np.linalg.norm(G)
    assert np.median(err) < 0.01 and err.max() < 0.05, (np.median(err), err.max())


def test_iteration_probe_under_dry_friction():
    """Dry friction whose sign flips between trials where the motion's velocity crosses
    zero: heavy-tailed residuals, weighted down; the estimate stays within a few %."""
    rng = np.random.default_rng(3)
    n, N, tau = 3, 600, 0.01
    G = _spd(rng, n, 0.5, 4.0)
    data = _contact_plant(G, N, n, tau, 0.5, 2, friction=4.0)
    P, _ = _iteration_estimate(G, data, N, n, tau)
    err = np.linalg.norm(P - G, axis=(1, 2)) / np.linalg.norm(G)
    assert np.median(err) < 0.03, np.median(err)


def test_iteration_probe_needs_two_trials_and_skips_saturated_pairs():
    rng = np.random.default_rng(3)
    n, N, tau = 2, 300, 0.01
    G = _spd(rng, n, 0.5, 4.0)
    (z0, u0, d0), (z1, u1, d1) = _contact_plant(G, N, n, tau, 0.5, 2)
    probe = IterationProbe(N, n, window=10 * n)
    prior = np.eye(n) * 7.0
    probe.add(z0, u0, d0, tau, np.ones(N, bool))
    P, measured = probe.coupling(prior)
    assert not measured.any() and np.allclose(P, prior)  # one trial: no difference yet
    keep = np.ones(N, bool)
    keep[: N // 2] = False  # the first half saturated in the second trial
    probe.add(z1, u1, d1, tau, keep)
    assert not probe.S_DD[: N // 2].any() and probe.S_DD[N // 2 :].any()


def test_probe_state_continues_bit_for_bit():
    """A controller rebuilt from state_dict() after two probed trials runs the third
    exactly as the original (the iteration probe's last-trial arrays included)."""
    from itnn_mujoco.controllers.nn import make_controller
    from itnn_mujoco.testbed.environment import make_environment
    from itnn_mujoco.testbed.overrides import apply_overrides
    from itnn_mujoco.testbed.task import load_task
    from itnn_mujoco.training.loop import run_trial

    for axis in ("iteration", "time"):
        sets = [
            "controller.probe=0.2",
            f"controller.probe_axis={axis}",
            "controller.probe_trials=3",
        ]
        task = apply_overrides(load_task("two_link"), sets)
        env = make_environment(task)
        a = make_controller(env, task.controller)
        for _ in range(2):
            run_trial(env, a)
        state = {k: np.array(v, copy=True) for k, v in a.state_dict().items()}
        b = make_controller(env, task.controller)
        b.load_state_dict(state)
        ra, _, _ = run_trial(env, a)
        rb, _, _ = run_trial(env, b)
        assert np.array_equal(ra.u, rb.u) and np.array_equal(a.P, b.P), axis


def test_a_checkpoint_without_applied_counts_every_visit_as_applied():
    """State saved before ``applied`` existed: it loads with applied = visits (what the
    old code counted), so a resumed run measures its windows as it did."""
    n, N, tau = 2, 200, 0.01
    G = np.diag([1.0, 2.0])
    z, u, d = _closed_loop(lambda k: G, N, n, tau, amp=0.5)
    keep = np.ones(N, bool)
    keep[50:80] = False
    a = TimeProbe(N, n, window=10 * n)
    a.add(z, u, d, tau, keep)
    old = {k: v for k, v in a.state().items() if k != "probe_applied"}
    b = TimeProbe(N, n, window=10 * n)
    b.load(old)
    np.testing.assert_array_equal(b.applied, a.visits)
    assert not np.array_equal(a.applied, a.visits)  # the new count differs there


def test_probe_axis_is_validated():
    import pytest

    from itnn_mujoco.core.config import ControllerConfig
    from itnn_mujoco.errors import ConfigError

    with pytest.raises(ConfigError, match="probe_axis"):
        ControllerConfig.from_mapping({"probe_axis": "space"})
    with pytest.raises(ConfigError, match="probe_trials = 1"):
        ControllerConfig(probe=0.2, probe_axis="iteration", probe_trials=1)


def _diagonal_plant_probe(G, clamp, seed, N=900, trials=3):
    n, tau = G.shape[0], 0.01
    probe = TimeProbe(N, n, window=10 * n, clamp=clamp)
    for i in range(trials):
        z, u, d = _closed_loop(lambda k: G, N, n, tau, amp=0.5, seed=seed + 17 * i)
        probe.add(z, u, d, tau, np.ones(N, bool))
    return probe


def test_confidence_clamp_keeps_each_joint_of_a_wide_inertia_spread():
    """A plant with diagonal G spanning 2000× (a heavy base, a light wrist, as a rotor-free arm
    has) measured in a metric where all joints look alike (the prior I): the relative clamp lifts
    the heavy joint's coupling to ≥ 0.05 × the wrist's, 100× its true value; clamped by its own
    measurement's confidence (``confidence``, and ``resolved``, which falls back to the relative
    level only where unresolved), every joint's estimate stays within 20 % of G_ii."""
    G = np.diag([1.0, 30.0, 2000.0])
    ratios, Ps = {}, {}
    for clamp in ("relative", "confidence", "resolved"):
        probe = _diagonal_plant_probe(G, clamp, seed=5)
        P, measured = probe.coupling(np.eye(3))
        assert measured[40:-40].all()
        Ps[clamp] = P[40:-40]
        ratios[clamp] = np.median(np.diagonal(P[40:-40], axis1=1, axis2=2) / np.diag(G), axis=0)
    assert ratios["relative"][0] == pytest.approx(0.05 * 2000.0, rel=0.2)  # the old clamp's 100×
    for clamp in ("confidence", "resolved"):
        assert np.all(np.abs(ratios[clamp] - 1.0) < 0.2), (clamp, ratios[clamp])
    # 'resolved' lifts no direction further than the relative clamp: P_rel − P_res ⪰ 0
    gap = np.linalg.eigvalsh(Ps["relative"] - Ps["resolved"])
    assert gap.min() > -1e-9 * np.abs(Ps["relative"]).max()


def test_the_standard_error_is_the_estimates_spread():
    """eigen_standard_errors against repetition: over independent runs of the same plant the
    spread of each eigenvalue of the run-wide estimate matches the standard error the formula
    gives from one run's sums (the least-squares covariance Σ_ε ⊗ B⁻¹), within sampling error."""
    G = np.diag([0.5, 40.0])
    n, tau, N = 2, 0.01, 400
    lam, se = [], []
    for seed in range(40):
        probe = TimeProbe(N, n, window=10 * n, clamp="confidence")
        z, u, d = _closed_loop(lambda k: G, N, n, tau, amp=0.5, seed=seed)
        probe.add(z, u, d, tau, np.ones(N, bool))
        A, B = probe.S_aD.sum(0)[None], probe.S_DD.sum(0)[None]
        C, m = probe.S_aa.sum(0)[None], probe.S_m.sum(0)[None]
        theta = np.swapaxes(np.linalg.solve(np.swapaxes(B, 1, 2), np.swapaxes(A, 1, 2)), 1, 2)
        Gs = theta[0, :, :n]
        w, V = np.linalg.eigh(0.5 * (Gs + Gs.T))
        lam.append(w)
        se.append(eigen_standard_errors(A, B, C, m, theta, V[None], np.ones(n))[0])
    spread, predicted = np.std(lam, axis=0, ddof=1), np.mean(se, axis=0)
    # 40 runs: the sample std's relative error is ≈ 1/√78 ≈ 11 %; allow 3×
    assert np.all(np.abs(spread / predicted - 1.0) < 0.35), (spread, predicted)


def test_confidence_clamp_needs_the_time_axis():
    for clamp in ("confidence", "resolved"):
        with pytest.raises(ValueError, match="time axis"):
            IterationProbe(10, 2, window=4, clamp=clamp)
    with pytest.raises(ValueError, match="clamp"):
        TimeProbe(10, 2, window=4, clamp="loose")
