"""The arm's own model, for the controllers that are given one (:class:`~.plant.ModelAccess`).

The NN controller never sees this: it is what computed torque (inverse
dynamics), PD + gravity (g(q)) and the baselines' gain scaling (the inertia
diag M(q_d(0))) know of the plant. Inverse dynamics and gravity use a copy
of the model with contacts disabled (``mj_inverse`` through the Jaco's stiff
finger contacts gives meaningless torques), every non-controlled degree of
freedom (fingers, box) at the simulation's current state.

It is built from the environment's parts (model, data, joint addresses, the
planned trajectory and its reset), not from the environment, so this module
does not import the environment it serves.
"""

from __future__ import annotations

import copy
from collections.abc import Callable

import mujoco
import numpy as np

from itnn_mujoco.testbed.scene import SceneIndex
from itnn_mujoco.testbed.trajectory import Trajectory

__all__ = ["ArmModel"]


class ArmModel:
    """Model access of a :class:`~itnn_mujoco.testbed.environment.PickPlaceEnvironment`.

    Args:
        model: the simulated model (its payload may change: :meth:`set_body_mass`).
        data: the simulation's data (the current state everything here starts from).
        index: where the controlled joints are in ``model``.
        trajectory: the planned motion (for :meth:`planned_torque`).
        reset: the environment's identical reset (for the figures taken at q_d(0)).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        index: SceneIndex,
        trajectory: Trajectory,
        reset: Callable[[], object],
    ) -> None:
        self._m, self._d = model, data
        self._trajectory, self._reset = trajectory, reset
        cf = copy.deepcopy(model)
        cf.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        self.contact_free = cf
        self._inv = mujoco.MjData(cf)  # for inverse dynamics
        self._grav = mujoco.MjData(cf)  # for g(q)
        self._g = np.zeros(cf.nv)
        self._M = np.zeros((model.nv, model.nv))
        self._at = mujoco.MjData(model)  # for M at a given q
        self._qpos = index.qpos_adr
        self._dof = index.dof_adr

    def mass_matrix(self) -> np.ndarray:
        """M(q) (n, n) of the controlled joints at the current state (armature included)."""
        mujoco.mj_fullM(self._m, self._d, self._M)
        return self._M[np.ix_(self._dof, self._dof)].copy()

    def mass_matrix_at(self, q: np.ndarray) -> np.ndarray:
        """M(q) (n, n) of the controlled joints at joint positions q (n,), every other
        degree of freedom (fingers, box) where the simulation has it now."""
        m, d = self._m, self._at
        d.qpos[:] = self._d.qpos
        d.qpos[self._qpos] = q
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, self._M)
        return self._M[np.ix_(self._dof, self._dof)].copy()

    def bias_forces(self) -> np.ndarray:
        """h(q, q̇) (n,), N·m: Coriolis, centrifugal and gravity forces (qfrc_bias)."""
        return self._d.qfrc_bias[self._dof].copy()

    def joint_inertia(self) -> np.ndarray:
        """m_j (n,), kg·m²: diagonal of M(q_d(0)) at the identical reset (armature included).

        Resets the environment.
        """
        self._reset()
        return np.diag(self.mass_matrix()).copy()

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """g(q) (n,), N·m (``mj_rne`` with zero velocity and acceleration)."""
        d = self._grav
        d.qpos[:] = self._d.qpos
        d.qpos[self._qpos] = q
        d.qvel[:] = 0.0
        mujoco.mj_kinematics(self.contact_free, d)
        mujoco.mj_comPos(self.contact_free, d)
        mujoco.mj_rne(self.contact_free, d, 0, self._g)
        return self._g[self._dof].copy()

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """u (n,), N·m: ``mj_inverse`` on the contact-free copy, other dofs at rest acceleration."""
        d, src = self._inv, self._d
        d.qpos[:] = src.qpos
        d.qvel[:] = src.qvel
        d.qpos[self._qpos] = q
        d.qvel[self._dof] = qd
        d.qacc[:] = 0.0
        d.qacc[self._dof] = qdd
        mujoco.mj_inverse(self.contact_free, d)
        return d.qfrc_inverse[self._dof].copy()

    def planned_torque(self) -> np.ndarray:
        """u_d (N+1, n), N·m: the contact-free inverse dynamics of the planned motion
        (q_d, q̇_d, q̈_d), every other degree of freedom (fingers, box) at the reset state.

        A free payload is not carried by the contact-free copy, so this is a lower bound
        on what the motion asks of the motors while it holds one. Resets the environment.
        """
        self._reset()
        traj = self._trajectory
        return np.array(
            [self.inverse_dynamics(traj.q[k], traj.qd[k], traj.qdd[k]) for k in range(traj.N + 1)]
        )

    def set_body_mass(self, body: int, mass: float, inertia: np.ndarray) -> None:
        """Follow a payload change of the simulated model (mass kg, inertia kg·m²)."""
        cf = self.contact_free
        cf.body_mass[body] = mass
        cf.body_inertia[body] = inertia
        mujoco.mj_setConst(cf, mujoco.MjData(cf))
