"""The benchmark floor the bench scripts compare against: torques replayed with bare mj_step.

Imported by ``scripts/bench_testbed.py`` and ``scripts/bench_trial.py`` (run
from the repository: ``python scripts/bench_trial.py``, whose folder is then
on the import path).
"""

from __future__ import annotations

import time

import mujoco
import numpy as np


def replay_raw(env, torques: np.ndarray) -> float:
    """Seconds to replay ``torques`` (N, n) from the environment's reset with ``mujoco.mj_step``.

    The arm's ctrl and the finger targets written by hand, τ/h physics steps
    per instant, nothing else.
    """
    env.reset()
    m, d, index = env.model, env.data, env.index
    fingers, nsub = env.task.finger_targets, env.spec.substeps
    t = time.perf_counter()
    for k in range(len(torques)):
        d.ctrl[index.actuator_ids] = torques[k]
        if fingers is not None:
            d.ctrl[index.finger_actuator_ids] = fingers[k]
        mujoco.mj_step(m, d, nsub)
    return time.perf_counter() - t
