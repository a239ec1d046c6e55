"""Why a trial bursts: the first burst after convergence, taken apart.

Trains a suite cell (or a task) and finds the first burst after convergence
(a full trial whose RMS exceeds 3x the lowest of the 10 before it,
``itnn_mujoco.training.figures.bursts``). It compares that trial with the one
before it, step by step:

* the first instant k* where the two trials' outputs z = q̇ + Λq part by more
  than ``--part`` (rad/s), the largest difference of the applied torques before
  k*, the waypoint phase and the plant's contact count at k*, and where the box
  sits in the hand (state the controller does not measure) and since when it
  sits differently: a jump of the state after torques that agree to a small
  fraction of a N·m is the plant's, not the controller's;
* the plant's own sensitivity there: the trial before the burst run again
  frozen (no learning), once as it was and ``--probes`` times with a white
  torque disturbance of ``--noise`` × the limits, and how far z(k*) moves;
* how the trials after the burst ran at k* (whether z(k*) returned to the
  trial before it: a one-off kick, or the plant stayed in the other mode).

``--hold FROM:TO@TRIAL`` is an experiment: the updates of some instants undone
from a trial on, to see whether their learning triggers the bursts.
docs/algorithm.md §9 uses it on the bursting Jaco variant of the suite:

    python scripts/burst.py --cell jaco_variants-v5-tuned-s0 --iterations 56
"""

from __future__ import annotations

import argparse
import copy
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from itnn_mujoco.controllers.nn import make_controller
from itnn_mujoco.errors import ItnnError
from itnn_mujoco.studies.sweep import instant_span, learning_setup
from itnn_mujoco.testbed.environment import make_environment
from itnn_mujoco.training.figures import bursts, converged_iteration, late_error
from itnn_mujoco.training.loop import run_trial


def _phase(env, k: int) -> str:
    for seg in env.trajectory.segments:
        if seg.start <= k < seg.end:
            part = "move" if k < seg.arrive else "hold"
            return f"{seg.name} ({part}, samples {seg.start}–{seg.end})"
    return "after the last waypoint"


def _trial(env, ctrl, *, learn=True, disturbance=None):
    """One trial and its per-step contact counts."""
    ncon = np.zeros(env.trajectory.t.shape[0], dtype=int)

    def sensor(k, x):
        ncon[k] = env.data.ncon
        return x

    rep, rec, cap = run_trial(
        env, ctrl, learn=learn, sensor=sensor, disturbance=disturbance, capture=True
    )
    held = None if cap.box is None else cap.box - cap.tool  # the box relative to the hand
    return rep, rec, (ncon, held)


def _hold(ctrl, text: str) -> None:
    """Undo the updates of instants FROM…TO−1 from trial TRIAL on (``--hold``)."""
    lo, hi, start = instant_span(text, "--hold", "150:200@5")
    update = ctrl._update  # the networks' batched update (after the trial ends)

    def held(x, u, *rest):
        W, F = ctrl.networks.W[lo:hi].copy(), ctrl.networks.F[lo:hi].copy()
        res = update(x, u, *rest)
        if ctrl.iteration >= start:
            ctrl.networks.W[lo:hi], ctrl.networks.F[lo:hi] = W, F
        return res

    ctrl._update = held


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cell", help="a cell of the sweep spec, e.g. jaco_variants-v5-tuned-s0")
    ap.add_argument("--spec", default="suite", help="sweep spec of --cell: a file or shipped name")
    ap.add_argument("--task", default="jaco_pick_place", help="without --cell: a task")
    ap.add_argument("--iterations", type=int, default=60)
    ap.add_argument("--set", action="append", default=[], help="override a task setting")
    ap.add_argument("--part", type=float, default=0.01, help="rad/s: z differs by more")
    ap.add_argument("--noise", type=float, default=1e-3, help="× the torque limits")
    ap.add_argument("--probes", type=int, default=5)
    ap.add_argument("--held", type=float, default=2e-4, help="m: the box in the hand moved")
    ap.add_argument("--near", type=int, default=20, help="samples before k* compared")
    ap.add_argument("--after", type=int, default=8, help="trials run after the first burst")
    ap.add_argument(
        "--hold",
        metavar="FROM:TO@TRIAL",
        help="an experiment: from trial TRIAL on, undo every update of instants FROM…TO−1 "
        "(their networks stay as they were), e.g. 150:200@5",
    )
    args = ap.parse_args(argv)
    try:
        task, cfg = learning_setup(
            task=args.task, cell=args.cell, spec=args.spec, overrides=args.set
        )
    except ItnnError as exc:
        raise SystemExit(f"burst.py: {exc}") from None
    env = make_environment(task)
    ctrl = make_controller(env, cfg)
    if args.hold:
        _hold(ctrl, args.hold)
    C = ctrl.problem.C
    recs, zs, us, ncons, boxes, ups, snaps = [], [], [], [], [], [], []
    offs = []  # per trial, the samples kept out of the update as one-offs (one_off_ratio)
    first, stop, conv = None, args.iterations, None
    for i in range(args.iterations + args.after):
        if i >= stop:
            break
        if first is None:
            snaps.append(copy.deepcopy(ctrl))
        rep, rec, (ncon, box) = _trial(env, ctrl)
        recs.append(rec)
        zs.append(rep.x @ C.T)
        us.append(rep.u.copy())
        ncons.append(ncon)
        boxes.append(box)
        ups.append(rep.updated.copy())
        offs.append(np.flatnonzero(rep.one_off))
        if first is None:
            snaps = snaps[-2:]  # the trial before the burst is the one run again
            conv = converged_iteration(recs, cfg.segments.omega_d)
            after = [j for j in bursts(recs) if conv is not None and j > conv]
            if after:
                first, stop = after[0], i + 1 + args.after
    late = late_error(recs).median
    print(
        f"converged at {conv}; late RMS (median of the last 15 full trials of the "
        f"{len(recs)} run) " + ("—" if late is None else f"{late:.3g} rad")
    )
    if first is None:
        print(f"no burst after convergence in {len(recs)} trials")
        return 0
    b = first
    r0, r1 = recs[b - 1], recs[b]
    print(
        f"first burst: trial {b}, RMS {r1.rms_joint_error:.3g} rad (trial {b - 1}: "
        f"{r0.rms_joint_error:.3g}), max {r1.max_joint_error:.3g} rad, {r1.saturated} clipped"
    )
    K = min(len(zs[b]), len(zs[b - 1]))
    dz = np.abs(zs[b][:K] - zs[b - 1][:K]).max(axis=1)
    part = np.flatnonzero(dz > args.part)
    if part.size == 0:
        print(f"the two trials' z never part by more than {args.part} rad/s")
        return 0
    ks = int(part[0])
    if ks == 0:
        print("the two trials' z differ at k = 0 already (the reset is not identical)")
        return 0
    du = np.abs(us[b][:ks] - us[b - 1][:ks]).max(axis=1)
    near = slice(max(0, ks - args.near), ks)
    print(
        f"k* = {ks} (t = {ks * env.tau:.2f} s), {_phase(env, ks)}: |Δz(k*)| = {dz[ks]:.3g} rad/s "
        f"(k*−1: {dz[ks - 1]:.2g}); applied torques differ by ≤ {du[near].max():.3g} N·m over "
        f"the {args.near} samples before k* (≤ {du.max():.3g} N·m at k = {int(du.argmax())})"
    )
    print(
        f"contacts at k*−1, k*: {ncons[b - 1][ks - 1]}, {ncons[b - 1][ks]} (trial {b - 1}); "
        f"{ncons[b][ks - 1]}, {ncons[b][ks]} (trial {b})"
    )
    if boxes[b] is not None:
        # the box's place in the hand is state the controller does not see (x is the arm's)
        dh = np.linalg.norm(boxes[b][:ks] - boxes[b - 1][:ks], axis=1)
        moved = np.flatnonzero(dh > args.held)
        where = (
            f"first by > {args.held * 1e3:g} mm at k = {moved[0]}, {_phase(env, int(moved[0]))}"
            if moved.size
            else f"never by > {args.held * 1e3:g} mm before k*"
        )
        print(
            f"the box in the hand (box − tool site) at k*−1 differs by {dh[ks - 1] * 1e3:.3g} mm "
            f"between the two trials ({where})"
        )
        if moved.size:
            k0 = int(moved[0])
            last = [u for u in ups[max(0, b - 10) : b] if len(u) > k0]
            n_up = sum(bool(u[max(0, k0 - 5) : k0 + 6].any()) for u in last)
            print(
                f"the update moved the weights of instants {max(0, k0 - 5)}–{k0 + 5} after "
                f"{n_up} of the {len(last)} trials before the burst"
                + (" (undone there by --hold)" if args.hold else "")
            )
    if cfg.one_off_ratio > 0:
        kept_out = [
            f"trial {j}: k = {', '.join(map(str, offs[j]))}"
            for j in range(conv, b + 1)
            if offs[j].size
        ]
        print(
            "samples kept out of the update as one-offs, from the converged trial to the "
            "burst: " + ("; ".join(kept_out) or "none")
        )
    # the plant's sensitivity at k*: trial b−1 frozen, with and without a tiny disturbance
    rng = np.random.default_rng(0)
    lim = env.torque_limits
    ref, _, _ = _trial(env, copy.deepcopy(snaps[0]), learn=False)
    zref = ref.x @ C.T
    moved = []
    for _ in range(args.probes):
        noise = rng.standard_normal((K, len(lim))) * args.noise * lim
        rep, _, _ = _trial(env, copy.deepcopy(snaps[0]), learn=False, disturbance=noise.__getitem__)
        z = rep.x @ C.T
        m = min(len(z), len(zref))
        d = np.abs(z[:m] - zref[:m]).max(axis=1)
        moved.append((d[ks - 1] if ks - 1 < m else np.nan, d[ks] if ks < m else np.nan))
    moved = np.array(moved)
    print(
        f"trial {b - 1} frozen, {args.probes}× with white torque noise of {args.noise:g}× the "
        f"limits: |Δz| at k*−1 ≤ {np.nanmax(moved[:, 0]):.3g}, at k* median "
        f"{np.nanmedian(moved[:, 1]):.3g}, max {np.nanmax(moved[:, 1]):.3g} rad/s"
    )
    # after the burst: did z(k*) come back?
    for i in range(b, len(recs)):
        if len(zs[i]) > ks:
            back = np.abs(zs[i][ks] - zs[b - 1][ks]).max()
            print(
                f"  trial {i}: RMS {recs[i].rms_joint_error:.3g}, "
                f"|z(k*) − z_{b - 1}(k*)| {back:.3g}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
