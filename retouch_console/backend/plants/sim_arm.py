"""A simulated CRANE-X7 arm (MuJoCo) behind the :class:`Plant` interface.

The arm is either the bare arm (leader and editor: free arms that touch nothing but the
operator's hand) or an arm inside a scene (the follower on its desk, with racks and a tube). In a
scene its joints, actuators and hand site carry the ``prefix`` they were attached with.

Sensor realism: :meth:`SimArm.read` reports angles quantized to the encoder's ticks per
revolution ([simulation].encoder_ticks), with optional seeded Gaussian noise added before the
quantization, as a real encoder would see it. Velocity and reaction torque are left to the
controller's observers. Physics substeps (period / [simulation].timestep) run inside
:meth:`SimArm.apply`; callables registered with :meth:`SimArm.add_hook` run at the start of each
tick and add external forces (held over the tick), which is how the virtual hand pushes the arm.

Stepping elsewhere: an arm handed to a stepper (:meth:`SimArm.step_with`) only takes the torque
in :meth:`~SimArm.apply`; the stepper advances the physics later, in its own thread, while the
loop sleeps (as a real arm moves between two bus transactions). Every method a caller reads the
arm through waits for that step first, so what it sees is what a step inside ``apply`` gave.
The step clamps the command into the actuators and ends with the encoders' sample of the new
state, which the next :meth:`SimArm.read` hands out (once, and only while the state is the one
sampled): the reading's quantization runs in the stepper's thread, not in the loop's tick.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Protocol

import mujoco
import numpy as np

from retouch_console.backend.control.jit import kernel, pick
from retouch_console.backend.control.types import UnitReading
from retouch_console.backend.plants.base import Plant
from retouch_console.errors import ConfigError
from retouch_console.robot.config import RobotConfig
from retouch_console.robot.description import build_arm_spec

Hook = Callable[["SimArm"], None]


class Stepper(Protocol):
    """What an arm asks of the stepper it was handed to (see :meth:`SimArm.step_with`)."""

    busy: bool  # a step was handed to the stepper's thread and may not be finished

    def settle(self) -> None:
        """Wait until the handed-over step is done (re-raising what it raised)."""

    def in_own_thread(self) -> bool:
        """The caller is the stepper's thread (a hook of the step that runs)."""


# The kernels fill arrays made by numpy: an array numba makes carries a float64 dtype object of
# its own, and numpy copies such an array at every np.asarray(x, dtype=float) downstream.


@kernel
def quantize_into(angle, step, out):
    """``angle`` [rad] (n,) rounded to the nearest multiple of ``step`` [rad] (n,), the
    encoder's tick, into ``out``: one compiled call (rint(angle / step) · step in numpy is three
    calls that cost more than the rounding, at every sample of every arm)."""
    for j in range(angle.shape[0]):
        out[j] = np.rint(angle[j] / step[j]) * step[j]


@kernel
def clamp_into(torque, lower, upper, out, ctrl):
    """``torque`` [N·m] (n,) clamped to [lower, upper] into ``out`` and into ``ctrl`` (the
    actuators' slice of MjData): one compiled call instead of three numpy ones."""
    for j in range(torque.shape[0]):
        value = min(max(torque[j], lower[j]), upper[j])
        out[j] = value
        ctrl[j] = value


def quantize(angle: np.ndarray, ticks_per_revolution: int) -> np.ndarray:
    """Round angles [rad] (n,) to the nearest encoder tick (2π / ticks_per_revolution rad)."""
    angle = np.ascontiguousarray(angle, dtype=float)
    out = np.empty(angle.shape[0])
    pick(quantize_into)(angle, np.full(angle.shape[0], 2.0 * math.pi / ticks_per_revolution), out)
    return out


def free_arm_timestep(config: RobotConfig, period: float | None = None) -> float:
    """Physics step [s] of a free arm (leader, editor) at control period ``period`` [s].

    [simulation].free_arm_timestep is an upper bound: the period is split into the fewest equal
    substeps no longer than it (absent: [simulation].timestep). A free arm touches nothing but the
    virtual hand, whose force is held over the tick anyway; docs/runtime.md shows that one 2 ms
    step moves its angles by less than 0.05 encoder ticks per tick against four 0.5 ms steps.
    """
    period = float(config.control.period if period is None else period)
    substeps = max(1, math.ceil(period / config.simulation.free_arm_timestep - 1e-9))
    return period / substeps


def _view(array: np.ndarray, index: np.ndarray) -> np.ndarray | None:
    """``array[index]`` as a writable slice view when the indices are consecutive, else None."""
    index = np.asarray(index)
    if len(index) and np.all(np.diff(index) == 1):
        return array[int(index[0]) : int(index[-1]) + 1]
    return None


class SimArm(Plant):
    """One simulated arm. ``model``/``data`` are the MuJoCo objects (shared with its scene).

    config: the robot; spec: an MjSpec that already contains the arm (None = the bare arm);
    prefix: the names' prefix of the arm inside ``spec``; seed: noise seed; noise_std: angle
    noise [rad] (None = [simulation].noise_std); period: control period [s] (None =
    [control].period), a whole number of physics timesteps; timestep: physics step [s] (None =
    [simulation].timestep; the rig gives the free leader and editor :func:`free_arm_timestep`).
    """

    simulated = True
    backend = "simulation"

    def __init__(
        self,
        config: RobotConfig,
        spec: mujoco.MjSpec | None = None,
        *,
        prefix: str = "",
        seed: int | None = None,
        noise_std: float | None = None,
        period: float | None = None,
        timestep: float | None = None,
    ) -> None:
        self.config = config
        self.n_joints = config.n_joints
        self.prefix = prefix
        self.spec = spec if spec is not None else build_arm_spec(config)
        try:
            self.model = self.spec.compile()
        except ValueError as exc:
            raise ConfigError(
                f"simulated arm '{prefix or config.name}': model does not compile ({exc})"
            ) from None
        if spec is None:
            # A bare arm touches nothing (the arm's own geoms do not collide): skip collisions.
            self.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        if timestep is not None:
            self.model.opt.timestep = float(timestep)
        self.data = mujoco.MjData(self.model)
        self.period = float(period if period is not None else config.control.period)
        steps = self.period / self.model.opt.timestep
        self.substeps = int(round(steps))
        if self.substeps < 1 or abs(steps - self.substeps) > 1e-6:
            raise ConfigError(
                f"control period {self.period} s is not a whole number of physics timesteps "
                f"({self.model.opt.timestep} s)"
            )
        self.ticks = config.simulation.encoder_ticks
        self.noise_std = float(config.simulation.noise_std if noise_std is None else noise_std)
        self._rng = np.random.default_rng(seed)

        def lookup(kind: mujoco.mjtObj, name: str) -> int:
            index = mujoco.mj_name2id(self.model, kind, prefix + name)
            if index < 0:
                raise ConfigError(
                    f"simulated arm: the scene has no {kind.name[6:].lower()} '{prefix + name}'"
                )
            return index

        joint_ids = [lookup(mujoco.mjtObj.mjOBJ_JOINT, n) for n in config.joint_names]
        self.qpos_adr = np.array([self.model.jnt_qposadr[j] for j in joint_ids])
        self.dof_adr = np.array([self.model.jnt_dofadr[j] for j in joint_ids])
        self.actuator_ids = np.array([lookup(mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in config.joint_names])
        # Mimic joints (finger B) follow their source when angles are set directly.
        self._mimics = [
            (
                self.model.jnt_qposadr[lookup(mujoco.mjtObj.mjOBJ_JOINT, j.name)],
                self.model.jnt_qposadr[lookup(mujoco.mjtObj.mjOBJ_JOINT, j.mimic.joint)],
                j.mimic.multiplier,
                j.mimic.offset,
            )
            for j in config.all_joints
            if j.mimic is not None
        ]
        self.hand_site = lookup(mujoco.mjtObj.mjOBJ_SITE, "hand")
        self.hand_body = int(self.model.site_bodyid[self.hand_site])
        self.link_bodies = np.array([lookup(mujoco.mjtObj.mjOBJ_BODY, link.name) for link in config.links])
        self.link_names = tuple(link.name for link in config.links)
        self.torque_limit = config.torque_limit
        self._lower_torque = -np.asarray(self.torque_limit, dtype=float)
        self._hooks: list[Hook] = []
        self._torque = np.zeros(self.n_joints)
        # Per-tick views into MjData (contiguous addresses: a slice view, no fancy indexing);
        # the encoder step as an array (an array operation of equal shapes is the cheapest).
        self._qpos = _view(self.data.qpos, self.qpos_adr)
        self._ctrl = _view(self.data.ctrl, self.actuator_ids)
        self._qfrc = _view(self.data.qfrc_applied, self.dof_adr)
        self._xfrc_hand = self.data.xfrc_applied[self.hand_body]  # (6,) view: force, torque
        self._site_pos = self.data.site_xpos[self.hand_site]  # (3,) view
        self._hand_com = self.data.xipos[self.hand_body]  # (3,) view
        self._tick_size = np.full(self.n_joints, 2.0 * math.pi / self.ticks)
        # compiled (or loaded) now, not at a tick
        self._quantize_into = pick(quantize_into)
        self._quantize_into(self._tick_size, self._tick_size, np.empty(self.n_joints))
        self._clamp_into = pick(clamp_into)
        if self._ctrl is not None:
            self._clamp_into(self._torque, self._lower_torque, self.torque_limit, self._torque, self._ctrl)
        self._stepper: Stepper | None = None
        self.pending = False  # a torque was applied and its period is not stepped yet
        self._command = self._torque  # the torque reference the pending period applies [N·m]
        self._sample: UnitReading | None = None  # the encoders' sample at the last step's end
        self._sample_time = 0.0  # [s] the simulated time of that sample
        mujoco.mj_forward(self.model, self.data)

    # ------------------------------------------------------------------ who steps the physics

    def step_with(self, stepper: Stepper | None) -> None:
        """From now on :meth:`apply` leaves the step to ``stepper`` (None: steps it again itself)."""
        self.settle()
        self._stepper = stepper

    def settle(self) -> None:
        """Finish the applied period's physics: wait for the stepper, or step it here if the
        stepper has not taken it yet. A no-op when nothing is pending (and in the stepper's own
        thread, whose hooks read the arm mid-step)."""
        stepper = self._stepper
        if stepper is not None and stepper.busy:
            if stepper.in_own_thread():
                return
            stepper.settle()
        if self.pending:
            self.step_pending()

    def step_pending(self) -> None:
        """Step the applied period now: the command's clamp into the actuators, the hooks'
        pushes, the physics, the kinematics, then the encoders' sample at the period's end."""
        self.pending = False
        if self._ctrl is not None:
            # a new array: the last one was handed out in readings (never written in place)
            self._torque = torque = np.empty(self.n_joints)
            self._clamp_into(self._command, self._lower_torque, self.torque_limit, torque, self._ctrl)
        else:  # (np.clip's Python wrapper costs more than the physics of a substep)
            self._torque = np.minimum(np.maximum(self._command, self._lower_torque), self.torque_limit)
            self.data.ctrl[self.actuator_ids] = self._torque
        if self._hooks:
            # External pushes are re-added by the hooks at every tick (a hand is far slower
            # than the control rate, so its force is held over the tick's substeps).
            self._xfrc_hand[:] = 0.0
            if self._qfrc is not None:
                self._qfrc[:] = 0.0
            else:
                self.data.qfrc_applied[self.dof_adr] = 0.0
            for hook in self._hooks:
                hook(self)
        mujoco.mj_step(self.model, self.data, self.substeps)
        # Keep kinematics (link poses, the hand site) current for readers and the next hook.
        mujoco.mj_kinematics(self.model, self.data)
        # The next read's sample, taken where the period ends (in the stepper's thread, if the
        # arm has one, not in the loop's tick): what read() would take, until the state changes.
        self._sample = self._sampled()
        self._sample_time = self.data.time

    # ------------------------------------------------------------------ Plant interface

    def read(self) -> UnitReading:
        """Quantized (and, if configured, noisy) joint angles [rad]; motor torque [N·m] applied."""
        stepper = self._stepper
        if self.pending or (stepper is not None and stepper.busy):
            self.settle()
        sample, self._sample = self._sample, None  # a sample is handed out once
        if sample is not None and self._sample_time == self.data.time:
            return sample
        return self._sampled()

    def _sampled(self) -> UnitReading:
        """The encoders' sample of the state now (noise, quantization) and the applied torque."""
        qpos = self._qpos if self._qpos is not None else self.data.qpos[self.qpos_adr]
        if self.noise_std > 0.0:
            qpos = qpos + self._rng.normal(0.0, self.noise_std, self.n_joints)
        # A new array: the reading is never overwritten. _torque is replaced (never written in
        # place) by the step, so it can be handed out.
        angle = np.empty(self.n_joints)
        self._quantize_into(qpos, self._tick_size, angle)
        return UnitReading(angle, None, self._torque)

    def apply(self, torque_ref: np.ndarray) -> None:
        """Command torques [N·m] (clipped to the actuators' range when the period is stepped)
        and step one control period (handed to the stepper, if the arm has one: see
        :meth:`step_with`)."""
        stepper = self._stepper
        if self.pending or (stepper is not None and stepper.busy):
            self.settle()
        torque_ref = np.asarray(torque_ref, dtype=float)
        if torque_ref.shape != self._lower_torque.shape:
            raise ValueError(f"a torque reference of {self.n_joints} joints, not of shape {torque_ref.shape}")
        self._command = torque_ref  # never written in place by its makers (a tick's new row)
        self.pending = True
        if stepper is None:
            self.step_pending()

    def torque_off(self) -> None:
        """Zero every actuator of this arm (the arm goes limp)."""
        self.settle()
        self._torque = np.zeros(self.n_joints)
        self.data.ctrl[self.actuator_ids] = 0.0
        self._sample = None  # its applied torque is no longer the arm's

    # ------------------------------------------------------------------ simulation extras

    @property
    def angle(self) -> np.ndarray:
        """True (unquantized) joint angles [rad]."""
        self.settle()
        return self.data.qpos[self.qpos_adr].copy()

    @property
    def velocity(self) -> np.ndarray:
        """True joint velocities [rad/s]."""
        self.settle()
        return self.data.qvel[self.dof_adr].copy()

    def set_angles(self, angle: np.ndarray) -> None:
        """Place the arm at joint angles [rad] at rest (mimic joints follow), and update kinematics."""
        angle = np.asarray(angle, dtype=float)
        if angle.shape != (self.n_joints,) or not np.all(np.isfinite(angle)):
            raise ConfigError(f"set_angles needs {self.n_joints} finite angles")
        self.settle()
        self.data.qpos[self.qpos_adr] = angle
        for qpos, source, multiplier, offset in self._mimics:
            self.data.qpos[qpos] = multiplier * self.data.qpos[source] + offset
        self.data.qvel[self.dof_adr] = 0.0
        mujoco.mj_forward(self.model, self.data)
        self._sample = None

    def add_hook(self, hook: Hook) -> None:
        """Call ``hook(arm)`` at the start of every :meth:`apply` (external forces, pushes)."""
        self._hooks.append(hook)

    def remove_hook(self, hook: Hook) -> None:
        if hook in self._hooks:
            self._hooks.remove(hook)

    def hand_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The hand site's position [m] (3,) and rotation matrix (3, 3) in the world frame."""
        self.settle()
        return self.data.site_xpos[self.hand_site].copy(), self.data.site_xmat[self.hand_site].reshape(
            3, 3
        ).copy()

    def hand_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """The hand site's linear [m/s] and angular [rad/s] velocity (3,) each, world frame."""
        self.settle()
        jacp = np.zeros((3, self.model.nv))
        jacr = np.zeros((3, self.model.nv))
        mujoco.mj_jacSite(self.model, self.data, jacp, jacr, self.hand_site)
        return jacp @ self.data.qvel, jacr @ self.data.qvel

    def add_hand_wrench(self, force: np.ndarray, torque: np.ndarray) -> None:
        """Add a force [N] at the hand site and a torque [N·m] on the hand body (world frame).

        For hooks: external pushes are cleared before the hooks run at each tick, so every hook
        adds its own. MuJoCo applies ``xfrc_applied`` at the body's centre of mass, so the
        moment of the force about that point is added too.
        """
        fx, fy, fz = np.asarray(force, dtype=float).tolist()
        tx, ty, tz = np.asarray(torque, dtype=float).tolist()
        self.add_hand_wrench_values(fx, fy, fz, tx, ty, tz)

    def add_hand_wrench_values(
        self, fx: float, fy: float, fz: float, tx: float, ty: float, tz: float
    ) -> None:
        """:meth:`add_hand_wrench` of a force (fx, fy, fz) [N] and a torque (tx, ty, tz) [N·m] as floats."""
        # offset × force on Python floats (np.cross costs more than a physics substep)
        sx, sy, sz = self._site_pos.tolist()
        cx, cy, cz = self._hand_com.tolist()
        ox, oy, oz = sx - cx, sy - cy, sz - cz
        wrench = self._xfrc_hand
        wrench += (fx, fy, fz, tx + oy * fz - oz * fy, ty + oz * fx - ox * fz, tz + ox * fy - oy * fx)

    def add_joint_force(self, force: np.ndarray) -> None:
        """Add generalized forces [N·m] (n_joints,) on the controlled joints (for hooks)."""
        if self._qfrc is not None:
            self._qfrc += force
        else:
            self.data.qfrc_applied[self.dof_adr] += force

    def hand_jacobian(self) -> np.ndarray:
        """(6, n_joints): hand-site linear [m/rad] and angular [1] velocity per controlled joint."""
        jacp = np.zeros((3, self.model.nv))
        jacr = np.zeros((3, self.model.nv))
        mujoco.mj_jacSite(self.model, self.data, jacp, jacr, self.hand_site)
        return np.vstack([jacp[:, self.dof_adr], jacr[:, self.dof_adr]])

    def link_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Every link's position [m] (n_links, 3) and quaternion (w, x, y, z) (n_links, 4)."""
        self.settle()
        return self.data.xpos[self.link_bodies].copy(), self.data.xquat[self.link_bodies].copy()

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        self.settle()
        return float(self.data.time)
