"""The operator's hand in the simulation: a spring-damper that pulls a simulated arm's hand.

A target pose of the gripper (position, optionally orientation) and a gripper command (0 open ..
1 closed) come from a live target (the console's drag handle) or from a :class:`WaypointScript`
(time-parameterized waypoints). Each tick the hand computes a bounded force and torque from the
pose error and the hand site's velocity and adds them to the arm as an external wrench (and a
joint-space spring on the gripper joint). The controllers never see the hand: only its effect,
through their observers, as they would see a human. Gains: [virtual_hand] in robot.toml.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from retouch_console.backend.plants.sim_arm import SimArm
from retouch_console.errors import ConfigError
from retouch_console.robot.config import HandGains


def _unit_quat(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    norm = np.linalg.norm(q)
    if q.shape != (4,) or not np.isfinite(norm) or norm < 1e-9:
        raise ConfigError("a hand orientation must be a non-zero quaternion (w, x, y, z)")
    return q / norm


def slerp(q0: np.ndarray, q1: np.ndarray, s: float) -> np.ndarray:
    """Spherical interpolation between unit quaternions (w, x, y, z), 0 <= s <= 1."""
    dot = float(np.dot(q0, q1))
    if dot < 0.0:  # the shorter way round
        q1, dot = -q1, -dot
    if dot > 0.9995:
        q = q0 + s * (q1 - q0)
        return q / np.linalg.norm(q)
    theta = math.acos(dot)
    return (math.sin((1 - s) * theta) * q0 + math.sin(s * theta) * q1) / math.sin(theta)


def min_jerk(s: float) -> float:
    """Minimum-jerk blend 0 -> 1 over s in [0, 1] (zero velocity and acceleration at both ends)."""
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


@dataclass(frozen=True)
class HandTarget:
    """position [m] (3,), world frame; rotation: quaternion (w, x, y, z) or None (orientation
    free); gripper: 0 open .. 1 closed, or None (gripper free)."""

    position: np.ndarray
    rotation: np.ndarray | None = None
    gripper: float | None = None


class WaypointScript:
    """Time-parameterized hand targets: waypoint k is reached at ``times[k]`` [s] (increasing).

    Between waypoints the target moves by a minimum-jerk blend (positions; quaternions by slerp;
    the gripper linearly in the blend); before the first time it is the first waypoint, after
    the last the last. positions (K, 3) [m]; rotations (K, 4) or None; grippers (K,) or None.
    """

    def __init__(
        self,
        times: np.ndarray,
        positions: np.ndarray,
        rotations: np.ndarray | None = None,
        grippers: np.ndarray | None = None,
    ) -> None:
        self.times = np.asarray(times, dtype=float)
        self.positions = np.asarray(positions, dtype=float)
        k = self.times.shape[0]
        if self.times.ndim != 1 or k == 0 or np.any(np.diff(self.times) <= 0):
            raise ConfigError("a hand script needs increasing waypoint times")
        if self.positions.shape != (k, 3) or not np.all(np.isfinite(self.positions)):
            raise ConfigError(f"a hand script needs {k} finite 3D positions")
        self.rotations = None if rotations is None else np.array([_unit_quat(q) for q in rotations])
        if self.rotations is not None and self.rotations.shape != (k, 4):
            raise ConfigError(f"a hand script needs {k} quaternions")
        self.grippers = None if grippers is None else np.clip(np.asarray(grippers, dtype=float), 0.0, 1.0)
        if self.grippers is not None and self.grippers.shape != (k,):
            raise ConfigError(f"a hand script needs {k} gripper commands")

    @property
    def duration(self) -> float:
        """Time of the last waypoint [s]."""
        return float(self.times[-1])

    def at(self, t: float) -> HandTarget:
        """The target at script time t [s]."""
        i = int(np.searchsorted(self.times, t, side="right"))
        if i == 0 or i == len(self.times):
            j = 0 if i == 0 else len(self.times) - 1
            return HandTarget(
                self.positions[j],
                None if self.rotations is None else self.rotations[j],
                None if self.grippers is None else float(self.grippers[j]),
            )
        t0, t1 = self.times[i - 1], self.times[i]
        s = min_jerk((t - t0) / (t1 - t0))
        position = self.positions[i - 1] + s * (self.positions[i] - self.positions[i - 1])
        rotation = None if self.rotations is None else slerp(self.rotations[i - 1], self.rotations[i], s)
        gripper = None
        if self.grippers is not None:
            gripper = float(self.grippers[i - 1] + s * (self.grippers[i] - self.grippers[i - 1]))
        return HandTarget(position, rotation, gripper)


class VirtualHand:
    """A hand acting on one :class:`SimArm` (registers itself as the arm's hook).

    The hand holds nothing until given a target (:meth:`set_target`) or a script
    (:meth:`follow`); :meth:`release` lets go. ``force`` [N] and ``torque`` [N·m] are the
    wrench it applied at the last tick, ``joint_torque`` [N·m] (n_joints,) the same wrench as
    joint torques (Jᵀ·wrench, plus the gripper spring): what the arm's reaction force observers
    should see, with the opposite sign (τ_res = −h). All three are made when read (the loop's
    ticks never read them).
    """

    def __init__(self, arm: SimArm, gains: HandGains | None = None) -> None:
        self.arm = arm
        self.gains = gains or arm.config.virtual_hand
        self.target: HandTarget | None = None
        self.script: WaypointScript | None = None
        self._script_start = 0.0
        # The last tick's wrench on floats (fx, fy, fz, mx, my, mz) [N, N·m] and gripper torque [N·m].
        self._wrench: tuple[float, ...] = (0.0,) * 6
        self._gripper = 0.0
        self._pushed = False  # the last tick pushed (its Jacobian is in self._jacobian)
        self._error_quat = np.zeros(4)
        self._rotvec = np.zeros(3)
        self._current_quat = np.zeros(4)
        # The hook runs every tick of the loop: its buffers and views into MjData are made once.
        data = arm.data
        self._jacp = np.zeros((3, arm.model.nv))
        self._jacr = np.zeros((3, arm.model.nv))
        self._jacobian = np.zeros((6, arm.n_joints))
        adr = arm.dof_adr  # the controlled joints' dofs: a slice when contiguous (cheaper to index)
        contiguous = np.array_equal(adr, np.arange(adr[0], adr[0] + len(adr)))
        self._dofs = slice(int(adr[0]), int(adr[0]) + len(adr)) if contiguous else adr
        # views when contiguous, else None (indexed at every tick)
        self._jacp_dofs = self._jacp[:, self._dofs] if contiguous else None
        self._jacr_dofs = self._jacr[:, self._dofs] if contiguous else None
        self._qvel_dofs = data.qvel[self._dofs] if contiguous else None
        self._qpos, self._qvel = data.qpos, data.qvel
        self._site_xpos = data.site_xpos[arm.hand_site]  # (3,) view
        self._site_xmat = data.site_xmat[arm.hand_site]  # (9,) view
        self._gripper_qpos, self._gripper_dof = int(arm.qpos_adr[-1]), int(arm.dof_adr[-1])
        self._gripper_force = np.zeros(arm.n_joints)
        arm.add_hook(self._push)

    @property
    def force(self) -> np.ndarray:
        """The force [N] (3,) the hand applied at the last tick (world frame)."""
        return np.array(self._wrench[:3])

    @property
    def torque(self) -> np.ndarray:
        """The torque [N·m] (3,) the hand applied at the last tick (world frame)."""
        return np.array(self._wrench[3:])

    @property
    def joint_torque(self) -> np.ndarray:
        """The last tick's wrench as joint torques [N·m] (n_joints,): Jᵀ·wrench, plus the gripper's."""
        if not self._pushed:
            return np.zeros(self.arm.n_joints)
        joint_torque = self._jacobian.T @ np.array(self._wrench)
        joint_torque[-1] += self._gripper
        return joint_torque

    # ------------------------------------------------------------------ targets

    def set_target(
        self,
        position: np.ndarray,
        rotation: np.ndarray | None = None,
        gripper: float | None = None,
    ) -> None:
        """Hold the hand at a pose: position [m] (3,), quaternion (w, x, y, z) or None, gripper 0..1."""
        position = np.asarray(position, dtype=float)
        if position.shape != (3,) or not np.all(np.isfinite(position)):
            raise ConfigError("a hand target needs a finite 3D position")
        if gripper is not None and not (math.isfinite(gripper) and 0.0 <= gripper <= 1.0):
            raise ConfigError("a gripper command must be between 0 (open) and 1 (closed)")
        self.script = None
        self.target = HandTarget(position, None if rotation is None else _unit_quat(rotation), gripper)

    def follow(self, script: WaypointScript, start_time: float | None = None) -> None:
        """Follow a script; its time 0 is the arm's simulated time ``start_time`` [s] (None = now)."""
        self.script = script
        self._script_start = self.arm.time if start_time is None else start_time
        self.target = script.at(0.0)

    def release(self) -> None:
        """Let go of the arm (no force, no torque)."""
        self.script = None
        self.target = None

    @property
    def script_done(self) -> bool:
        """True once a followed script has passed its last waypoint."""
        return self.script is not None and self.arm.time - self._script_start >= self.script.duration

    def hold_here(self, gripper: float | None = None) -> None:
        """Target the hand's current pose (grab the arm where it is)."""
        position, rotation = self.arm.hand_pose()
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, rotation.ravel())
        self.set_target(position, quat, gripper)

    # ------------------------------------------------------------------ the push

    def wrench(self, target: HandTarget, jacobian: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """Force [N], torque [N·m] at the hand and gripper torque [N·m] for a target, now.

        jacobian: the arm's :meth:`SimArm.hand_jacobian` at this state (6, n_joints).
        """
        fx, fy, fz, mx, my, mz, gripper = self._wrench_values(target, jacobian)
        return np.array((fx, fy, fz)), np.array((mx, my, mz)), gripper

    def _wrench_values(self, target: HandTarget, jacobian: np.ndarray) -> tuple[float, ...]:
        """:meth:`wrench` as floats: fx, fy, fz [N], mx, my, mz [N·m], gripper [N·m]."""
        # On Python floats: a dozen numpy calls on 3-vectors cost more than the physics step.
        g = self.gains
        qvel = self._qvel_dofs if self._qvel_dofs is not None else self._qvel[self._dofs]
        vx, vy, vz, wx, wy, wz = (jacobian @ qvel).tolist()
        px, py, pz = self._site_xpos.tolist()
        tx, ty, tz = target.position.tolist()
        k, d = g.stiffness, g.damping
        fx, fy, fz = k * (tx - px) - d * vx, k * (ty - py) - d * vy, k * (tz - pz) - d * vz
        norm = math.sqrt(fx * fx + fy * fy + fz * fz)
        if norm > g.max_force:
            scale = g.max_force / norm
            fx, fy, fz = fx * scale, fy * scale, fz * scale
        if target.rotation is None:
            mx = my = mz = 0.0
        else:
            mujoco.mju_mat2Quat(self._current_quat, self._site_xmat)
            mujoco.mju_negQuat(self._error_quat, self._current_quat)
            mujoco.mju_mulQuat(self._error_quat, target.rotation, self._error_quat)
            mujoco.mju_quat2Vel(self._rotvec, self._error_quat, 1.0)
            rx, ry, rz = self._rotvec.tolist()
            k, d = g.rotation_stiffness, g.rotation_damping
            mx, my, mz = k * rx - d * wx, k * ry - d * wy, k * rz - d * wz
            norm = math.sqrt(mx * mx + my * my + mz * mz)
            if norm > g.max_torque:
                scale = g.max_torque / norm
                mx, my, mz = mx * scale, my * scale, mz * scale
        gripper = 0.0
        if target.gripper is not None:
            goal = g.gripper_open + target.gripper * (g.gripper_closed - g.gripper_open)
            angle, speed = float(self._qpos[self._gripper_qpos]), float(self._qvel[self._gripper_dof])
            gripper = g.gripper_stiffness * (goal - angle) - g.gripper_damping * speed
            gripper = min(max(gripper, -g.max_torque), g.max_torque)
        return fx, fy, fz, mx, my, mz, gripper

    def _hand_jacobian(self) -> np.ndarray:
        """:meth:`SimArm.hand_jacobian` into this hand's own buffer (valid until the next call)."""
        arm = self.arm
        mujoco.mj_jacSite(arm.model, arm.data, self._jacp, self._jacr, arm.hand_site)
        jacobian = self._jacobian
        if self._jacp_dofs is not None:
            jacobian[:3] = self._jacp_dofs
            jacobian[3:] = self._jacr_dofs
        else:
            jacobian[:3] = self._jacp[:, self._dofs]
            jacobian[3:] = self._jacr[:, self._dofs]
        return jacobian

    def _push(self, arm: SimArm) -> None:
        if self.script is not None:
            self.target = self.script.at(arm.time - self._script_start)
        target = self.target
        if target is None:
            if self._pushed:
                self._wrench, self._gripper, self._pushed = (0.0,) * 6, 0.0, False
            return
        wrench = self._wrench_values(target, self._hand_jacobian())
        arm.add_hand_wrench_values(*wrench[:6])
        gripper = wrench[6]
        if gripper:
            self._gripper_force[-1] = gripper
            arm.add_joint_force(self._gripper_force)
        self._wrench, self._gripper, self._pushed = wrench[:6], gripper, True


_NO_TORQUE = np.zeros(3)
_NO_TORQUE.flags.writeable = False


class HandPush:
    """A scripted push: a world-frame force [N] (3,) on an arm's hand between t0 and t1 [s].

    The force ramps in and out by a minimum-jerk blend over ``ramp`` [s] (a hand does not strike
    like a hammer). Time is read from ``clock()`` (e.g. the recording's time in ReTouch), so the
    push lands on the same part of the motion at any speed. Registers itself as the arm's hook.
    """

    def __init__(
        self, arm: SimArm, force: np.ndarray, t0: float, t1: float, clock, ramp: float = 0.1
    ) -> None:
        self.force = np.asarray(force, dtype=float)
        if self.force.shape != (3,) or not np.all(np.isfinite(self.force)) or not t1 > t0 or ramp < 0:
            raise ConfigError("a hand push needs a finite 3D force and t1 > t0")
        self.t0, self.t1, self.ramp, self.clock = float(t0), float(t1), float(ramp), clock
        self.applied = np.zeros(3)
        self._pushing = False
        arm.add_hook(self._push)

    def scale(self, t: float) -> float:
        """Fraction 0..1 of the force at time t [s]."""
        if t <= self.t0 or t >= self.t1:
            return 0.0
        if self.ramp == 0:
            return 1.0
        return min(min_jerk((t - self.t0) / self.ramp), min_jerk((self.t1 - t) / self.ramp))

    def _push(self, arm: SimArm) -> None:
        scale = self.scale(self.clock())
        if scale == 0.0:  # most of the time: nothing to add (and no array to make)
            if self._pushing:
                self.applied, self._pushing = np.zeros(3), False
            return
        self._pushing = True
        self.applied = scale * self.force
        arm.add_hand_wrench(self.applied, _NO_TORQUE)
