"""A sweep's results for people: the Markdown summary, the per-case figures, docs/suite.md.

:func:`summary_markdown` is the ``summary.md`` of a sweep folder: per case and
controller the distribution over its cells (median and worst of
converged_iteration and late RMS, bursts, faults, infeasible and failed
cells), then every cell. :func:`plot_cases` draws, per case, the error-decay
curves of all its cells in one figure (from each cell's ``trials.csv``) and
one figure of the distributions of converged_iteration and late RMS per
case and controller. :func:`write_doc` puts both into a Markdown page
(``docs/suite.md``) with the command that made it.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from itnn_mujoco.errors import ItnnError

__all__ = ["case_statistics", "plot_cases", "summary_markdown", "write_doc"]

_COLORS = {"tuned": "tab:blue", "paper": "tab:orange", "computed_torque": "black"}


def _f(v: Any, spec: str = ".3g") -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "—"
    if isinstance(v, float) and v.is_integer() and spec == "d":
        return str(int(v))
    return format(v, spec)


def _shown(name: Any) -> str:
    """A controller's name as a page shows it: a plugin file's path relative to the
    working folder (``examples/pd_ilc.py:pd_ilc``), not this machine's absolute one."""
    where, sep, attr = str(name).rpartition(":")
    if not sep or not where.endswith(".py") or not Path(where).is_absolute():
        return str(name)
    try:
        return f"{Path(where).relative_to(Path.cwd()).as_posix()}:{attr}"
    except ValueError:
        return f"{Path(where).name}:{attr}"


def _num(v: Any) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return math.nan
    return x


def case_statistics(table: Any) -> list[dict[str, Any]]:
    """Per (case, controller): cells, ok / infeasible / failed, medians and worst cases."""
    out = []
    if table is None or len(table) == 0:
        return out
    for (case, ctrl), g in table.groupby(["case", "controller"], sort=False):
        ok = g[g["status"] == "ok"]
        conv = np.array([_num(v) for v in ok["converged_iteration"]])
        late = np.array([_num(v) for v in ok["late_rms"]])
        worst = np.array([_num(v) for v in ok["worst_after"]])
        never = int(np.isnan(conv).sum())
        out.append(
            {
                "case": case,
                "label": g["label"].iloc[0],
                "controller": ctrl,
                "cells": len(g),
                "ok": len(ok),
                "infeasible": int((g["status"] == "infeasible").sum()),
                "failed": int((g["status"] == "failed").sum()),
                "never": never,
                "conv_median": float(np.nanmedian(conv)) if (~np.isnan(conv)).any() else None,
                "conv_worst": float(np.nanmax(conv)) if (~np.isnan(conv)).any() else None,
                "late_median": float(np.nanmedian(late)) if (~np.isnan(late)).any() else None,
                "late_worst": float(np.nanmax(late)) if (~np.isnan(late)).any() else None,
                "worst_after": float(np.nanmax(worst)) if (~np.isnan(worst)).any() else None,
                "bursts": int(np.nansum([_num(v) for v in ok["bursts"]])),
                "bursty_cells": int(sum(_num(v) > 0 for v in ok["bursts"])),
                "sat_after": int(np.nansum([_num(v) for v in ok["saturated_after"]])),
                "faults": int(np.nansum([_num(v) for v in ok["faults"]])),
                "wall": float(np.nansum([_num(v) for v in g["wall_time"]])),
            }
        )
    return out


def _stats_table(stats: list[dict[str, Any]]) -> list[str]:
    lines = [
        "| case | controller | cells (ok / infeasible / failed) | converged_iteration: "
        "median, worst (never) | late RMS (rad): median, worst | worst error after "
        "convergence (rad) | bursts (cells) | saturated steps after convergence | faults |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for s in stats:
        lines.append(
            f"| {s['label']} | {_shown(s['controller'])} | {s['cells']} ({s['ok']} / "
            f"{s['infeasible']} / {s['failed']}) | {_f(s['conv_median'], '.0f')}, "
            f"{_f(s['conv_worst'], '.0f')} ({s['never']}) | {_f(s['late_median'])}, "
            f"{_f(s['late_worst'])} | {_f(s['worst_after'])} | {s['bursts']} "
            f"({s['bursty_cells']}) | {s['sat_after']} | {s['faults']} |"
        )
    return lines


def _cells_table(table: Any) -> list[str]:
    lines = [
        "| cell | task | variant (pick; place; mass; speed) | controller | seed | trials | "
        "status | converged | final RMS | late RMS | worst after | sat. before / after | "
        "bursts | faults | wall (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for _, r in table.iterrows():
        var = []
        if not math.isnan(_num(r.get("pick_x"))):
            var.append(f"({r['pick_x']:.3f}, {r['pick_y']:.3f})")
        if not math.isnan(_num(r.get("place_x"))):
            var.append(f"({r['place_x']:.3f}, {r['place_y']:.3f})")
        if not math.isnan(_num(r.get("shift_x"))):
            var.append(f"shift ({r['shift_x']:.2f}, {r['shift_y']:.2f}, {r['shift_z']:.2f})")
        if not math.isnan(_num(r.get("mass"))):
            var.append(f"{r['mass']:.2f} kg")
        if not math.isnan(_num(r.get("speed"))):
            var.append(f"×{r['speed']:.2f}")
        status = r["status"]
        if status != "ok":
            msg = str(r.get("message", "")).replace("|", "/")
            status = f"{status}: {msg[:160]}"
        sb, sa = _num(r.get("saturated_before")), _num(r.get("saturated_after"))
        lines.append(
            f"| {r['cell']} | {r['task']} | {'; '.join(var) or '—'} | {_shown(r['controller'])} | "
            f"{r['seed']} | {_f(_num(r.get('trials')), '.0f')} | {status} | "
            f"{_f(_num(r.get('converged_iteration')), '.0f')} | {_f(_num(r.get('final_rms')))} | "
            f"{_f(_num(r.get('late_rms')))} | {_f(_num(r.get('worst_after')))} | "
            f"{_f(sb, '.0f')} / {_f(sa, '.0f')} | {_f(_num(r.get('bursts')), '.0f')} | "
            f"{_f(_num(r.get('faults')), '.0f')} | {_f(_num(r.get('wall_time')), '.1f')} |"
        )
    return lines


COLUMNS_NOTE = (
    "*converged_iteration*: first trial from which every trial is full and within Ω_D "
    "(never: it did not happen); *late RMS*: median RMS joint error of the full trials among "
    "the last 15 (— if none was full); *worst error after convergence*: the largest max joint "
    "error of the trials from converged_iteration on; *saturated steps after convergence*: "
    "the steps whose requested torque exceeded a limit in those trials (the converged trial "
    "included); *bursts*: full trials whose RMS exceeds "
    "3× the lowest RMS of the full trials among the 10 before them "
    "(`itnn_mujoco.training.figures`); computed torque (the exact model, not learning: the "
    "same trial every time) runs the number of trials its cells say."
)


def summary_markdown(spec: Any, table: Any) -> str:
    """``summary.md`` of a sweep: statistics per case and controller, then every cell."""
    lines = [f"# Sweep `{spec.name}`", ""]
    if spec.description:
        lines += [spec.description, ""]
    n_done = 0 if table is None else len(table)
    lines += [
        f"{n_done} of {len(spec.cells)} cells finished"
        + (f" (spec: `{spec.source}`)." if spec.source else "."),
        "",
    ]
    if n_done:
        lines += [*_stats_table(case_statistics(table)), "", COLUMNS_NOTE, ""]
        lines += ["## Cells", "", *_cells_table(table), ""]
    return "\n".join(lines)


def _trials(folder: Path, cell: str) -> Any:
    import pandas as pd

    p = folder / cell / "trials.csv"
    return pd.read_csv(p) if p.is_file() else None


def plot_cases(table: Any, folder: str | Path, out_dir: str | Path, *, prefix: str = "") -> dict:
    """Per case: error decay of every cell (``<case>_decay.png``); over all cases: the
    distributions of converged_iteration and late RMS (``distributions.png``).

    Returns {case: decay figure path, "distributions": path}.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder, out_dir = Path(folder), Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths: dict[str, Path] = {}
    for case, g in table.groupby("case", sort=False):
        fig, ax = plt.subplots(figsize=(8, 4.2), constrained_layout=True)
        labelled = set()
        for _, r in g.iterrows():
            tr = _trials(folder, r["cell"]) if r["status"] == "ok" else None
            if tr is None or len(tr) == 0:
                continue
            ctrl = r["controller"]
            color = _COLORS.get(ctrl, None)
            ax.semilogy(
                tr["iteration"],
                tr["rms_joint_error"],
                lw=0.8,
                alpha=0.7,
                color=color,
                label=None if ctrl in labelled else ctrl,
            )
            labelled.add(ctrl)
        ax.set_title(f"{g['label'].iloc[0]}: RMS joint error of every cell")
        ax.set_xlabel("trial")
        ax.set_ylabel("RMS joint error (rad)\nover the samples each trial reached")
        ax.grid(True, which="both", alpha=0.3)
        if labelled:
            ax.legend(fontsize=8)
        p = out_dir / f"{prefix}{case}_decay.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths[case] = p
    # distributions: one column per case, NN schemes side by side
    cases = list(dict.fromkeys(table["case"]))
    ctrls = [c for c in ("tuned", "paper", "computed_torque") if c in set(table["controller"])]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(max(7, 1.3 * len(cases)), 7), sharex=True)
    width = 0.8 / max(1, len(ctrls))
    for j, ctrl in enumerate(ctrls):
        for i, case in enumerate(cases):
            g = table[(table["case"] == case) & (table["controller"] == ctrl)]
            g = g[g["status"] == "ok"]
            if len(g) == 0:
                continue
            x = i + (j - (len(ctrls) - 1) / 2) * width
            conv = np.array([_num(v) for v in g["converged_iteration"]])
            iters = np.array([_num(v) for v in g["iterations"]])
            never = np.isnan(conv)
            jitter = np.linspace(-width / 3, width / 3, len(conv)) if len(conv) > 1 else [0.0]
            xs = x + np.asarray(jitter)
            color = _COLORS.get(ctrl)
            a1.scatter(xs[~never], conv[~never], s=14, color=color, label=ctrl if i == 0 else None)
            a1.scatter(xs[never], iters[never], s=22, marker="x", color=color)
            late = np.array([_num(v) for v in g["late_rms"]])
            a2.scatter(xs, late, s=14, color=color)
    a1.set_ylabel("converged_iteration\n(× = never, drawn at the run length)")
    a1.legend(fontsize=8)
    a1.grid(True, alpha=0.3)
    a2.set_yscale("log")
    a2.set_ylabel("late RMS (rad)")
    a2.grid(True, which="both", alpha=0.3)
    a2.set_xticks(range(len(cases)))
    labels = [table[table["case"] == c]["label"].iloc[0] for c in cases]
    a2.set_xticklabels(labels, rotation=30, ha="right", fontsize=8)
    fig.tight_layout()
    p = out_dir / f"{prefix}distributions.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    paths["distributions"] = p
    return paths


def write_doc(
    spec: Any,
    table: Any,
    folder: str | Path,
    out: str | Path,
    *,
    command: str,
    intro: str = "",
    figures_dir: str | Path | None = None,
) -> Path:
    """A Markdown page (e.g. ``docs/suite.md``): how it was made, statistics, plots, cells.

    Raises:
        ItnnError: ``table`` holds no finished cell (the page would be empty).
    """
    if len(table) == 0:
        raise ItnnError(
            f"sweep {spec.name!r} has no finished cell of this code in {folder} "
            "(run it, or see Cell.key: cells another code computed are not shown); "
            f"{out} is left as it was"
        )
    out = Path(out)
    figures_dir = Path(figures_dir) if figures_dir else out.with_suffix("")
    paths = plot_cases(table, folder, figures_dir)
    rel = lambda p: Path(p).resolve().relative_to(out.parent.resolve()).as_posix()  # noqa: E731
    wall = float(np.nansum([_num(v) for v in table["wall_time"]]))
    iters = sorted({int(v) for v in table["iterations"]})
    lines = [
        f"# {spec.description or spec.name}",
        "",
        intro,
        "",
        "Made by",
        "",
        f"    {command}",
        "",
        f"({len(table)} cells of {len(spec.cells)}, {', '.join(map(str, iters))} trials per "
        f"learning cell, {wall / 60:.0f} min of cell time in all; spec "
        f"`{Path(spec.source).name if spec.source else spec.name}`.)",
        "",
        "## Per case and controller",
        "",
        *_stats_table(case_statistics(table)),
        "",
        COLUMNS_NOTE,
        "",
        f"![distributions]({rel(paths['distributions'])})",
        "",
        "## Error decay, every cell of a case in one figure",
        "",
    ]
    for case, p in paths.items():
        if case != "distributions":
            lines += [f"![{case}]({rel(p)})", ""]
    lines += ["## Every cell", "", *_cells_table(table), ""]
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines))
    return out
