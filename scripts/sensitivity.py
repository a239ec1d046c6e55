"""One setting of the tuned scheme at several values, over every case of the suite.

Builds a sweep from the shipped spec ``suite`` (itnn_mujoco/studies/specs/suite.toml):
the tuned scheme only, every case once per value of ``--key``, the value set on top of
the task's own settings (so it replaces a value the task file sets), and runs it through
the sweep engine (local Ray, every core, or a cluster with ``--address``; cells already
run are reused). Prints, and with ``--out`` writes, one table per value: per case the
figures of docs/suite.md, then one line over the whole suite.

    python scripts/sensitivity.py --key controller.mu --values 0 0.003 0.01 \
        --out docs/sensitivity_mu.md
    python scripts/sensitivity.py --key controller.prior_scale --values 1 100 --iterations 150
"""

from __future__ import annotations

import argparse
import os
import re
import tomllib
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from itnn_mujoco.studies.engine import DEFAULT_ROOT, run_sweep
from itnn_mujoco.studies.report import case_statistics
from itnn_mujoco.studies.sweep import SPECS_DIR, expand


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.=+-]", "_", text)


def spec_for(key: str, values: list[str], iterations: int | None, base: str = "suite"):
    """The ``base`` spec's cases, tuned scheme only, once per value of ``key``."""
    src = SPECS_DIR / f"{base}.toml"
    data = tomllib.loads(src.read_text())
    short = key.rsplit(".", 1)[-1]
    data["name"] = _slug(f"sensitivity-{base}-{short}-" + "-".join(values))
    data["description"] = f"{key} at {', '.join(values)} over the cases of {base}"
    data["controllers"] = ["tuned"]
    data.pop("controller_iterations", None)
    if iterations is not None:
        data["iterations"] = iterations
    cases = []
    for case in data["cases"]:
        case.pop("controllers", None)
        for v in values:
            c = dict(case)
            c["name"] = _slug(f"{case['name']}+{short}={v}")
            c["label"] = case.get("label", case["name"])
            c["set"] = [*case.get("set", []), f"{key}={v}"]
            cases.append(c)
    data["cases"] = cases
    return expand(data, source=src)


def _f(v, spec=".3g") -> str:
    return "—" if v is None or (isinstance(v, float) and np.isnan(v)) else format(v, spec)


def _micro(v) -> str:
    return "—" if v is None or np.isnan(v) else f"{v * 1e6:.3g} µrad"


def _figures(s: dict) -> str:
    """The converged and late-RMS cells of a :func:`case_statistics` row."""
    return (
        f"{_f(s['conv_median'], '.0f')}, {_f(s['conv_worst'], '.0f')} ({s['never']}) "
        f"| {_micro(s['late_median'])}, {_micro(s['late_worst'])}"
    )


def table_markdown(table, key: str, values: list[str], command: str, base: str = "suite") -> str:
    what = "the suite" if base == "suite" else f"the spec `{base}`"
    lines = [
        f"`{key}` over the cases of {what}, the tuned scheme from zero weights, "
        f"{int(table['trials'].max())} trials per cell (`{command}`). The value replaces "
        "the task file's own; docs/suite.md defines the columns.",
        "",
        f"| {key} | case | converged: median, worst (never) | late RMS: median, worst "
        "| bursts (cells) | clipped steps from the converged trial on |",
        "|---|---|---|---|---|---|",
    ]
    summary = []
    for v in values:
        of_value = table[table["case"].str.endswith(f"={_slug(v)}")]
        for s in case_statistics(of_value):
            lines.append(
                f"| {v} | {s['label']} | {_figures(s)} | {s['bursts']} ({s['bursty_cells']}) "
                f"| {s['sat_after']} |"
            )
        # the whole suite at this value: every cell as one case
        (s,) = case_statistics(of_value.assign(case=v))
        summary.append(
            f"| {v} | {s['ok']} of {s['cells']} | {_figures(s)} | {s['bursts']} "
            f"| {s['sat_after']} |"
        )
    lines += [
        "",
        f"Over {what} (every cell of the value):",
        "",
        f"| {key} | cells ok | converged: median, worst (never) | late RMS: median, worst "
        "| bursts | clipped steps from the converged trial on |",
        "|---|---|---|---|---|---|",
        *summary,
    ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--key", required=True, help="a task setting, e.g. controller.mu")
    ap.add_argument("--values", nargs="+", required=True, help="its values, as in --set")
    ap.add_argument("--spec", default="suite", help="spec of the cases: file or shipped name")
    ap.add_argument("--iterations", type=int, help="trials per cell (default: the spec's)")
    ap.add_argument("--out", help="also write the tables to this markdown file")
    ap.add_argument("--workers", type=int, help="parallel cells (default: every core)")
    ap.add_argument("--address", help="a Ray cluster to run on")
    ap.add_argument("--root", default=str(DEFAULT_ROOT))
    args = ap.parse_args(argv)
    if len(set(args.values)) != len(args.values):
        ap.error(f"--values {' '.join(args.values)}: each value once")
    spec = spec_for(args.key, args.values, args.iterations, args.spec)
    table = run_sweep(
        spec, root=args.root, workers=args.workers, address=args.address, progress=False
    )
    if not (table["status"] == "ok").any():
        first = table.iloc[0]
        raise SystemExit(
            f"sensitivity.py: no cell of sweep {spec.name!r} finished ({len(table)} failed; "
            f"{first['cell']}: {first['message']}); nothing written"
        )
    command = f"python scripts/sensitivity.py --key {args.key} --values {' '.join(args.values)}"
    if args.iterations is not None:
        command += f" --iterations {args.iterations}"
    if args.spec != "suite":
        command += f" --spec {args.spec}"
    text = table_markdown(table, args.key, args.values, command, args.spec)
    print(text)
    if args.out:
        Path(args.out).write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
