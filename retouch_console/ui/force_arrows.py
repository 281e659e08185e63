"""Force where it acts: the hand's force as arrows at the hand in the 3D view.

The force is computed from the joint reaction torques τ̂_res (RFOB, the torque the arm exerts on
what it touches) through the arm's Jacobian: τ_arm = Jᵀ w with w = (f, m) the wrench at the
hand site, solved in the least-squares sense over the seven arm joints (the gripper's own torque
is left apart: it squeezes, it does not push the hand). One arrow per unit, in the bars'
colours: the recorded leader (blue), the live follower (grey) and the editor (magenta), drawn at
each arm's own hand (they are overlaid at the follower's base).
"""

from __future__ import annotations

import threading

import mujoco
import numpy as np
import viser

from retouch_console.robot.config import RobotConfig
from retouch_console.ui import theme
from retouch_console.ui.arm_geometry import ArmKinematics

#: Arrow length per newton [m/N] (a 3 N push: 15 cm, a third of the arm); no arrow is longer
#: than MAX_LENGTH [m] (its label says the force); forces below MIN_FORCE [N] draw none (noise).
METRES_PER_NEWTON = 0.05
MAX_LENGTH = 0.4
MIN_FORCE = 0.2
#: A change below this [m, N] is not redrawn.
SAME = 0.002
COLOURS = {"leader": theme.LEADER_RGB, "follower": theme.FOLLOWER_RGB, "editor": theme.EDITOR_RGB}
NAMES = {"leader": "τl leader", "follower": "τf follower", "editor": "τe editor"}
#: Where each label sits from its arrow's tip, so labels of arrows ending close together do not
#: cover one another.
ANCHORS = {"leader": "bottom-left", "follower": "top-left", "editor": "bottom-right"}
LEGEND = (
    f"**Force arrows**: the hand's force, {100 * METRES_PER_NEWTON:g} cm per N (longest "
    f"{100 * MAX_LENGTH:g} cm), the newtons on each arrow; blue recorded leader, grey follower, "
    f"magenta editor; none below {MIN_FORCE:g} N"
)


def arrow_tip(position: np.ndarray, force: np.ndarray) -> np.ndarray:
    """Where the arrow of ``force`` [N] drawn at ``position`` [m] ends [m]: METRES_PER_NEWTON
    per newton along the force, at most MAX_LENGTH."""
    length = min(METRES_PER_NEWTON * float(np.linalg.norm(force)), MAX_LENGTH)
    norm = float(np.linalg.norm(force))
    return position + (force / norm * length if norm > 0 else 0.0)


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
        mujoco.mj_jacSite(kin.model, kin.data, self._jacp, self._jacr, kin.hand_site)
        jacobian = np.vstack([self._jacp[:, self._dofs], self._jacr[:, self._dofs]])  # (6, 7)
        tau = np.asarray(torques, dtype=float)[self._arm]
        wrench, *_ = np.linalg.lstsq(jacobian.T, tau, rcond=1e-6)
        return position, wrench[:3]


class ForceArrows:
    """One arrow per unit, with its force in N as a label, at the follower's base frame;
    :meth:`update` redraws them, :meth:`add_widgets` adds the show/hide box and the legend."""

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
        self.handles: dict[str, tuple[viser.SceneNodeHandle, viser.SceneNodeHandle]] = {}
        self.forces: dict[str, np.ndarray] = {}
        self.drawn: dict[str, tuple[np.ndarray, np.ndarray] | None] = {}
        self.visible = True
        self.checkbox: viser.GuiCheckboxHandle | None = None
        self._lock = threading.Lock()  # the checkbox's callback and the console's frames

    def add_widgets(self, gui: viser.GuiApi) -> None:
        """The *Force arrows* checkbox and the arrows' legend, in the current container."""
        self.checkbox = gui.add_checkbox("Force arrows", True, hint="the hand's force at each hand, in N")
        gui.add_markdown(LEGEND)
        self.checkbox.on_update(lambda event: self.set_visible(event.target.value is True))

    def update(self, units: dict[str, tuple[np.ndarray, np.ndarray] | None]) -> None:
        """units: name -> (angles [rad], reaction torques [N·m]) or None (no arrow)."""
        with self._lock:
            for unit, values in units.items():
                self._update(unit, values)

    def _update(self, unit: str, values: tuple[np.ndarray, np.ndarray] | None) -> None:
        drawn = None
        if values is not None:
            drawn = self.force.at(*values)
            last = self.drawn.get(unit)
            if last is not None and all(np.allclose(a, b, atol=SAME) for a, b in zip(last, drawn)):
                return  # nothing moved: send nothing
        self._remove(unit)
        self.forces.pop(unit, None)
        self.drawn[unit] = drawn
        if drawn is None:
            return
        position, force = drawn
        self.forces[unit] = force
        newtons = float(np.linalg.norm(force))
        if newtons < MIN_FORCE or not self.visible:
            return
        tip = arrow_tip(position, force)
        arrow = self.server.scene.add_arrows(
            f"/hand_force/{unit}",
            np.array([[position, tip]]),
            colors=COLOURS[unit],
            shaft_radius=0.006,
            head_radius=0.016,
            head_length=0.03,
        )
        label = self.server.scene.add_label(
            f"/hand_force/{unit}_newtons",
            f"{NAMES[unit]} {newtons:.1f} N",
            position=tuple(tip),
            font_screen_scale=0.8,
            anchor=ANCHORS[unit],
        )
        self.handles[unit] = (arrow, label)

    def _remove(self, unit: str) -> None:
        for handle in self.handles.pop(unit, ()):
            handle.remove()

    def set_visible(self, visible: bool) -> None:
        """Show or hide every arrow (a view setting); shown again, they are redrawn at once."""
        with self._lock:
            self.visible = bool(visible)
            for unit in list(self.handles):
                self._remove(unit)
            self.drawn.clear()  # the next update draws every arrow afresh
