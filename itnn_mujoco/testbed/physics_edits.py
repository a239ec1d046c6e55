"""What a disturbance changes in the simulation, on MuJoCo's model and data alone.

The environment applies the task's disturbances through these
(:meth:`~.environment.PickPlaceEnvironment.set_payload_mass`,
:meth:`~.environment.PickPlaceEnvironment.perturb_initial_state`): they take
the MuJoCo parts and addresses, check nothing about the task, and keep
everything they do not mean to change bit for bit.
"""

from __future__ import annotations

import mujoco
import numpy as np

__all__ = ["offset_joint_positions", "set_body_mass"]

_STATE = int(mujoco.mjtState.mjSTATE_INTEGRATION)


def set_body_mass(m: mujoco.MjModel, d: mujoco.MjData, body: int, mass: float) -> None:
    """Give ``body`` the mass ``mass`` (kg), its inertia scaled alike, keeping the state.

    Runs mj_setConst (it moves qpos to qpos0, so the integration state is
    saved and restored), then mj_forward.
    """
    scale = mass / float(m.body_mass[body])
    state = np.empty(mujoco.mj_stateSize(m, _STATE))
    mujoco.mj_getState(m, d, state, _STATE)
    m.body_mass[body] = mass
    m.body_inertia[body] *= scale
    mujoco.mj_setConst(m, d)
    mujoco.mj_setState(m, d, state, _STATE)
    mujoco.mj_forward(m, d)


def offset_joint_positions(
    m: mujoco.MjModel, d: mujoco.MjData, qpos_adr: np.ndarray, offset: np.ndarray
) -> None:
    """Add ``offset`` to ``qpos[qpos_adr]``; everything else stays (q̇, the other joints,
    the controls, the solver's warm start), then mj_forward makes the derived
    quantities (poses, contacts) match."""
    warm = d.qacc_warmstart.copy()
    d.qpos[qpos_adr] += offset
    mujoco.mj_forward(m, d)
    d.qacc_warmstart[:] = warm
