"""Does the learning hold? Long runs on several cases, with the figures of issue 10.

For each case (a shipped task plus ``--set``-style overrides) trains from zero
weights and prints: converged_iteration, late RMS (median of the last 15
trials), and from the converged trial on (as the suite counts, docs/suite.md):
bursts (a full trial whose RMS exceeds 3x the lowest of the full trials among
the 10 before it, ``itnn_mujoco.training.figures.bursts``), trials that are not
full or leave Ω_D, and saturated steps; then exact computed torque's RMS on the
same case. Per-trial diagnostics (p changes, updates, tr F, probed instants, the instants whose
own sample passes the dead zone's test and those whose prediction error alone would)
go to ``--trace`` (CSV).

    python scripts/holds.py --iterations 300 --case jaco --case two_link
    python scripts/holds.py --case "jaco_moved" --set controller.floor=0
"""

from __future__ import annotations

import argparse
import csv
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from itnn_mujoco.controllers.nn import make_controller
from itnn_mujoco.controllers.registry import build
from itnn_mujoco.testbed.environment import make_environment
from itnn_mujoco.testbed.overrides import apply_overrides
from itnn_mujoco.testbed.task import load_task
from itnn_mujoco.training.figures import bursts, converged_iteration
from itnn_mujoco.training.loop import run_trial

#: case name -> (task, overrides); the Jaco variants of issue 10
CASES: dict[str, tuple[str, list[str]]] = {
    "jaco": ("jaco_pick_place", []),
    "jaco_moved": (
        "jaco_pick_place",
        ["payload.position=[0.55, 0.25]", "place.position=[0.40, -0.25]", "payload.mass=0.5"],
    ),
    "jaco_fast": (
        "jaco_pick_place",
        ["robot.max_velocity=[0.8168, 0.8168, 0.8168, 1.0891, 1.0891, 1.0891]"],
    ),
    "two_link": ("two_link", []),
    "three_dof": ("three_dof", []),
    "light_arm": ("light_arm", []),
    "panda": ("panda_pick_place", []),
    # the two-link arm with 1/20 of the link masses, no armature, torque limits 1/20:
    # σ(M⁻¹) ≈ 110 … 1240 instead of 4.4 … 15 (written to a temporary file)
    "light_two_link": ("two_link", ["robot.model={light_two_link}"]),
}


def light_two_link_model(folder: str | Path | None = None) -> str:
    """The light two-link arm: a copy of the shipped model, in ``folder`` (default: a
    new temporary folder)."""
    from itnn_mujoco.testbed.task import resolve_model

    xml = Path(resolve_model("two_link.xml", None)).read_text()
    for a, b in (
        ('armature="0.05"', 'armature="0"'),
        ('damping="0.05"', 'damping="0.002"'),
        ('mass="1.0"', 'mass="0.05"'),
        ('mass="0.6"', 'mass="0.03"'),
        ('ctrlrange="-20 20"', 'ctrlrange="-1 1"'),
        ('ctrlrange="-8 8"', 'ctrlrange="-0.4 0.4"'),
    ):
        assert a in xml, a
        xml = xml.replace(a, b)
    root = Path(folder) if folder is not None else Path(tempfile.mkdtemp(prefix="itnn-light-"))
    path = root / "light_two_link.xml"
    path.write_text(xml)
    return str(path)


def computed_torque_rms(env, config) -> tuple[float, int]:
    ctrl = build("computed_torque", env, config)
    _, rec, _ = run_trial(env, ctrl)
    return rec.rms_joint_error, rec.saturated


def run_case(name: str, iterations: int, extra: list[str], trace: str | None) -> dict:
    task_name, overrides = CASES[name]
    if any("{light_two_link}" in o for o in overrides):
        light = light_two_link_model()
        overrides = [o.replace("{light_two_link}", light) for o in overrides]
    task = apply_overrides(load_task(task_name), overrides + extra)
    env = make_environment(task)
    cfg = task.controller
    ctrl = make_controller(env, cfg)
    recs, rows = [], []
    prev_p = None
    t0 = time.perf_counter()
    for _ in range(iterations):
        rep, rec, _ = run_trial(env, ctrl)
        recs.append(rec)
        p = rep.p
        nchg = -1
        if prev_p is not None:
            m = min(len(p), len(prev_p))
            nchg = int(np.count_nonzero(p[:m] != prev_p[:m]))
        prev_p = p
        trF = float(np.trace(ctrl.networks.F, axis1=1, axis2=2).mean())
        rows.append(
            dict(
                i=rec.iteration,
                reached=rec.reached,
                rms=rec.rms_joint_error,
                max=rec.max_joint_error,
                sat=rec.saturated,
                updated=rec.updated,
                p_changes=nchg,
                p_mean=float(p.mean()) if len(p) else 0,
                smin_min=float(rep.sigma_min.min()) if len(p) else 0,
                trF=trF,
                probed=int(np.any(ctrl.dither[: rec.reached] != 0, axis=1).sum()),
                # the dead zone's test w² > δ̄² on each instant's own sample, and on its
                # prediction error E² alone (w² = E² + Ȳᵀ F² Ȳ, eq. 9)
                zone_open=int(np.count_nonzero(rep.w2 > rep.delta2)),
                error_open=int(np.count_nonzero(rep.e2 > rep.delta2)),
            )
        )
    wall = time.perf_counter() - t0
    omega_d = cfg.segments.omega_d
    conv = converged_iteration(recs, omega_d)
    rms = np.array([r.rms_joint_error for r in recs])
    # from the converged trial on, as the suite counts (docs/suite.md)
    after = recs[conv:] if conv is not None else []
    ct_rms, ct_sat = computed_torque_rms(env, cfg)
    out = dict(
        case=name,
        converged=conv,
        late_rms=float(np.median(rms[-15:])),
        bursts=sum(1 for j in bursts(recs) if j >= conv) if conv is not None else None,
        exits=sum(1 for r in after if not r.full or r.max_joint_error > omega_d),
        sat_after=sum(r.saturated for r in after),
        sat_total=sum(r.saturated for r in recs),
        ct_rms=ct_rms,
        ct_sat=ct_sat,
        wall=wall,
    )
    if trace:
        with open(trace.replace("{case}", name), "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", action="append", choices=sorted(CASES))
    ap.add_argument("--iterations", type=int, default=300)
    ap.add_argument("--set", action="append", default=[], help="override for every case")
    ap.add_argument("--trace", help="per-trial CSV, '{case}' replaced by the case name")
    args = ap.parse_args(argv)
    print(
        "| case | converged | late RMS (rad) | bursts after conv. | exits from Ω_D | "
        "sat. after conv. | sat. total | CT RMS (rad) | CT sat. | wall (s) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in args.case or ["two_link"]:
        r = run_case(name, args.iterations, args.set, args.trace)
        print(
            f"| {r['case']} | {r['converged']} | {r['late_rms']:.3g} | {r['bursts']} | "
            f"{r['exits']} | {r['sat_after']} | {r['sat_total']} | {r['ct_rms']:.3g} | "
            f"{r['ct_sat']} | {r['wall']:.0f} |",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
