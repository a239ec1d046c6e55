"""docs/suite.md: run the benchmark suite (what is not run yet) and write its page.

    python scripts/suite.py                         the long suite (300 trials per cell)
    python scripts/suite.py --iterations 100        a medium version (its own sweep folder)
    python scripts/suite.py --address HOST:PORT     on a Ray cluster
    python scripts/suite.py --docs-only             only rewrite the page from the table
    python scripts/suite.py --spec suite-heldout --out docs/suite_heldout.md
                                                    the held-out variants (another seed)
    python scripts/suite.py --spec suite-heldout-3 --out docs/suite_heldout_3.md
                                                    the second held-out set (Jaco, Panda)
    python scripts/suite.py --spec examples/suite_with_pd_ilc.toml --workers 1 \
        --out docs/suite_plugin.md                  examples/pd_ilc.py beside the shipped ones

Cells already finished (same task, controller, seed, trials, model file, package code,
MuJoCo and numpy) are not run again: after a change of the controller's defaults or
of the code, the changed cells run again and the page is rewritten. Writes
docs/suite.md and its figures in docs/suite/.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from itnn_mujoco.errors import ItnnError
from itnn_mujoco.studies.engine import DEFAULT_ROOT, run_sweep, sweep_dir
from itnn_mujoco.studies.report import write_doc
from itnn_mujoco.studies.sweep import load_sweep

REPO = Path(__file__).resolve().parents[1]

INTRO = (
    "Every shipped arm, seeded variants of the Jaco pick-and-place (pick and place drawn in "
    "20 × 25 cm rectangles, box 0.1–0.6 kg, moves 1.0–1.3× faster), each run from zero "
    "weights with the tuned scheme, the paper's plain scheme and, as the model-based "
    "reference on the same case, computed torque with the exact (contact-free) model. Each "
    "cell is one `itnn train` run (`itnn_mujoco/studies/specs/suite.toml`); the sweep's "
    "table is `runs/sweeps/<name>/table.parquet`. M⁻¹ along the motion (`python "
    "scripts/arm_inertia.py`, median; max): Jaco 0.415, three_dof 5.68 (14×), two_link 8.35 "
    "(20×), Panda 7.0 (17×), light_arm 70.1 (169×; up to 673, 1600× the Jaco's) kg⁻¹m⁻²; "
    "the Franka Panda is gymnasium-robotics' model (`tasks/panda_pick_place.toml`)."
)

HELDOUT = (
    "Eight more Jaco pick-and-place variants, drawn from the suite's ranges (pick and place in "
    "20 × 25 cm rectangles, box 0.1–0.6 kg, moves 1.0–1.3× faster) with seed 2 instead of the "
    "suite's 1 (`itnn_mujoco/studies/specs/suite-heldout.toml`). No default was chosen or "
    "checked on them: they show whether the suite's figures (docs/suite.md) hold on motions "
    "nothing was tuned on. Tuned scheme (the defaults) and computed torque with the exact "
    "(contact-free) model as the reference."
)

HELDOUT3 = (
    "The second held-out set: six Jaco variants drawn from the suite's ranges with seed 3, "
    "and six variants of the Franka Panda task (pick and place in 20 × 25 cm rectangles "
    "around its positions (0.5, ±0.15), box 0.1–0.4 kg, moves 1.0–1.3× faster), which the "
    "suite has only as its shipped task (`itnn_mujoco/studies/specs/suite-heldout-3.toml`). "
    "The spec was committed before it was first run, with the defaults of commit 4b00b8c "
    "already fixed; the first held-out set (docs/suite_heldout.md) is the case `settle` was "
    "built for, so this is the check nothing was chosen on. Tuned scheme (the defaults) and "
    "computed torque with the exact (contact-free) model as the reference."
)


HELDOUT_ARMS = (
    "The two-link, 3-DOF and light 4-DOF arms on motions in no task file: four variants of "
    "each shipped task with every waypoint shifted by one draw (±6 cm, the planar two-link "
    "in its plane only, the light arm ±4 cm) and moves 1.0–1.3× faster, seed 3 "
    "(`itnn_mujoco/studies/specs/suite-heldout-arms.toml`). The spec was committed before "
    "its first run, with the defaults of commit 4b00b8c fixed. Tuned scheme (the defaults) "
    "and computed torque with the exact (contact-free) model as the reference."
)


PLUGIN = (
    "A controller written outside the package, `examples/pd_ilc.py` (PD feedback + a "
    "D-type ILC, on the public protocol only: docs/controllers.md), named in the spec by "
    "its file (`pd_ilc.py:pd_ilc`) beside every shipped controller, on the five shipped "
    "tasks (two-link, 3-DOF, light 4-DOF, Jaco, Panda; no variants), seed 0, from zero "
    "weights: short runs (40 trials on the small arms, 15 on the Jaco and the Panda, 3 for "
    "the model-based baselines, which do not learn), so a learning controller's converged "
    "trial is only seen where it comes early. The spec is "
    "`examples/suite_with_pd_ilc.toml`; `itnn sweep examples/suite_with_pd_ilc.toml` runs "
    "the same cells without writing this page."
)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="suite", help="sweep spec (default: the shipped suite)")
    ap.add_argument("--iterations", type=int, help="trials per cell (default: the spec's)")
    ap.add_argument("--address", help="a Ray cluster to run on")
    ap.add_argument("--workers", type=int, help="local parallel cells (default: every core)")
    ap.add_argument("--root", default=str(DEFAULT_ROOT))
    ap.add_argument("--out", default=str(REPO / "docs" / "suite.md"))
    ap.add_argument("--docs-only", action="store_true", help="do not run cells")
    args = ap.parse_args(argv)
    argv = list(sys.argv[1:] if argv is None else argv)
    spec = load_sweep(args.spec, iterations=args.iterations)
    if args.docs_only:
        from itnn_mujoco.studies.engine import assemble

        table = assemble(spec, args.root)
    else:
        table = run_sweep(spec, root=args.root, workers=args.workers, address=args.address)
    shown = [a for a in argv if a != "--docs-only"]
    # what the page is about: the shipped suite's and held-out spec's own paragraphs;
    # another spec has its description (the page's title)
    intro = {
        "suite": INTRO,
        "suite-heldout": HELDOUT,
        "suite-heldout-3": HELDOUT3,
        "suite-heldout-arms": HELDOUT_ARMS,
        "examples/suite_with_pd_ilc.toml": PLUGIN,
    }.get(args.spec, "")
    if args.iterations is not None:
        intro += (
            f" This page is a shorter version: {args.iterations} trials per learning cell "
            "instead of the spec's (the machine was shared); `python scripts/suite.py` runs "
            "the long one."
        )
    command = " ".join(["python", "scripts/suite.py", *shown])
    try:
        write_doc(
            spec,
            table,
            sweep_dir(spec, args.root),
            args.out,
            command=command,
            intro=intro,
            figures_dir=Path(args.out).with_suffix(""),
        )
    except ItnnError as exc:
        raise SystemExit(f"suite.py: {exc}") from None
    print(f"wrote {args.out} ({len(table)} of {len(spec.cells)} cells)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
