"""The controller learns a nonlinear plant from zero weights (paper scheme and departures)."""

import dataclasses

import numpy as np
import pytest

from itnn_mujoco.core.config import BasisConfig, ControllerConfig, SegmentConfig
from itnn_mujoco.core.controller import IterativeNNController
from itnn_mujoco.testbed.synthetic import SyntheticPlant
from itnn_mujoco.training import loop


def run_trial(plant, ctrl, **kw):
    """The trial loop's controller report (the figures are tested elsewhere)."""
    return loop.run_trial(plant, ctrl, **kw)[0]


SEG = SegmentConfig(omega=0.2, omega_d=0.01)


def train(plant, cfg, trials):
    ctrl = IterativeNNController(plant.problem(), cfg)
    reports = [run_trial(plant, ctrl) for _ in range(trials)]
    return ctrl, reports


@pytest.mark.parametrize("n", [2, 3])
def test_paper_scheme_learns_from_zero_weights(n):
    plant = SyntheticPlant(n=n, N=200)
    cfg = ControllerConfig.paper(gamma=4.0, c=0.5, threshold=0.2, segments=SEG)
    _ctrl, reports = train(plant, cfg, 120)
    full = [r for r in reports if r.reached == plant.N and not r.stopped]
    assert full, "never reached the full horizon"
    converged = [r.iteration for r in reports if any(e.kind == "converged" for e in r.events)]
    assert converged and converged[0] < 100
    # from the first convergence on, every trial tracks the whole trajectory
    later = reports[converged[0] :]
    assert all(r.reached == plant.N for r in later)
    # the error over the whole trajectory decays to a small bound (eq. 31: a bound
    # set by the modelling error of the constant basis, not zero). The paper scheme
    # bursts (docs/algorithm.md §9): a late trial may leave Ω_D briefly, by how much
    # depends on the null-space bases LAPACK returns; it stays well inside Ω, and the
    # last trials are back within Ω_D
    tail = np.array([r.max_error for r in reports[-20:]])
    assert tail.max() < 0.25 * SEG.omega
    assert tail[-5:].max() < SEG.omega_d
    assert np.median(tail) < 0.2 * SEG.omega_d
    first_full = next(r for r in reports[1:] if r.reached == plant.N)
    assert np.median(tail) < 0.05 * max(r.max_error for r in reports[1 : first_full.iteration + 1])


def test_trial_zero_runs_with_zero_knowledge():
    """Ḡ = cγ I from zero weights: the very first trial tracks (stiff feedback)."""
    plant = SyntheticPlant(n=2, N=200)
    cfg = ControllerConfig.paper(gamma=4.0, c=0.5, threshold=0.2, segments=SEG)
    ctrl = IterativeNNController(plant.problem(), cfg)
    r = run_trial(plant, ctrl)
    assert r.reached == plant.N
    assert (r.p == 0).all()  # every step used the modification
    assert r.max_error < SEG.omega


def test_departures_converge_faster_than_paper():
    plant = SyntheticPlant(n=2, N=200)
    base = dict(gamma=4.0, c=0.5, threshold=0.2, segments=SEG)

    def first_converged(cfg):
        _, reports = train(plant, cfg, 80)
        return next(r.iteration for r in reports if any(e.kind == "converged" for e in r.events))

    paper = first_converged(ControllerConfig.paper(**base))
    tuned = first_converged(ControllerConfig(probe=0.0, init="neighbour", window=2, **base))
    assert tuned < paper / 2


def test_segmentation_on_the_plant():
    """The horizon shrinks at the first exit from Ω, the data before it is used,
    and training extends once Ω_D is met."""
    plant = SyntheticPlant(n=2, N=200)
    cfg = ControllerConfig.paper(gamma=4.0, c=0.5, threshold=0.2, segments=SEG)
    _ctrl, reports = train(plant, cfg, 30)
    split = next(r for r in reports if r.stopped)
    k_star = split.reached
    assert split.error[k_star] > SEG.omega and split.error[:k_star].max() <= SEG.omega
    assert [e.kind for e in split.events] == ["split"]
    # the samples before the exit trained their instants
    assert split.updated.shape == (k_star,) and split.updated.all()
    nxt = reports[split.iteration + 1]
    assert nxt.horizon == k_star
    ext = next(r for r in reports[split.iteration :] if any(e.kind == "extend" for e in r.events))
    assert ext.max_error <= SEG.omega_d and ext.reached == ext.horizon
    assert reports[ext.iteration + 1].horizon == plant.N  # extended to the end


def test_state_dict_round_trip_continues_identically():
    plant = SyntheticPlant(n=2, N=100)
    cfg = ControllerConfig(
        probe=0.0, gamma=4.0, threshold=0.2, init="neighbour", window=1, segments=SEG
    )
    a = IterativeNNController(plant.problem(), cfg)
    for _ in range(6):
        run_trial(plant, a)
    b = IterativeNNController(plant.problem(), cfg)
    b.load_state_dict({k: np.copy(v) for k, v in a.state_dict().items()})
    for _ in range(4):
        ra, rb = run_trial(plant, a), run_trial(plant, b)
        np.testing.assert_array_equal(ra.x, rb.x)
    np.testing.assert_array_equal(a.networks.W, b.networks.W)
    np.testing.assert_array_equal(a.networks.F, b.networks.F)


def test_frozen_trial_does_not_learn():
    plant = SyntheticPlant(n=2, N=50)
    ctrl = IterativeNNController(
        plant.problem(), ControllerConfig(probe=0.0, gamma=4.0, segments=SEG)
    )
    run_trial(plant, ctrl)
    W = ctrl.networks.W.copy()
    r = run_trial(plant, ctrl, learn=False)
    np.testing.assert_array_equal(W, ctrl.networks.W)
    assert r.events == [] and ctrl.iteration == 1


@pytest.mark.parametrize("kind", ["constant", "taylor", "rbf", "high_order", "fuzzy"])
def test_every_basis_runs_and_learns(kind):
    plant = SyntheticPlant(n=2, N=100)
    cfg = ControllerConfig(
        probe=0.0,
        gamma=4.0,
        c=0.5,
        threshold=0.2,
        init="neighbour",
        window=1,
        basis=BasisConfig(kind=kind, scale=(0.1,), degree=2),
        segments=SEG,
    )
    _, reports = train(plant, cfg, 40)
    assert reports[-1].reached == plant.N
    assert reports[-1].max_error < SEG.omega_d


def test_error_memory_after_a_split_is_zero_past_the_exit():
    """e(k, i) for the next trial's K term: samples a stopped trial did not reach count as 0."""
    plant = SyntheticPlant(n=2, N=200)
    cfg = ControllerConfig.paper(gamma=4.0, c=0.5, threshold=0.2, gain=(20.0,), segments=SEG)
    ctrl = IterativeNNController(plant.problem(), cfg)
    for _ in range(30):
        r = run_trial(plant, ctrl)
        if r.stopped:
            break
    assert r.stopped
    k_star = r.reached
    np.testing.assert_array_equal(ctrl.e_prev[k_star + 1 :], 0.0)
    np.testing.assert_allclose(
        ctrl.e_prev[1 : k_star + 1], plant.desired()[1 : k_star + 1] - r.x[1 : k_star + 1]
    )
    assert np.abs(ctrl.e_prev[1 : k_star + 1]).max() > 0


def test_state_dict_of_another_scheme_is_refused():
    plant = SyntheticPlant(n=2, N=50)
    tuned = IterativeNNController(
        plant.problem(), ControllerConfig(probe=0.0, gamma=4.0, segments=SEG)
    )
    tuned.z_offset[5] = 1e-3
    paper = IterativeNNController(plant.problem(), ControllerConfig.paper(gamma=4.0, segments=SEG))
    with pytest.raises(ValueError, match="position_learning"):
        paper.load_state_dict(tuned.state_dict())
    state = tuned.state_dict()
    state["W"] = state["W"][:10]
    W0 = tuned.networks.W.copy()
    with pytest.raises(ValueError, match="W: shape"):
        tuned.load_state_dict(state)
    np.testing.assert_array_equal(tuned.networks.W, W0)


def test_error_weighting_is_plain_least_squares_within_omega_d():
    """Samples within Ω_D all weigh 1: once a run tracks within Ω_D, a trial updates Ŵ and F
    exactly as plain least squares does (ρ = 1, nothing forgotten)."""
    plant = SyntheticPlant(n=2, N=200)
    cfg = ControllerConfig(
        probe=0.0, gamma=4.0, c=0.5, threshold=0.2, segments=SEG, error_weighting=True
    )
    ctrl, reports = train(plant, cfg, 8)
    assert all(r.max_error < SEG.omega_d for r in reports[-2:])
    plain = IterativeNNController(plant.problem(), dataclasses.replace(cfg, error_weighting=False))
    plain.load_state_dict(ctrl.state_dict())
    run_trial(plant, ctrl)
    run_trial(plant, plain)
    assert np.array_equal(ctrl.networks.W, plain.networks.W)
    assert np.array_equal(ctrl.networks.F, plain.networks.F)


def test_error_weighting_forgets_by_the_error_ratio():
    """A trial that ran r× closer to x_d (outside Ω_D) divides F by r² before its samples
    enter (capped at tr F(k, 0)): the information of the farther trial is discounted."""
    plant = SyntheticPlant(n=2, N=200)
    cfg = ControllerConfig(
        probe=0.0, gamma=4.0, c=0.5, threshold=0.2, segments=SEG, window=0, error_weighting=False
    )
    weighted = IterativeNNController(
        plant.problem(), dataclasses.replace(cfg, error_weighting=True)
    )
    plain = IterativeNNController(plant.problem(), cfg)
    r0 = run_trial(plant, weighted)
    run_trial(plant, plain)  # identical first trials: nothing to forget yet
    assert np.array_equal(weighted.networks.F, plain.networks.F)
    F_before = weighted.networks.F.copy()
    r1 = run_trial(plant, weighted)
    run_trial(plant, plain)
    od = SEG.omega_d
    lvl = [np.maximum(np.maximum(r.error[:-1], r.error[1:]), od) for r in (r0, r1)]
    rho = np.minimum(1.0, (lvl[1] / lvl[0]) ** 2)
    k = int(np.argmin(rho))
    assert rho[k] < 0.5  # the second trial ran well over √2× closer there
    # trace of F after the update: the weighted run started it from F/ρ (capped), the plain
    # one from F: more information left to gain in the weighted one
    d, gamma = weighted.networks.d, weighted.networks.gamma  # κγ
    start = min(np.trace(F_before[k]) / rho[k], d * gamma)
    assert np.trace(weighted.networks.F[k]) > np.trace(plain.networks.F[k])
    assert np.trace(weighted.networks.F[k]) <= start + 1e-9


def test_prior_scale_widens_the_prior_but_not_the_trial_zero_coupling():
    """κ multiplies F(k, 0) only: trial 0 (zero weights, Ḡ = the floor) runs identically,
    and the first update fits the trial's own samples closer (RLS: the residual left is
    E/(1 + ȲᵀFȲ), smaller for the wider prior)."""
    plant = SyntheticPlant(n=2, N=200)
    base = ControllerConfig(
        probe=0.0, gamma=1.0, c=0.5, threshold=0.2, segments=SEG, window=0, prior_scale=1.0
    )
    one = IterativeNNController(plant.problem(), base)
    wide = IterativeNNController(plant.problem(), dataclasses.replace(base, prior_scale=100.0))
    np.testing.assert_array_equal(wide.networks.F, 100.0 * one.networks.F)
    r1, r100 = run_trial(plant, one), run_trial(plant, wide)
    np.testing.assert_array_equal(r1.u, r100.u)  # the same trial 0
    prob = plant.problem()
    K = r1.reached
    a = np.diff(r1.x @ prob.C.T, axis=0) / prob.tau  # (K, n)
    residual = []
    for ctrl in (one, wide):
        W = ctrl.networks.W[:K]  # constant basis: Y = [1, u]
        Y = np.concatenate([np.ones((K, 1)), r1.u], axis=1)
        residual.append(np.median(np.linalg.norm(np.einsum("kdn,kd->kn", W, Y) - a, axis=1)))
    assert residual[1] < 0.1 * residual[0], residual


def test_probing_an_instant_stops_after_3x_probe_trials_visits_if_it_never_acts():
    """Where the plant never applies the requested torque (a joint held at its limit),
    the probe's excitation measures nothing and the instant's window is never
    measured. It is probed on its first probe_trials visits like every instant, then
    on at most 3 × probe_trials in all: an unmeasurable instant is not kicked on
    every trial (the light two-link's failure before the bound)."""
    from itnn_mujoco.core.controller import MAX_PROBE_VISITS

    plant = SyntheticPlant(n=2, N=150)
    prob = dataclasses.replace(plant.problem(), u_max=np.full(2, 20.0))
    cfg = ControllerConfig(
        probe=0.2, probe_trials=2, segments=SegmentConfig(omega=0.5, omega_d=0.05)
    )
    ctrl = IterativeNNController(prob, cfg, kernel=False)
    held = np.zeros(plant.N, bool)
    held[60:110] = True  # here the plant applies half of what was asked
    probed = np.zeros(plant.N, int)
    for _ in range(12):
        h = ctrl.start_trial()
        x = plant.initial_state()
        for k in range(h):
            u = ctrl.act(k, x)
            probed[k] += bool(np.any(ctrl.dither[k] != 0))
            applied = 0.5 * u if held[k] else u
            x = plant.step_state(k, applied)
            if ctrl.observe(k, applied, x):
                break
        ctrl.end_trial()
    inner = slice(60 + 10 * 2 + 1, 110 - 10 * 2 - 1)  # windows holding only held samples
    assert (probed[inner] == MAX_PROBE_VISITS * cfg.probe_trials).all()
    assert not ctrl.measured[inner].any()
    assert (probed[:40] == cfg.probe_trials).all()  # measured after its first visits
    with pytest.raises(ValueError):
        ctrl.dither[0, 0] = 1.0  # a read-only view


def test_reported_e2_is_the_prediction_error_part_of_w2():
    """From zero weights with F = γI, eq. (9) splits as w² = ‖Δz̄/τ‖² + γ²‖Ȳ‖².

    ‖Ȳ‖ = ‖Y‖/(1 + ‖Y‖) = 1 − 1/s, so the uncertainty part w² − E² fixes s, and
    E² must then be ‖Δz(k+1)‖² / (s τ)² with Δz from the trial's own states.
    """
    plant = SyntheticPlant(n=2, N=50)
    gamma = 4.0
    cfg = ControllerConfig.paper(gamma=gamma, c=0.5, threshold=0.2, segments=SEG)
    ctrl = IterativeNNController(plant.problem(), cfg)
    r = run_trial(plant, ctrl)
    prob = ctrl.problem
    dz = np.diff(r.x @ prob.C.T, axis=0)  # (K, n)
    ybar = np.sqrt(r.w2 - r.e2) / gamma  # ‖Ȳ‖ in [0, 1)
    assert ((ybar > 0) & (ybar < 1)).all()
    s = 1.0 / (1.0 - ybar)
    np.testing.assert_allclose(r.e2, (dz**2).sum(1) / (s * prob.tau) ** 2, rtol=1e-9)
    frozen = run_trial(plant, ctrl, learn=False)
    assert not frozen.e2.any()
