"""What the learned coupling Ĝ is: Ĝ against M(q)⁻¹ along the trajectory, after training.

The robot mapping (docs/algorithm.md §1) has Δz/τ = f + G u with G ≈ M(q)⁻¹.
This script trains the tuned scheme from zero weights (or loads a run
folder's checkpoint), runs one frozen trial and measures at every instant k,
at the trial's own state x(k):

* Ĝ(k) = W_gᵀΦ, the learned coupling, and Ḡ(k), the modified one that law
  (25) inverts;
* M(q)⁻¹, the arm block of the inverse of MuJoCo's full mass matrix at the
  same state (armature included; fingers and box free): the G that
  identification would find if it identified the plant.

It prints, and draws in ``--out`` (matplotlib), the singular values of Ĝ
and Ḡ against those of M⁻¹, the relative errors ‖Ĝ − M⁻¹‖₂/‖M⁻¹‖₂ and
‖Ḡ − M⁻¹‖₂/‖M⁻¹‖₂, the rank of Ĝ(0), and the per-step propagation of a
deviation δz(k+1) ≈ (I − G Ḡ⁻¹) δz(k) with G = M⁻¹ (docs/algorithm.md §8).
(A finite-difference G of the simulated plant is not a cleaner reference:
the Jaco's joints have dry friction, 2 / 1 N·m frictionloss, so a small
torque step moves a joint at rest by nothing at all.)

    python scripts/g_vs_minv.py [--task jaco_pick_place] [--iterations 150]
    python scripts/g_vs_minv.py --run runs/jaco-tuned      # the run's checkpoint
    python scripts/g_vs_minv.py --out docs/g_vs_minv.png --json docs/g_vs_minv.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np

from itnn_mujoco.core.config import ControllerConfig
from itnn_mujoco.core.network import coupling
from itnn_mujoco.errors import ItnnError
from itnn_mujoco.testbed.environment import make_environment
from itnn_mujoco.testbed.overrides import apply_overrides
from itnn_mujoco.testbed.task import load_task, task_from_mapping
from itnn_mujoco.training.checkpoint import load_checkpoint
from itnn_mujoco.training.runner import make_controller, run_trial


def trained_controller(args: argparse.Namespace):
    """(task, env, controller, where the weights came from)."""
    if args.run:
        arrays, meta = load_checkpoint(Path(args.run) / "checkpoint.npz")
        task = task_from_mapping(meta["task_spec"], source=meta.get("task_source"))
        cfg = ControllerConfig.from_mapping(meta["config"])
        env = make_environment(task)
        ctrl = make_controller(env, cfg)
        ctrl.load_state_dict(arrays)
        return task, env, ctrl, f"the checkpoint of {args.run} ({ctrl.iteration} trials)"
    task = load_task(args.task)
    if args.set:
        task = apply_overrides(task, args.set)
    cfg = task.controller.for_scheme(args.scheme)
    env = make_environment(task)
    ctrl = make_controller(env, cfg)
    for i in range(args.iterations):
        _, rec, _ = run_trial(env, ctrl)
        if args.progress:
            print(f"trial {i}: reached {rec.reached}, rms {rec.rms_joint_error:.3g}", flush=True)
    return (
        task,
        env,
        ctrl,
        f"{args.iterations} trials of the {args.scheme} scheme from zero weights",
    )


def measure(env, ctrl) -> dict[str, np.ndarray]:
    """One frozen trial; per instant Ĝ, Ḡ and M⁻¹ at the trial's state."""
    prob = ctrl.problem
    N, n = prob.N, prob.n
    dof = env.index.dof_adr
    nv = env.model.nv
    Mfull = np.zeros((nv, nv))
    G_hat, G_bar, Minv = (np.full((N, n, n), np.nan) for _ in range(3))
    p = np.zeros(N, int)
    env.reset()
    h = ctrl.start_trial()
    q, qd = env.joint_state()
    x = np.concatenate((q, qd))
    reached = 0
    for k in range(h):
        u = ctrl.act(k, x)
        phi = ctrl.basis((x - prob.x_d[k]) / ctrl.basis.scale)
        W = ctrl.networks.W[k]
        G_hat[k] = coupling(W, phi)
        mod = ctrl.modified(k, phi)  # Ḡ exactly as the controller's act() computes it
        G_bar[k], p[k] = mod.G_bar, mod.p
        mujoco.mj_fullM(env.model, env.data, Mfull)
        Minv[k] = np.linalg.inv(Mfull)[np.ix_(dof, dof)]
        applied = env.step_torque(u).copy()
        q, qd = env.joint_state()
        x = np.concatenate((q, qd))
        reached = k + 1
        if ctrl.observe(k, applied, x):
            break
    ctrl.end_trial(learn=False)
    s = slice(0, reached)
    return {
        "G_hat": G_hat[s],
        "G_bar": G_bar[s],
        "Minv": Minv[s],
        "p": p[s],
        "t": np.arange(reached) * prob.tau,
    }


def figures(m: dict[str, np.ndarray]) -> dict:
    sv = lambda A: np.linalg.svd(A, compute_uv=False)  # noqa: E731
    s_hat, s_bar = sv(m["G_hat"]), sv(m["G_bar"])
    s_minv = sv(m["Minv"])
    norm2 = lambda A: np.linalg.norm(A, 2, axis=(1, 2))  # noqa: E731
    g = m["Minv"]
    n = g.shape[1]
    rel_hat = norm2(m["G_hat"] - g) / norm2(g)
    rel_bar = norm2(m["G_bar"] - g) / norm2(g)
    P = np.eye(n) - g @ np.linalg.inv(m["G_bar"])  # δz(k+1) ≈ P δz(k)
    rho = np.abs(np.linalg.eigvals(P)).max(axis=1)
    s0 = s_hat[0]
    rank0 = int(np.count_nonzero(s0 > 1e-9 * max(s0[0], 1e-300)))

    def span(a):
        return [float(np.min(a)), float(np.median(a)), float(np.max(a))]

    return {
        "instants": len(g),
        "sigma_G_hat_max": span(s_hat[:, 0]),
        "sigma_G_hat_min": span(s_hat[:, -1]),
        "sigma_M_inv_max": span(s_minv[:, 0]),
        "sigma_M_inv_min": span(s_minv[:, -1]),
        "sigma_G_bar_min": span(s_bar[:, -1]),
        "rel_error_G_hat_vs_M_inv": span(rel_hat),
        "rel_error_G_bar_vs_M_inv": span(rel_bar),
        "rank_G_hat_k0": rank0,
        "sigma_G_hat_k0": [float(v) for v in s0],
        "modified_steps": int(np.count_nonzero(m["p"] < n)),
        "spectral_radius_I_minus_Minv_Gbar_inv": span(rho),
        "instants_with_spectral_radius_above_1": int(np.count_nonzero(rho > 1)),
        "_series": {
            "t": m["t"],
            "s_hat": s_hat,
            "s_bar": s_bar,
            "s_minv": s_minv,
            "rel_hat": rel_hat,
            "rel_bar": rel_bar,
            "rho": rho,
        },
    }


def draw(fig_doc: dict, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = fig_doc["_series"]
    t = s["t"]
    fig, (a, b, c) = plt.subplots(3, 1, figsize=(8, 8), sharex=True, constrained_layout=True)
    a.semilogy(t, s["s_hat"], color="tab:blue", lw=0.8)
    a.semilogy(t, s["s_minv"], color="k", lw=1.2, ls="--")
    a.plot([], [], color="tab:blue", label=r"$\sigma(\hat G)$, learned")
    a.plot([], [], color="k", ls="--", label=r"$\sigma(M(q)^{-1})$, arm block")
    a.set_ylabel("singular values")
    floor = 1e-4
    a.set_ylim(floor, 3.0)
    tiny = np.flatnonzero(s["s_hat"].min(axis=1) < floor)
    if tiny.size:
        a.annotate(
            rf"$\sigma_{{min}}(\hat G)$ < {floor:g} (down to {s['s_hat'].min():.0e}) at "
            f"{tiny.size} instants, "
            f"first t = {t[tiny[0]]:.2f} s",
            (0.01, 0.04),
            xycoords="axes fraction",
            fontsize=8,
        )
    a.legend(fontsize=8, loc="lower right")
    a.set_title(title, fontsize=10)
    rel = r"\|{} - M^{{-1}}\|_2 / \|M^{{-1}}\|_2"
    b.plot(t, s["rel_hat"], color="tab:blue", lw=0.8, label="$" + rel.format(r"\hat G") + "$")
    b.plot(
        t,
        s["rel_bar"],
        color="tab:orange",
        lw=0.8,
        label="$" + rel.format(r"\overline{G}") + "$ (modified: what law (25) inverts)",
    )
    b.set_ylabel("relative error")
    b.legend(fontsize=8)
    c.plot(t, s["rho"], color="tab:purple", lw=0.8)
    c.axhline(1.0, color="k", ls="--", lw=0.8)
    c.set_ylabel(r"$\rho(I - M^{-1}\overline{G}^{-1})$")
    c.set_xlabel("t (s) along the trajectory")
    for ax in (a, b, c):
        ax.grid(True, which="both", alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default=None, help="task file or shipped name (default: Jaco)")
    ap.add_argument("--scheme", choices=("tuned", "paper"), default="tuned")
    ap.add_argument("--iterations", type=int, default=150, help="training trials (default 150)")
    ap.add_argument("--run", help="load this run folder's checkpoint instead of training")
    ap.add_argument("--out", default="docs/g_vs_minv.png", help="figure (PNG)")
    ap.add_argument("--json", help="also write the figures here")
    ap.add_argument("--progress", action="store_true")
    ap.add_argument("--set", action="append", default=[], help="override a task setting")
    args = ap.parse_args(argv)
    try:
        task, env, ctrl, where = trained_controller(args)
    except ItnnError as exc:
        print(f"g_vs_minv: error: {exc}", file=sys.stderr)
        return 2
    doc = figures(measure(env, ctrl))
    series = doc.pop("_series")
    doc = {"task": task.name, "weights": where, **doc}
    draw({"_series": series}, Path(args.out), rf"{task.name}: $\hat G$ from {where}")
    print(f"# Ĝ against M(q)⁻¹ along the trajectory: {task.name}, {where}")
    print(f"# figure: {args.out}")
    for key, value in doc.items():
        if key in ("task", "weights"):
            continue
        if isinstance(value, list):
            value = " / ".join(f"{v:.3g}" for v in value)
            if key != "sigma_G_hat_k0":
                value += "   (min / median / max over k)"
        print(f"{key:<36} {value}")
    if args.json:
        Path(args.json).write_text(json.dumps(doc, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
