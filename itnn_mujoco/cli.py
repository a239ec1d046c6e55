"""The ``itnn`` command line.

    itnn train [TASK.toml] [--iterations N] [--scheme tuned|paper] [--name NAME]
               [--set controller.c=0.4 ...] [--resume runs/NAME]
    itnn eval runs/NAME
    itnn compare [TASK.toml] [--iterations N]
    itnn demo                      (the synthetic plant, no MuJoCo)

Bad input (a task file, an option, a checkpoint) prints one message naming
the file, the key, the value and what was expected, and exits with 2; a
failure of the program exits with 1; Ctrl-C exits with 130 after saving what
the finished trials produced.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import sys
import tomllib
from pathlib import Path
from typing import Any

from itnn_mujoco.errors import EXIT_BAD_INPUT, ConfigError, ItnnError

__all__ = ["main"]

EXIT_INTERRUPTED = 130


def _parse_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_overrides(task: Any, overrides: list[str]) -> Any:
    """``key.sub=value`` overrides of a task, validated like the task file."""
    if not overrides:
        return task
    from itnn_mujoco.task import task_from_mapping

    data = task.to_mapping()
    for item in overrides:
        if "=" not in item:
            raise ConfigError("--set", item, "KEY=VALUE, e.g. controller.c=0.4")
        key, value = item.split("=", 1)
        parts = key.strip().split(".")
        node = data
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ConfigError(f"--set {key}", value, "a key inside a table")
        node[parts[-1]] = _parse_value(value.strip())
    src = f"{task.source} with --set {' '.join(overrides)}" if task.source else "--set"
    return task_from_mapping(data, source=src)


def _controller_config(task: Any, scheme: str) -> Any:
    cfg = task.controller
    if scheme == "paper":
        from itnn_mujoco.config import ControllerConfig

        cfg = ControllerConfig.paper(
            **{
                k: getattr(cfg, k)
                for k in (
                    "gamma",
                    "c",
                    "threshold",
                    "eta",
                    "mu",
                    "epsilon",
                    "gain",
                    "Lambda",
                    "modification",
                    "basis",
                    "segments",
                )
            }
        )
    return cfg


def _print_summary(summary: dict, run_dir: Path | None) -> None:
    rows = [
        ("iterations", summary["iterations"]),
        ("converged_iteration", summary["converged_iteration"]),
        ("final RMS joint error (rad)", summary["final_rms_joint_error_rad"]),
        ("final max joint error (rad)", summary["final_max_joint_error_rad"]),
        ("final tool error (m)", summary["final_tool_error_m"]),
        ("box-to-target error (m)", summary["box_to_target_error_m"]),
        ("peak torque ratio", summary["peak_torque_ratio"]),
        ("faults", summary["faults"]),
        ("wall time (s)", summary["wall_time_s"]),
        ("simulated time (s)", summary["simulated_time_s"]),
    ]
    width = max(len(r[0]) for r in rows)
    for name, value in rows:
        if isinstance(value, float):
            value = f"{value:.4g}"
        print(f"  {name:<{width}}  {value}")
    if run_dir is not None:
        print(f"  run folder: {run_dir}  (open {run_dir / 'recording.rrd'} with `rerun`)")


def cmd_train(args: argparse.Namespace) -> int:
    from itnn_mujoco.runner import RunSettings, train
    from itnn_mujoco.task import load_task, task_from_mapping

    if args.resume:
        run_dir = Path(args.resume)
        from itnn_mujoco.checkpoint import load_checkpoint

        _, meta = load_checkpoint(run_dir / "checkpoint.npz")
        task = task_from_mapping(meta["task_spec"], source=meta.get("task_source"))
        settings = RunSettings(**meta["settings"])
        if args.iterations is not None:
            settings = RunSettings(**{**meta["settings"], "iterations": args.iterations})
        from itnn_mujoco.config import ControllerConfig

        cfg = ControllerConfig.from_mapping(meta["config"], source=run_dir / "checkpoint.npz")
    else:
        task = apply_overrides(load_task(args.task), args.set or [])
        settings = RunSettings(
            iterations=args.iterations if args.iterations is not None else 150,
            scheme=args.scheme,
            seed=args.seed,
            record=not args.no_record,
            record_every=args.record_every,
        )
        cfg = _controller_config(task, args.scheme)
        stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
        name = args.name or f"{task.name}-{args.scheme}-{stamp}"
        run_dir = Path(args.runs) / name
        if (run_dir / "checkpoint.npz").exists() and not args.overwrite:
            raise ConfigError(
                "--name",
                name,
                f"a new run name ({run_dir} exists: use "
                f"--resume {run_dir} to continue it, or --overwrite)",
            )
    print(
        f"itnn train: task {task.name} ({task.source}), scheme {settings.scheme}, "
        f"{settings.iterations} trials -> {run_dir}"
    )
    try:
        result = train(
            task, cfg, settings, run_dir=run_dir, resume=bool(args.resume), progress=not args.quiet
        )
    except KeyboardInterrupt:
        print(
            f"\ninterrupted: the finished trials are saved in {run_dir}; continue with "
            f"`itnn train --resume {run_dir}`",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    summary = json.loads((run_dir / "summary.json").read_text())
    _print_summary(summary, run_dir)
    del result
    return 0


def cmd_eval(args: argparse.Namespace) -> int:
    from itnn_mujoco.checkpoint import load_checkpoint
    from itnn_mujoco.config import ControllerConfig
    from itnn_mujoco.environment import make_environment
    from itnn_mujoco.runner import make_controller, run_trial
    from itnn_mujoco.task import task_from_mapping

    run_dir = Path(args.run)
    arrays, meta = load_checkpoint(run_dir / "checkpoint.npz")
    task = task_from_mapping(meta["task_spec"], source=meta.get("task_source"))
    cfg = ControllerConfig.from_mapping(meta["config"], source=run_dir / "checkpoint.npz")
    env = make_environment(task)
    ctrl = make_controller(env, cfg)
    ctrl.load_state_dict(arrays)
    _, rec, _ = run_trial(env, ctrl, learn=False)
    doc = rec.to_mapping()
    doc["trained_iterations"] = int(arrays["iteration"])
    if args.json:
        print(json.dumps(doc, indent=2))
    else:
        print(f"itnn eval: {task.name}, networks after {doc['trained_iterations']} trials, frozen")
        for key in (
            "reached",
            "full",
            "rms_joint_error",
            "max_joint_error",
            "tool_error",
            "box_error",
            "peak_torque_ratio",
            "saturated",
            "fault",
        ):
            v = doc[key]
            print(f"  {key:<18} {v:.4g}" if isinstance(v, float) else f"  {key:<18} {v}")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    from itnn_mujoco.config import ControllerConfig, SegmentConfig
    from itnn_mujoco.controller import IterativeNNController
    from itnn_mujoco.synthetic import SyntheticPlant, run_trial

    plant = SyntheticPlant(n=2, N=200)
    seg = SegmentConfig(omega=0.2, omega_d=0.01)
    for scheme, cfg in (
        ("paper", ControllerConfig.paper(gamma=4.0, threshold=0.2, segments=seg)),
        (
            "tuned",
            ControllerConfig(gamma=4.0, threshold=0.2, init="neighbour", window=2, segments=seg),
        ),
    ):
        ctrl = IterativeNNController(plant.problem(), cfg)
        reports = [run_trial(plant, ctrl) for _ in range(args.iterations)]
        conv = next(
            (r.iteration for r in reports if any(e.kind == "converged" for e in r.events)), None
        )
        print(
            f"{scheme}: first full horizon within Ω_D at trial {conv}; final max error "
            f"{reports[-1].max_error:.3g} (reached {reports[-1].reached}/{plant.N})"
        )
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="itnn", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)

    t = sub.add_parser("train", help="train from zero weights (default: the Jaco pick-and-place)")
    t.add_argument("task", nargs="?", help="task file (TOML) or shipped task name")
    t.add_argument("--iterations", type=int, help="number of trials (default 150)")
    t.add_argument(
        "--scheme",
        choices=("tuned", "paper"),
        default="tuned",
        help="tuned defaults or the paper's plain scheme",
    )
    t.add_argument("--name", help="run folder name (default: TASK-SCHEME-TIME)")
    t.add_argument("--runs", default="runs", help="folder of run folders (default: runs)")
    t.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a task setting, e.g. controller.c=0.4 (repeatable)",
    )
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--resume", metavar="RUN_DIR", help="continue a run bit-for-bit")
    t.add_argument("--no-record", action="store_true", help="no Rerun recording")
    t.add_argument(
        "--record-every",
        type=int,
        default=10,
        help="record every m-th trial in full (and the first and last)",
    )
    t.add_argument("--overwrite", action="store_true", help="replace an existing run folder")
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    t.set_defaults(func=cmd_train)

    e = sub.add_parser("eval", help="one trial with the learned networks frozen")
    e.add_argument("run", help="run folder (runs/NAME)")
    e.add_argument("--json", action="store_true", help="print the figures as JSON")
    e.set_defaults(func=cmd_eval)

    d = sub.add_parser("demo", help="the synthetic 2-state plant: paper vs tuned scheme")
    d.add_argument("--iterations", type=int, default=60)
    d.set_defaults(func=cmd_demo)

    try:
        from itnn_mujoco.comparison import add_compare_parser
    except ImportError:
        pass
    else:
        add_compare_parser(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    parser = build_parser()
    args = parser.parse_args(argv)
    for name in ("iterations", "record_every"):
        v = getattr(args, name, None)
        if v is not None and v < 1:
            parser.error(f"--{name.replace('_', '-')} {v}: expected an integer ≥ 1")
    try:
        return int(args.func(args) or 0)
    except ItnnError as exc:
        print(f"itnn {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("\ninterrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
