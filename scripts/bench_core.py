"""Benchmark of the algorithm core (not a test): batched update and one control step.

Targets (issue "The paper's controller as an exact, tested library"):
the batched update for N = 2000, n = 6 under 20 ms at L = 1, and one control
step with the modification under 100 µs for n = 6. Issue "Speed": one control
step ≤ 15 µs for n = 6, L = 1 on the compiled kernel (core/kernel/); the
``*_kernel`` / ``*_numpy`` keys time it against the numpy reference for n = 6
and n = 7, from zero weights (Ĝ = 0) and from trained-like weights (Ĝ with
singular values 2 … 0.02, the modification active in some directions).

    python scripts/bench_core.py [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np

from itnn_mujoco.core.config import ControllerConfig
from itnn_mujoco.core.controller import IterativeNNController, TrackingProblem
from itnn_mujoco.core.identification import dead_zone_update
from itnn_mujoco.core.modification import modify
from itnn_mujoco.core.network import regressor


def best_of(fn, repeat: int, number: int) -> float:
    """Best mean CPU time per call (s) over ``repeat`` runs of ``number`` calls.

    The process's CPU time, not the wall clock: on a machine shared with other
    jobs they inflate the wall clock by preempting this process, hardly its CPU time.
    """
    best = np.inf
    for _ in range(repeat):
        t0 = time.process_time()
        for _ in range(number):
            fn()
        best = min(best, (time.process_time() - t0) / number)
    return best


def bench_update(N: int, n: int, L: int, rng) -> float:
    d = (n + 1) * L
    W = rng.normal(size=(N, d, n))
    F = np.broadcast_to(0.6 * np.eye(d), (N, d, d)).copy()
    Y = regressor(rng.normal(size=(N, L)), rng.normal(size=(N, n)))
    dz = rng.normal(size=(N, n))
    kw = dict(tau=0.01, eta=0.0, mu=0.0, epsilon=1e-3, alpha=1 + d * 0.6)
    return best_of(lambda: dead_zone_update(W, F, Y, dz, **kw), 5, 3 if L > 1 else 20)


def bench_modify(n: int, L: int, rng, near_zero: bool) -> float:
    d = (n + 1) * L
    W = 1e-3 * rng.normal(size=(d, n)) if near_zero else rng.normal(size=(d, n))
    F = 0.6 * np.eye(d)
    phi = rng.normal(size=L)
    return best_of(lambda: modify(W, F, phi, threshold=0.15, c=0.5, with_W_bar=False), 5, 2000)


def bench_act(n: int, N: int, kind: str, rng, *, kernel: bool = False, trained: bool = False):
    """One full control step of the controller (basis, modification, law (25)).

    ``kernel``: the compiled path (core/kernel/) instead of the numpy one.
    ``trained``: random weights with Ĝ of singular values 0.02 … 2 (about half
    below T: the modification active in some directions) instead of zero weights.
    """
    from itnn_mujoco.core.config import BasisConfig

    x_d = np.cumsum(rng.normal(size=(N + 1, n)) * 1e-3, axis=0)
    q_d, qd_d = x_d, np.gradient(x_d, axis=0)
    prob = TrackingProblem.for_robot(q_d, qd_d, 0.01, np.full(n, 10.0), u_max=np.ones(n))
    cfg = ControllerConfig(basis=BasisConfig(kind=kind, scale=(0.01, 0.1)))
    ctrl = IterativeNNController(prob, cfg, kernel=kernel)
    if trained:
        L = ctrl.basis.size
        U, _ = np.linalg.qr(rng.normal(size=(n, n)))
        V, _ = np.linalg.qr(rng.normal(size=(n, n)))
        G = U @ np.diag(np.geomspace(2.0, 0.02, n)) @ V.T
        W = ctrl.networks.W[5]
        W[:] = 0.1 * rng.normal(size=W.shape)
        for j in range(n):
            W[L + j * L, :] = G[:, j]
    ctrl.start_trial()
    x = prob.x_d[5] + 1e-3
    return best_of(lambda: ctrl.act(5, x), 5, 2000)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="also write the results to this file")
    ap.add_argument(
        "--sweep", action="store_true", help="also time the batched update against N and L (n = 6)"
    )
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    res = {
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "clock": "process CPU time",
        "update_ms_N2000_n6_L1": 1e3 * bench_update(2000, 6, 1, rng),
        "update_ms_N2000_n6_L13": 1e3 * bench_update(2000, 6, 13, rng),
        "modify_us_n6_L1_active": 1e6 * bench_modify(6, 1, rng, True),
        "modify_us_n6_L13_active": 1e6 * bench_modify(6, 13, rng, True),
        "modify_us_n6_L1_inactive": 1e6 * bench_modify(6, 1, rng, False),
        "control_step_us_n6_constant": 1e6 * bench_act(6, 500, "constant", rng),
        "control_step_us_n6_taylor": 1e6 * bench_act(6, 500, "taylor", rng),
    }
    for n in (6, 7):  # numpy reference and compiled kernel, zero and trained weights
        for kernel in (False, True):
            for trained in (False, True):
                key = f"control_step_us_n{n}_constant{'_trained' if trained else ''}"
                key += "_kernel" if kernel else "_numpy"
                res[key] = 1e6 * bench_act(n, 500, "constant", rng, kernel=kernel, trained=trained)
    width = max(map(len, res))
    for k, v in res.items():
        print(f"{k:<{width}}  {v:.1f}" if isinstance(v, float) else f"{k:<{width}}  {v}")
    if args.sweep:
        Ns, Ls = (250, 500, 1000, 2000), (1, 4, 13)
        sweep = {f"N{N}_L{L}": 1e3 * bench_update(N, 6, L, rng) for L in Ls for N in Ns}
        res["update_ms_sweep_n6"] = sweep
        print("\nbatched update (ms), n = 6, d = 7L:")
        print("| L \\ N | " + " | ".join(str(N) for N in Ns) + " |")
        print("|---" * (len(Ns) + 1) + "|")
        for L in Ls:
            print(f"| {L} | " + " | ".join(f"{sweep[f'N{N}_L{L}']:.1f}" for N in Ns) + " |")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=2)


if __name__ == "__main__":
    main()
