"""Reference controllers that validate the scene: the best a model-based law can do.

Both compute the arm's joint torques u (n,) at control instant k from the
measured (q, q̇) and the desired trajectory, held for τ (zero-order hold):

* :class:`ComputedTorque` — inverse dynamics of the exact model (contact-free
  copy, ``mj_inverse``) along a PD-corrected reference acceleration;
* :class:`PDGravity` — PD feedback plus the exact gravity torque.

The non-controlled degrees of freedom (fingers, box) are read from the
environment's current state, so the inverse dynamics sees the hand as it is.
"""

from __future__ import annotations

import mujoco
import numpy as np

from itnn_mujoco.testbed.environment import PickPlaceEnvironment

__all__ = ["ComputedTorque", "PDGravity", "run_reference"]


def _gains(value: float | np.ndarray, n: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(value, float), (n,)).copy()


class ComputedTorque:
    """Computed torque with the exact model.

    With e = q_d − q and the reference acceleration

        a = q̈_d(k + ½) + K_d (q̇_d(k) − q̇) + K_p (q_d(k) − q),

    the torque is the model's inverse dynamics

        u = M(q) a + h(q, q̇) − τ_passive(q̇) − τ_friction     (mj_inverse)

    on a copy of the model with contacts disabled (the stiff finger contacts
    make inverse dynamics through them meaningless), all other dofs at their
    measured state and zero acceleration. q̈_d(k + ½) = (q̈_d(k) + q̈_d(k+1))/2
    is the desired acceleration at the middle of the hold. The error then
    obeys ë + K_d ė + K_p e = (unmodelled: payload, finger contacts); choose
    K_p = ω², K_d = 2ζω with ω τ ≪ 1.

    Args:
        env: The environment (its contact-free model and current state).
        omega: rad/s, closed-loop natural frequency ω.
        zeta: damping ratio ζ.
    """

    def __init__(self, env: PickPlaceEnvironment, omega: float = 25.0, zeta: float = 1.0):
        self.env = env
        self.trajectory = env.trajectory
        n = env.n
        self.kp = _gains(omega**2, n)
        self.kd = _gains(2 * zeta * omega, n)
        self.model = env.contact_free_model()
        self.data = env.new_contact_free_data()
        self._qpos = env.index.qpos_adr
        self._dof = env.index.dof_adr
        tr = self.trajectory
        qdd = tr.qdd
        self._qdd_mid = np.vstack([(qdd[:-1] + qdd[1:]) / 2, qdd[-1:]])

    def torque(self, k: int, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """u (n,), N·m, at instant k from q (n,), q̇ (n,)."""
        tr = self.trajectory
        a = self._qdd_mid[k] + self.kd * (tr.qd[k] - qd) + self.kp * (tr.q[k] - q)
        d, src = self.data, self.env.data
        d.qpos[:] = src.qpos
        d.qvel[:] = src.qvel
        d.qpos[self._qpos] = q
        d.qvel[self._dof] = qd
        d.qacc[:] = 0.0
        d.qacc[self._dof] = a
        mujoco.mj_inverse(self.model, d)
        return d.qfrc_inverse[self._dof].copy()


class PDGravity:
    """PD feedback with exact gravity compensation.

        u = K_p (q_d(k) − q) + K_d (q̇_d(k) − q̇) + g(q)

    g(q) from the contact-free copy (``mj_rne`` with zero velocity and
    acceleration). The gains are per joint, scaled by the diagonal of the mass
    matrix at q_d(0) (armature included): K_p = ω² M_jj, K_d = 2ζω M_jj.

    Args:
        env: The environment.
        omega: rad/s, per-joint bandwidth ω.
        zeta: damping ratio ζ.
    """

    def __init__(self, env: PickPlaceEnvironment, omega: float = 20.0, zeta: float = 1.0):
        self.env = env
        self.trajectory = env.trajectory
        self.model = env.contact_free_model()
        self.data = env.new_contact_free_data()
        self._qpos = env.index.qpos_adr
        self._dof = env.index.dof_adr
        d = self.data
        d.qpos[self._qpos] = self.trajectory.q[0]
        mujoco.mj_forward(self.model, d)
        M = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, d, M)
        diag = np.diag(M)[self._dof]
        self.kp = omega**2 * diag
        self.kd = 2 * zeta * omega * diag
        self._g = np.zeros(self.model.nv)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """g(q) (n,), N·m, the torque that holds the arm still at q."""
        d = self.data
        d.qpos[:] = self.env.data.qpos
        d.qpos[self._qpos] = q
        d.qvel[:] = 0.0
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_comPos(self.model, d)
        mujoco.mj_rne(self.model, d, 0, self._g)
        return self._g[self._dof].copy()

    def torque(self, k: int, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """u (n,), N·m, at instant k from q (n,), q̇ (n,)."""
        tr = self.trajectory
        return self.kp * (tr.q[k] - q) + self.kd * (tr.qd[k] - qd) + self.gravity(q)


def run_reference(env: PickPlaceEnvironment, controller) -> dict[str, np.ndarray]:
    """One episode under ``controller``: every sample's q, q̇, applied torque, box position.

    Returns:
        ``q`` (N+1, n), ``qd`` (N+1, n), ``u`` (N, n) applied torques, ``box``
        (N+1, 3), ``tool`` (N+1, 3).
    """
    tr = env.trajectory
    N, n = tr.N, env.n
    q = np.zeros((N + 1, n))
    qd = np.zeros((N + 1, n))
    u = np.zeros((N, n))
    box = np.zeros((N + 1, 3))
    tool = np.zeros((N + 1, 3))
    env.reset()
    for k in range(N):
        q[k], qd[k] = env.joint_state()
        box[k] = env.box_position()
        tool[k] = env.tool_position()
        u[k] = env.step_torque(controller.torque(k, q[k], qd[k]))
    q[N], qd[N] = env.joint_state()
    box[N] = env.box_position()
    tool[N] = env.tool_position()
    return {"q": q, "qd": qd, "u": u, "box": box, "tool": tool}
