"""A push pad and keyboard shortcuts: push the hand at speed, without dragging in the 3D view.

A push is a direction (±x forward/back, ±y left/right, ±z up/down, in the arm's base frame) and a
force [N], held for *Hold* seconds (viser's buttons and hotkeys report a press, not a release,
so "held while pressed" is a press that lasts a set time; pressing again extends it, *Release*
ends it). While it lasts, every console frame sets the virtual hand's target at the hand's
present pose plus force / stiffness along the direction: the hand's spring then pulls with
about that force, wherever the arm has got to. It drives the hand the drag handle drives (the
leader in Record, the editor in ReTouch), through the same door as the drag.

Keyboard (viser's command palette hotkeys, ``gui.add_command``): 8 / 2 / 4 / 6 (the number
pad's arrows, or the top row) push forward / back / left / right, PageUp / PageDown push up /
down, K plays or stops, J / L step the timeline by STEP_SECONDS when idle, Shift+Space is the
emergency stop. Not the arrow keys: viser's 3D view orbits its camera on them (and moves it on
W A S D Q E), so a push would also turn the view. Not Escape for the e-stop: Escape closes
popups (a plot's full view, a list), and a key pressed by habit must never stop the robot;
Shift+Space is pressed on purpose only, reached with either hand, and not taken by the browser.
What viser 1.1.1 does not give: key-up events (so no "held while the key is down"), any key
outside its list (letters, digits, a few special keys: no F-keys, no Pause, no "[" "]" for
segment marks), and hotkeys while a text field has the focus.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import viser

from retouch_console.backend.runtime import Mode, SetHandTarget
from retouch_console.errors import RefusedError
from retouch_console.ui import checks
from retouch_console.ui.arm_geometry import ArmKinematics
from retouch_console.ui.host import ConsoleHost, Outcome

DIRECTIONS = {
    "+x": (1.0, 0.0, 0.0),
    "−x": (-1.0, 0.0, 0.0),
    "+y": (0.0, 1.0, 0.0),
    "−y": (0.0, -1.0, 0.0),
    "up": (0.0, 0.0, 1.0),
    "down": (0.0, 0.0, -1.0),
}
KEYS = {
    "8": "+x",
    "2": "−x",
    "4": "+y",
    "6": "−y",
    "pageup": "up",
    "pagedown": "down",
}
#: The emergency stop's key (viser's hotkey, its modifier) and how the page names it.
ESTOP_KEY, ESTOP_MODIFIER, ESTOP_KEY_NAME = "space", "shift", "Shift+Space"
#: The keys line under the push pad.
KEYS_LINE = (
    f"Keys: 8 2 4 6 push · PgUp PgDn up/down · K play/stop · J / L step · {ESTOP_KEY_NAME} emergency stop"
)
#: Timeline step of J / L [s].
STEP_SECONDS = 0.1
#: The push pad's smallest force [N] and shortest hold [s]; the largest of each is the robot's
#: (``[virtual_hand] max_push``, ``max_push_seconds``), as for a scripted push.
MIN_FORCE, MIN_HOLD = 0.5, 0.1


@dataclass
class Push:
    """A push in progress: unit, direction (unit vector, world), force [N], until (monotonic s)."""

    unit: str
    direction: np.ndarray
    force: float
    until: float


class PushPad:
    """The *Push* folder's widgets, the hotkeys and the push in progress."""

    def __init__(self, gui: viser.GuiApi, app: ConsoleHost) -> None:
        self.app = app
        self.stiffness = app.config.virtual_hand.stiffness  # N/m, the hand's spring
        self.push: Push | None = None
        self.kinematics = ArmKinematics(app.config)
        self.force_range = (MIN_FORCE, float(app.config.virtual_hand.max_push))
        self.hold_range = (MIN_HOLD, float(app.config.virtual_hand.max_push_seconds))
        with gui.add_folder("Push (fast)"):
            self.force = gui.add_slider("Force [N]", *self.force_range, 0.5, 3.0, hint="the push's force")
            self.hold = gui.add_slider(
                "Hold [s]", *self.hold_range, 0.1, 0.6, hint="how long one press pushes"
            )
            self.pad = gui.add_button_group("Push", tuple(DIRECTIONS), hint="world x forward, y left, z up")
            self.release = gui.add_button("Release push", icon=viser.Icon.HAND_OFF)
            self.view_reset = gui.add_button("Reset view", icon=viser.Icon.CAMERA)
            self.keys_line = gui.add_markdown(KEYS_LINE)
        self.pad.on_click(lambda e: self.start(e.target.value, e.client_id))
        self.release.on_click(lambda e: self.stop_push(e.client_id))
        self.view_reset.on_click(lambda e: self.reset_view(e.client))
        self.commands = []
        for key, direction in KEYS.items():
            command = gui.add_command(f"Push {direction}", hotkey=key)
            command.on_trigger(lambda e, d=direction: self.start(d, e.client_id))
            self.commands.append(command)
        for label, key, action in (
            ("Play / stop", "K", lambda e: self.play_or_stop(e.client_id)),
            ("Step back", "J", lambda e: self.step(-STEP_SECONDS, e.client_id)),
            ("Step forward", "L", lambda e: self.step(STEP_SECONDS, e.client_id)),
        ):
            command = gui.add_command(label, hotkey=key)
            command.on_trigger(action)
            self.commands.append(command)
        # The e-stop key's press is taken where the page's message arrives (the console's guard),
        # never through viser's callbacks: it waits for nothing.
        self.estop_command = gui.add_command("Emergency stop", hotkey=ESTOP_KEY, modifier=ESTOP_MODIFIER)
        self.commands.append(self.estop_command)

    # actions
    def start(self, direction: str, client: int | None = None, force: float | None = None) -> Outcome:
        """Push the driven hand along ``direction`` (a DIRECTIONS key) for *Hold* seconds."""

        def run() -> str:
            unit = self.app.state.mode.hand_unit
            if unit is None:
                raise RefusedError("a push drives the leader in Record or the editor in ReTouch")
            if direction not in DIRECTIONS:
                raise RefusedError(f"unknown push direction {direction!r}")
            # the widgets' values are the page's: checked against the robot's bounds, never theirs
            asked = self.force.value if force is None else force
            newtons = checks.number(asked, "a push's force [N]", *self.force_range)
            hold = checks.number(self.hold.value, "a push's hold [s]", *self.hold_range)
            until = time.monotonic() + hold
            self.push = Push(unit, np.array(DIRECTIONS[direction]), newtons, until)
            self.app.holding = True
            self.update(self.app.state)
            return ""

        return self.app.act("push", client, run)

    def stop_push(self, client: int | None = None) -> Outcome:
        """End the push now (the hand then lets go as at a drag's end)."""

        def run() -> str:
            self._end()
            return ""

        return self.app.act("release push", client, run)

    def _end(self) -> None:
        if self.push is None:
            return
        unit, self.push = self.push.unit, None
        self.app.holding = False
        self.app.send(SetHandTarget(unit, None), wait=False)

    def update(self, state) -> None:
        """A console frame: move the push's target with the hand (or end the push)."""
        push = self.push
        if push is None:
            return
        driven = state.mode.hand_unit
        if driven != push.unit or time.monotonic() >= push.until:
            self._end()
            return
        if push.unit not in state.units:
            return
        position, wxyz = self.kinematics.hand_pose(state.units[push.unit].angle)  # base frame
        # the direction is in the arm's base frame (x forward, y left, z up)
        self.app.send_target(push.unit, position + push.direction * (push.force / self.stiffness), wxyz)

    def play_or_stop(self, client: int | None = None) -> Outcome:
        """K: Play when idle, Stop otherwise."""
        return self.app.play(client) if self.app.state.mode == Mode.IDLE else self.app.stop(client)

    def step(self, seconds: float, client: int | None = None) -> Outcome:
        """J / L: move the timeline by ``seconds`` (when idle)."""
        return self.app.scrub(self.app.scrub_time + seconds, client)

    def reset_view(self, client: viser.ClientHandle | None) -> None:
        """Put the camera of ``client`` (every client when None) back to the start view."""
        initial = self.app.server.initial_camera
        clients = [client] if client is not None else list(self.app.server.get_clients().values())
        for handle in clients:
            handle.camera.position = tuple(initial.position)
            handle.camera.look_at = tuple(initial.look_at)
            handle.camera.up_direction = (0.0, 0.0, 1.0)
