"""Force where it acts: the hand's force as arrows at the hand in the 3D view.

The force is computed from the joint reaction torques τ̂_res (RFOB, the torque the arm exerts on
what it touches) through the arm's Jacobian: τ_arm = Jᵀ w with w = (f, m) the wrench at the
hand site, solved in the least-squares sense over the seven arm joints (the gripper's own torque
is left apart: it squeezes, it does not push the hand). One arrow per unit, in the bars'
colours: the recorded leader (blue), the live follower (grey) and the editor (magenta), drawn at
each arm's own hand (they are overlaid at the follower's base).
"""

from __future__ import annotations

import mujoco
import numpy as np
import viser

from retouch_console.robot.config import RobotConfig
from retouch_console.ui import theme
from retouch_console.ui.arm_geometry import ArmKinematics

#: Arrow length per newton [m/N]; forces below MIN_FORCE [N] draw no arrow (noise).
METRES_PER_NEWTON = 0.02
MIN_FORCE = 0.2
#: A change below this [m, N] is not redrawn.
SAME = 0.002
COLOURS = {"leader": theme.LEADER_RGB, "follower": theme.FOLLOWER_RGB, "editor": theme.EDITOR_RGB}


class HandForce:
    """The hand's force [N] and position [m] (arm base frame) from joint angles and torques."""

    def __init__(self, config: RobotConfig) -> None:
        self.kinematics = ArmKinematics(config)
        model = self.kinematics.model
        arm = [j for j in config.joint_names if j != config.joint_names[config.gripper_index]]
        self._arm = [config.joint_names.index(j) for j in arm]
        self._dofs = np.array([model.joint(j).dofadr[0] for j in arm])
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))

    def at(self, angles: np.ndarray, torques: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(hand position (3,) [m], force (3,) [N]) for angles [rad] and reaction torques [N·m] (n,)."""
        kin = self.kinematics
        position, _ = kin.hand_pose(angles)
        mujoco.mj_comPos(kin.model, kin.data)
        mujoco.mj_jacSite(kin.model, kin.data, self._jacp, self._jacr, kin._hand)
        jacobian = np.vstack([self._jacp[:, self._dofs], self._jacr[:, self._dofs]])  # (6, 7)
        tau = np.asarray(torques, dtype=float)[self._arm]
        wrench, *_ = np.linalg.lstsq(jacobian.T, tau, rcond=1e-6)
        return position, wrench[:3]


class ForceArrows:
    """One arrow per unit at the follower's base frame; :meth:`update` redraws them."""

    def __init__(
        self,
        server: viser.ViserServer,
        config: RobotConfig,
        base_position: tuple[float, float, float],
        base_wxyz: tuple[float, float, float, float],
    ) -> None:
        self.server = server
        self.force = HandForce(config)
        self.frame = server.scene.add_frame(
            "/hand_force", position=base_position, wxyz=base_wxyz, show_axes=False
        )
        self.handles: dict[str, viser.SceneNodeHandle] = {}
        self.forces: dict[str, np.ndarray] = {}
        self.drawn: dict[str, tuple[np.ndarray, np.ndarray] | None] = {}
        self.visible = True

    def update(self, units: dict[str, tuple[np.ndarray, np.ndarray] | None]) -> None:
        """units: name -> (angles [rad], reaction torques [N·m]) or None (no arrow)."""
        for unit, values in units.items():
            drawn = None
            if values is not None:
                drawn = self.force.at(*values)
                last = self.drawn.get(unit)
                if last is not None and all(np.allclose(a, b, atol=SAME) for a, b in zip(last, drawn)):
                    continue  # nothing moved: send nothing
            old = self.handles.pop(unit, None)
            if old is not None:
                old.remove()
            self.forces.pop(unit, None)
            self.drawn[unit] = drawn
            if drawn is None:
                continue
            position, force = drawn
            self.forces[unit] = force
            if np.linalg.norm(force) < MIN_FORCE or not self.visible:
                continue
            tip = position + METRES_PER_NEWTON * force
            self.handles[unit] = self.server.scene.add_arrows(
                f"/hand_force/{unit}",
                np.array([[position, tip]]),
                colors=COLOURS[unit],
                shaft_radius=0.004,
                head_radius=0.009,
                head_length=0.02,
            )

    def set_visible(self, visible: bool) -> None:
        self.visible = visible
        for handle in self.handles.values():
            handle.visible = visible
