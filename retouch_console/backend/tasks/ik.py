"""Inverse kinematics of a site's pose by damped least squares (for scripted demonstrations).

Works on any compiled model that contains the arm: only kinematics are evaluated, on a private
MjData, so the caller's simulation is untouched. Positions [m], angles [rad].
"""

from __future__ import annotations

import mujoco
import numpy as np

from retouch_console.errors import RefusedError
from retouch_console.robot.config import RobotConfig


def rotation_error(current: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Axis-angle vector [rad] (3,) that rotates ``current`` onto ``target`` (world frame)."""
    quat_c, quat_t, quat_e = np.zeros(4), np.zeros(4), np.zeros(4)
    mujoco.mju_mat2Quat(quat_c, current.reshape(9))
    mujoco.mju_mat2Quat(quat_t, target.reshape(9))
    neg = np.zeros(4)
    mujoco.mju_negQuat(neg, quat_c)
    mujoco.mju_mulQuat(quat_e, quat_t, neg)
    vel = np.zeros(3)
    mujoco.mju_quat2Vel(vel, quat_e, 1.0)
    return vel


class SiteIK:
    """Solve joint angles that put ``site`` at a position and rotation.

    model: a compiled model containing the arm; site: the site's name; qpos_adr / dof_adr: the
    addresses of the joints IK may move (the arm's 7, not the gripper); lower / upper: their
    limits [rad].
    """

    def __init__(self, model: mujoco.MjModel, site: str, qpos_adr, dof_adr, lower, upper) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.site = model.site(site).id
        self.qpos_adr = np.asarray(qpos_adr)
        self.dof_adr = np.asarray(dof_adr)
        self.lower, self.upper = np.asarray(lower), np.asarray(upper)

    @classmethod
    def for_arm(cls, model: mujoco.MjModel, config: RobotConfig, site: str = "hand") -> SiteIK:
        """IK over the arm's joints: every controlled joint but the gripper, within its limits."""
        arm = [i for i in range(config.n_joints) if i != config.gripper_index]
        names = [config.joint_names[i] for i in arm]
        return cls(
            model,
            site,
            [model.joint(n).qposadr[0] for n in names],
            [model.joint(n).dofadr[0] for n in names],
            config.lower[arm],
            config.upper[arm],
        )

    def pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The site's position [m] and rotation matrix at joint angles ``q`` [rad]."""
        self.data.qpos[self.qpos_adr] = q
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)  # the Jacobian needs the subtree centres
        return self.data.site_xpos[self.site].copy(), self.data.site_xmat[self.site].reshape(3, 3).copy()

    def solve(
        self,
        position: np.ndarray,
        rotation: np.ndarray,
        seed: np.ndarray,
        *,
        tolerance: float = 1e-5,
        iterations: int = 300,
        damping: float = 1e-5,
        posture_weight: float = 0.05,
        strict: bool = True,
    ) -> np.ndarray:
        """Joint angles [rad] reaching the pose (position within ``tolerance`` [m]), near ``seed``.

        Raises :class:`RefusedError` when the pose is out of reach within the limits (``strict``;
        otherwise the closest angles found are returned).
        """
        q = np.clip(np.asarray(seed, dtype=float).copy(), self.lower, self.upper)
        nv = self.model.nv
        jacp, jacr = np.zeros((3, nv)), np.zeros((3, nv))
        for _ in range(iterations):
            pos, rot = self.pose(q)
            err = np.concatenate([position - pos, 0.2 * rotation_error(rot, rotation)])
            if np.linalg.norm(err[:3]) < tolerance and np.linalg.norm(err[3:]) < 0.2 * 1e-4:
                return q
            mujoco.mj_jacSite(self.model, self.data, jacp, jacr, self.site)
            jac = np.vstack([jacp[:, self.dof_adr], 0.2 * jacr[:, self.dof_adr]])
            # Damped pseudo-inverse for the pose; the seed posture only in the null space.
            pinv = jac.T @ np.linalg.inv(jac @ jac.T + damping * np.eye(6))
            step = pinv @ err + (np.eye(len(q)) - pinv @ jac) @ (posture_weight * (seed - q))
            q = np.clip(q + np.clip(step, -0.2, 0.2), self.lower, self.upper)
        pos, rot = self.pose(q)
        miss = np.linalg.norm(position - pos)
        if strict and (miss > 1e-3 or np.linalg.norm(rotation_error(rot, rotation)) > 1e-2):
            raise RefusedError(
                f"pose out of reach: {miss * 1000:.1f} mm from {np.round(position, 3).tolist()}"
            )
        return q
