"""Why a trial asks for more torque than the limits: the worst step, taken apart.

Trains ``--iterations`` trials of a task from zero weights, then runs one more
and finds the step whose request is the largest multiple of a limit. At that
step it prints, from the networks the trial ran with: the request and the
torque the last trial applied there, the eigenvalues of the probe's P(k), of
the symmetric parts of Ĝ and Ḡ (what law (25) inverts; compare with M⁻¹ from
``scripts/g_vs_minv.py``), and the network's prediction of the last trial's
sample before and after the modification. It also lists every clipped step
of that trial (instant, joint, request / limit). ``--cell`` takes a cell of a
sweep spec instead of a task (a suite variant).

``--per-joint`` prints, instead of the list, each joint's clipped steps and how
many of them follow a request beyond the opposite limit (the Panda's trial 0:
``python scripts/clipped_step.py --task panda_pick_place --iterations 0
--per-joint``, docs/algorithm.md §9, "Trial 0 on a light arm").

``--contacts`` lists, for every clipped step, the contacts (body pairs) that an
earlier trial had near that instant (within the learning window and 3 samples)
and the examined trial has not there, with that trial's error: a contact the
networks saw once and cannot represent. ``--drop FROM:TO@TRIAL`` is an
experiment: trial TRIAL's samples FROM…TO−1 never enter any instant's update,
to see whether they are what the clipped request comes from.
docs/algorithm.md §9 uses it on the shipped Jaco's first unprobed trial and on
the suite's converged trials:

    python scripts/clipped_step.py --iterations 2
    python scripts/clipped_step.py --cell jaco_variants-v1-tuned-s0 --iterations 2 --contacts
    python scripts/clipped_step.py --cell jaco_variants-v1-tuned-s0 --iterations 2 --drop 83:90@0
"""

from __future__ import annotations

import argparse
import copy
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np

from itnn_mujoco.controllers.nn import make_controller
from itnn_mujoco.core.network import coupling, drift
from itnn_mujoco.core.retraction import describe
from itnn_mujoco.errors import ItnnError
from itnn_mujoco.studies.sweep import instant_span, learning_setup
from itnn_mujoco.testbed.environment import make_environment
from itnn_mujoco.training.loop import run_trial


def _trial(env, ctrl):
    """One trial and, per sample k, the set of body pairs in contact."""
    pairs: dict[int, set[tuple[str, str]]] = {}
    model = env.model

    def body(geom: int) -> str:
        return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, model.geom_bodyid[geom]) or "?"

    def sensor(k, x):
        touching = env.data.contact[: env.data.ncon]
        pairs[k] = {tuple(sorted((body(c.geom1), body(c.geom2)))) for c in touching}
        return x

    rep, rec, _ = run_trial(env, ctrl, sensor=sensor)
    return rep, rec, pairs


def _retracted(report) -> None:
    """The instants whose estimate the trial's end replaced (controller.retraction)."""
    if report.retracted is not None and report.retracted.any():
        print(f"  {describe(np.flatnonzero(report.retracted))}")


def _drop(ctrl, text: str) -> None:
    """Keep trial TRIAL's samples FROM…TO−1 out of every update (``--drop``): the
    controller's own mask of samples that enter no update (as one-offs do)."""
    lo, hi, when = instant_span(text, "--drop", "83:90@0")
    update = ctrl._update  # the networks' batched update (after the trial ends)

    def without(x, u, rejected=None):
        if ctrl.iteration == when:
            rejected = np.zeros(u.shape[0], bool) if rejected is None else rejected.copy()
            rejected[lo:hi] = True
        return update(x, u, rejected)

    ctrl._update = without


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="jaco_pick_place", help="task file or shipped name")
    ap.add_argument("--cell", help="instead of --task: a cell of --spec, e.g. jaco-tuned-s0")
    ap.add_argument("--spec", default="suite", help="sweep spec of --cell: a file or shipped name")
    ap.add_argument("--iterations", type=int, default=2, help="trials before the one examined")
    ap.add_argument("--set", action="append", default=[], help="override a task setting")
    ap.add_argument(
        "--contacts",
        action="store_true",
        help="list the contacts earlier trials had near each clipped step",
    )
    ap.add_argument(
        "--drop",
        metavar="FROM:TO@TRIAL",
        help="an experiment: trial TRIAL's samples FROM…TO−1 enter no update, e.g. 83:90@0",
    )
    ap.add_argument(
        "--per-joint",
        action="store_true",
        help="per joint, the clipped steps and how many of them jump from beyond one limit "
        "to beyond the other (a chattering loop), instead of the list of steps",
    )
    args = ap.parse_args(argv)
    np.set_printoptions(precision=3, suppress=True, linewidth=140)
    try:
        task, config = learning_setup(
            task=args.task, cell=args.cell, spec=args.spec, overrides=args.set
        )
    except ItnnError as exc:
        raise SystemExit(f"clipped_step.py: {exc}") from None
    env = make_environment(task)
    ctrl = make_controller(env, config)
    prob = ctrl.problem
    if args.drop:
        _drop(ctrl, args.drop)
    last = None
    earlier = []  # (report, contacts) of the trials before the examined one
    for _ in range(args.iterations):
        last, rec, pairs = _trial(env, ctrl)
        earlier.append((last, pairs))
        print(f"trial {rec.iteration}: RMS {rec.rms_joint_error:.3g} rad, {rec.saturated} clipped")
        _retracted(last)
    nets = copy.deepcopy(ctrl.networks)  # what the examined trial runs with
    P = ctrl.P.copy() if ctrl.probing else None
    rep, rec, now = _trial(env, ctrl)
    print(f"trial {rec.iteration}: RMS {rec.rms_joint_error:.3g} rad, {rec.saturated} clipped")
    ratio = np.abs(rep.u_requested) / prob.u_max
    reach = ctrl.config.window + 3
    over = ratio > 1
    if args.per_joint:
        req = rep.u_requested
        # beyond the opposite limit one step before: a one-step loop with gain above 2
        flips = over[1:] & over[:-1] & (np.sign(req[1:]) != np.sign(req[:-1]))
        for j in range(prob.n):
            print(
                f"  joint {j}: {int(over[:, j].sum())} of {len(ratio)} steps clipped, "
                f"{int(flips[:, j].sum())} beyond the opposite limit at the step before"
            )
    listed = () if args.per_joint else zip(*np.nonzero(over), strict=True)
    for kk, j in listed:
        print(f"  clipped: k = {kk}, joint {j}, request / limit {ratio[kk, j]:.3f}")
        if not args.contacts:
            continue
        for t, (r, pairs) in enumerate(earlier):
            near = range(max(0, kk - reach), kk + reach + 1)
            new = {(k, pr) for k in near for pr in pairs.get(k, ()) if pr not in now.get(k, ())}
            for pr in sorted({pr for _, pr in new}):
                ks = sorted(k for k, q in new if q == pr)
                err = r.error[ks[0]] if ks[0] < len(r.error) else float("nan")
                print(
                    f"    trial {t} had {pr[0]} – {pr[1]} at k = {ks[0]}…{ks[-1]}, not in this "
                    f"trial there (trial {t}'s error at k = {ks[0]}: {err * 1e3:.3g} mrad)"
                )
    k = int(np.argmax(ratio.max(axis=1)))
    print(f"\nworst step k = {k} (t = {k * prob.tau:.2f} s): request / limit {ratio[k]}")
    if last is None or ratio[k].max() <= 1:
        return 0
    x = rep.x[k]
    ctrl.networks = nets
    phi = ctrl.basis((x - prob.x_d[k]) / ctrl.basis.scale)
    mod = ctrl.modified(k, phi)
    G_hat, f_hat = coupling(nets.W[k], phi), drift(nets.W[k], phi)
    z = last.x @ prob.C.T
    a_last = (z[k + 1] - z[k]) / prob.tau
    u_last = last.u[k]
    sym = lambda G: np.linalg.eigvalsh(0.5 * (G + G.T))  # noqa: E731
    print("torque applied in the last trial", u_last)
    print("torque requested now            ", rep.u_requested[k])
    print("eig P (the probe's metric)      ", None if P is None else np.linalg.eigvalsh(P[k]))
    print("eig sym Ĝ                       ", sym(G_hat))
    print("eig sym Ḡ (what (25) inverts)   ", sym(mod.G_bar))
    print("last sample a = Δz/τ            ", a_last)
    print("f̂ + Ĝ u_last                    ", f_hat + G_hat @ u_last)
    print("f̄ + Ḡ u_last                    ", mod.f_bar + mod.G_bar @ u_last)
    print("f̂, f̄                           ", f_hat, mod.f_bar)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
