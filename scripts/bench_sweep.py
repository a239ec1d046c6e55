"""Parallel efficiency of the sweep engine: the same 8 cells serially and on 2 Ray workers.

Runs 8 cells (the two-link arm, tuned and paper scheme, 4 seeds, ``--iterations``
trials each) once with ``workers = 1`` (in this process, no Ray) and once on a
fresh local Ray instance with 2 workers, each into its own empty folder, and
prints both wall times, the ratio (target ≤ 0.6) and the Ray start-up time
(``ray.init`` until the first task can run), which the 2-worker time includes.
The rows of both runs are checked equal (all but wall time).

    python scripts/bench_sweep.py [--iterations 150] [--workers 2] [--task two_link]

``--task`` sets the cells' task: the two-link arm's cells are short (seconds),
so Ray's fixed costs (start-up, each worker importing MuJoCo and loading the
compiled kernel) weigh more than on the Jaco's (tens of seconds each).

The machine's other load counts: the script prints the machine (CPU model,
cores) and its load average before and after; on a shared machine run it when
it is quiet, and read the ratio, not the seconds.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from itnn_mujoco.studies.engine import run_sweep
from itnn_mujoco.studies.sweep import expand

SPEC = {
    "name": "bench",
    "seeds": [0, 1, 2, 3],
    "controllers": ["tuned", "paper"],
    "cases": [{"name": "two_link", "task": "two_link"}],
}


def _rows(folder: Path) -> dict:
    out = {}
    for p in sorted((folder / "cells").glob("*.json")):
        row = json.loads(p.read_text())
        row.pop("wall_time")
        row.pop("node", None)  # where it ran: None serially, a Ray node id on Ray
        out[p.name] = row
    return out


def machine() -> str:
    """CPU model and core count, as this machine reports them."""
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} cores, {platform.system()} {platform.release()}"


def load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"{one:.2f} {five:.2f} {fifteen:.2f}"


def ray_startup(workers: int) -> float:
    """Seconds from starting a local Ray instance, as the sweep does (its own token,
    nothing written to ~/.ray), to the first finished no-op task (then shut down)."""
    import ray

    from itnn_mujoco.studies.engine import _ray_session

    t0 = time.perf_counter()
    with _ray_session(workers, None):
        ray.get(ray.remote(num_cpus=1)(lambda: None).remote())
        dt = time.perf_counter() - t0
    return dt


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=150)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--task", default="two_link", help="the cells' task (default two_link)")
    args = ap.parse_args(argv)
    case = {"name": args.task, "task": args.task}
    spec = expand(dict(SPEC, iterations=args.iterations, cases=[case]))
    assert len(spec.cells) == 8
    print(f"machine: {machine()}")
    print(f"load average (1, 5, 15 min) before: {load()}", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        t0 = time.perf_counter()
        run_sweep(spec, root=tmp / "serial", workers=1, progress=False)
        serial = time.perf_counter() - t0
        t0 = time.perf_counter()
        run_sweep(spec, root=tmp / "ray", workers=args.workers, progress=False)
        parallel = time.perf_counter() - t0
        same = _rows(tmp / "serial" / "bench") == _rows(tmp / "ray" / "bench")
    startup = ray_startup(args.workers)
    print(f"8 cells ({args.task}, tuned + paper, 4 seeds, {args.iterations} trials each)")
    print(f"  serial (1 process, no Ray):          {serial:7.1f} s")
    print(f"  Ray, {args.workers} workers (start-up included): {parallel:7.1f} s")
    print(f"  ratio:                               {parallel / serial:7.2f}  (target ≤ 0.6)")
    print(f"  Ray start-up (init to first task):   {startup:7.1f} s (measured apart)")
    print(f"  rows identical (all but wall time):  {same}")
    print(f"load average (1, 5, 15 min) after:  {load()}")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
