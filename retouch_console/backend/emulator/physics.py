"""The emulated servos' motion: goal currents drive a MuJoCo arm, present values are read back.

Per joint: with torque on in current mode the joint torque is goal current × torque constant
(× sign; clamped by the servo's Current Limit register); in position mode the servo holds its
Goal Position with a stiff PD plus gravity feed-forward, computed every physics substep;
with torque off, a tripped bus watchdog or a shutdown error the joint is limp. After each step
the servos' Present Position, Velocity and Current registers are refreshed from the arm.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from retouch_console.backend.dynamixel import conversions as cv
from retouch_console.backend.dynamixel.settings import BusSettings
from retouch_console.backend.emulator.control_table import EmulatedServo
from retouch_console.backend.plants.sim_arm import SimArm
from retouch_console.robot.config import RobotConfig


class ArmPhysics:
    """A MuJoCo arm behind a set of emulated servos (in the robot's joint order).

    arm: the simulated arm to drive (None = a fresh bare arm, noise-free); angles: its initial
    joint angles [rad] (None = the zero pose).
    """

    def __init__(
        self,
        config: RobotConfig,
        bus: BusSettings,
        arm: SimArm | None = None,
        angles: np.ndarray | None = None,
    ) -> None:
        self.bus = bus
        self.arm = arm if arm is not None else SimArm(config, noise_std=0.0)
        if angles is not None:
            self.arm.set_angles(np.asarray(angles, dtype=float))
        n = bus.n
        self.torque = np.zeros(n)  # joint torque [N·m] applied over the last step
        self.torque_cap = bus.torque_constants * bus.current_limits
        self._hold = np.zeros(n, dtype=bool)
        self._hold_goal = np.zeros(n)
        self.steps = 0

    def _hold_torque_now(self, commanded: np.ndarray) -> np.ndarray:
        """Joint torques [N·m] for this substep: the hold PD (+ gravity) where a servo holds."""
        e, arm = self.bus.emulator, self.arm
        q = arm.data.qpos[arm.qpos_adr]
        qd = arm.data.qvel[arm.dof_adr]
        bias = arm.data.qfrc_bias[arm.dof_adr]
        hold = e.hold_stiffness * (self._hold_goal - q) - e.hold_damping * qd + bias
        hold = np.clip(hold, -self.torque_cap, self.torque_cap)
        return np.where(self._hold, hold, commanded)

    def commanded_torque(self, servos: Sequence[EmulatedServo]) -> np.ndarray:
        """Joint torques [N·m] the servos' registers ask for now (hold joints get 0 here)."""
        n = self.bus.n
        units = np.zeros(n)
        self._hold[:] = False
        current_mode = self.bus.operating_mode["current"]
        hold_modes = {
            self.bus.operating_mode["position"],
            self.bus.operating_mode.get("current_based_position"),
        }
        for i, s in enumerate(servos):
            live = (
                s.torque_on
                and not s.watchdog_tripped
                and not s.shut_down
            )
            if not live:
                continue
            if s.mode == current_mode:
                limit = s.get("current_limit")
                units[i] = np.clip(s.get("goal_current", signed=True), -limit, limit)
            elif s.mode in hold_modes:
                self._hold[i] = True
                goal = s.get("goal_position", signed=True) - self.bus.zero_tick
                self._hold_goal[i] = s.spec.sign * goal * self.bus.tick_position_unit
        return cv.units_to_torque(units, self.bus)

    def step(self, servos: Sequence[EmulatedServo]) -> None:
        """Advance the arm one control period under the servos' commands, then publish."""
        torque = self.commanded_torque(servos)
        if self._hold.any():
            # A holding servo closes its loop far faster than the host: PD at every substep.
            arm = self.arm
            for _ in range(arm.substeps):
                torque = self._hold_torque_now(torque)
                arm.data.ctrl[arm.actuator_ids] = torque
                mujoco.mj_step(arm.model, arm.data)
            mujoco.mj_kinematics(arm.model, arm.data)
        else:
            self.arm.apply(torque)
        self.torque = torque
        self.steps += 1
        self.publish(servos)

    def refresh(self, servos: Sequence[EmulatedServo]) -> None:
        """Registers changed without time passing: recompute the holding current and publish."""
        torque = self.commanded_torque(servos)
        if self._hold.any():
            mujoco.mj_forward(self.arm.model, self.arm.data)
            torque = self._hold_torque_now(torque)
        self.torque = torque
        self.publish(servos)

    def publish(self, servos: Sequence[EmulatedServo]) -> None:
        """Write Present Position/Velocity/Current of every servo from the arm's state."""
        ticks = cv.angle_to_ticks(self.arm.angle, self.bus)
        velocity = cv.velocity_to_units(self.arm.velocity, self.bus)
        current = np.round(
            self.bus.signs * cv.torque_to_current(self.torque, self.bus) / self.bus.current_unit
        ).astype(np.int64)
        for i, s in enumerate(servos):
            s.set_present("present_position", int(ticks[i]))
            s.set_present("present_velocity", int(velocity[i]))
            s.set_present("present_current", int(current[i]))
