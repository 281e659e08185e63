"""The control panel's widgets, and how each one calls the console's actions.

Widgets only forward to the console's actions (:class:`ConsoleActions`, which
:class:`~retouch_console.ui.app.ConsoleApp` implements) with the acting client's id; all checks
(who holds control, what the runtime accepts, the values' ranges) happen there. A value the
console sets itself (the timeline following a motion) arrives with ``event.client is None`` and
is ignored, so only an operator's move acts. A button's label or a list's choice is compared with
the console's own (a page may send any string, and may even change a widget's options), and
anything else is refused with a message.
"""

from __future__ import annotations

from typing import Protocol

import viser

from retouch_console.robot.config import RobotConfig
from retouch_console.ui.checks import SPEED_RANGE

NO_RECORDING = "(no recordings)"
MODE_BUTTONS = ("Record", "Play", "ReTouch", "Home")
TAKE_BUTTONS = ("Stop", "Save", "Speed up")
HAND_BUTTONS = ("Open", "Close", "Let go")


class ConsoleActions(Protocol):
    """What the widgets call (the console app); ``client`` is the acting client's id."""

    config: RobotConfig

    def select(self, name: str, client: int | None = None) -> object: ...
    def refresh_recordings(self, client: int | None = None) -> object: ...
    def scrub(self, t: float, client: int | None = None) -> object: ...
    def record(self, client: int | None = None) -> object: ...
    def play(self, client: int | None = None) -> object: ...
    def retouch(self, client: int | None = None) -> object: ...
    def home(self, client: int | None = None) -> object: ...
    def stop(self, client: int | None = None) -> object: ...
    def save(self, client: int | None = None) -> object: ...
    def speed_up(self, client: int | None = None) -> object: ...
    def set_alpha(self, alpha: float, client: int | None = None) -> object: ...
    def set_speed(self, speed: float, client: int | None = None) -> object: ...
    def let_go(self, client: int | None = None) -> object: ...
    def set_gripper(self, closed: bool, client: int | None = None) -> object: ...
    def reset_safety(self, client: int | None = None) -> object: ...
    def refuse(self, client: int | None, action: str, message: str) -> object: ...
    def set_visible(self, unit: str, visible: bool) -> None: ...
    def set_plot_joint(self, joint: int) -> None: ...


class Controls:
    """The widgets of the main panel. ``app`` receives every action."""

    def __init__(self, gui: viser.GuiApi, app: ConsoleActions) -> None:
        self.app = app
        joint_names = app.config.joint_names
        with gui.add_folder("Recordings"):
            self.recording = gui.add_dropdown("Recording", (NO_RECORDING,), hint="select to load it")
            self.info = gui.add_markdown("")
            self.listing = gui.add_markdown("")
            self.refresh = gui.add_button("Refresh list", icon=viser.Icon.REFRESH)
        self.gui = gui
        self.timeline_folder = gui.add_folder("Timeline")
        self.timeline_marks: tuple | None = None
        with self.timeline_folder:
            self.timeline = self._timeline_slider(1.0, None)
            self.joint_options = tuple(f"J{i + 1} {n}" for i, n in enumerate(joint_names))
            self.joint = gui.add_dropdown("Plot joint", self.joint_options)
        with gui.add_folder("Motion"):
            self.speed = gui.add_slider(
                "Speed ×k", SPEED_RANGE[0], SPEED_RANGE[1], 0.05, 1.0,
                hint="Play/ReTouch speed (below 1 slows down); Speed up saves ×k",
            )
            self.alpha = gui.add_slider(
                "α (0 rec · 1 editor)", 0.0, 1.0, 0.01, app.config.control.alpha,
                hint="ReTouch ratio, live: 0 keeps the recording, 1 takes the editor's motion",
            )
            row1 = gui.add_button_group("Mode", MODE_BUTTONS)
            row2 = gui.add_button_group("Take", TAKE_BUTTONS)
            self.gripper = gui.add_button_group("Hand", HAND_BUTTONS)
            self.reset = gui.add_button("Reset safety", icon=viser.Icon.RESTORE, hint="after a safe stop")
        self.view_folder = gui.add_folder("View")
        with self.view_folder:
            self.show = {
                unit: gui.add_checkbox(label, True)
                for unit, label in (
                    ("follower", "Follower (solid)"),
                    ("leader", "Leader ghost (blue)"),
                    ("editor", "Editor ghost (magenta)"),
                )
            }
        self.control_folder = gui.add_folder("Control")
        self.mode_buttons, self.take_buttons = row1, row2

        self.recording.on_update(self._on_recording)
        self.refresh.on_click(lambda e: app.refresh_recordings(e.client_id))
        self.joint.on_update(self._on_joint)
        self.speed.on_update(self._on_speed)
        self.alpha.on_update(self._on_alpha)
        row1.on_click(self._on_mode)
        row2.on_click(self._on_take)
        self.gripper.on_click(self._on_gripper)
        self.reset.on_click(lambda e: app.reset_safety(e.client_id))
        for unit, box in self.show.items():
            box.on_update(lambda e, unit=unit: app.set_visible(unit, e.target.value is True))

    def _timeline_slider(self, duration: float, marks: tuple | None, order: float | None = None):
        slider = self.gui.add_slider(
            "Time [s]", 0.0, duration, 0.01, 0.0, marks=marks, order=order,
            hint="scrub the recording; [ ] mark its edited rows",
        )
        slider.on_update(self._on_timeline)
        return slider

    def mark_edited(self, duration: float, parts: list[tuple[float, float]]) -> None:
        """Mark the selected recording's edited rows, ``parts`` (start, end) [s], on the timeline
        (``[`` where an edited run starts, ``]`` where it ends; none: the plain ends)."""
        top = max(float(duration), 0.01)
        marks = None
        if parts:
            ends = ((0.0, "0"), (round(top, 2), f"{top:.1f}"))
            marks = ends + tuple(m for a, b in parts[:12] for m in ((round(a, 2), "["), (round(b, 2), "]")))
        if marks == self.timeline_marks:
            return
        # viser fixes a slider's marks when it is made: the timeline is made anew in its place
        self.timeline_marks = marks
        order = self.timeline.order
        self.timeline.remove()
        with self.timeline_folder:
            self.timeline = self._timeline_slider(top, marks, order)

    # Operator events -> actions. event.client is None when the console set the value itself.
    def _on_recording(self, event: viser.GuiEvent) -> None:
        if event.client is not None and self.recording.value != NO_RECORDING:
            self.app.select(self.recording.value, event.client_id)

    def _on_timeline(self, event: viser.GuiEvent) -> None:
        if event.client is not None:
            self.app.scrub(self.timeline.value, event.client_id)

    def _on_speed(self, event: viser.GuiEvent) -> None:
        if event.client is not None:
            self.app.set_speed(self.speed.value, event.client_id)

    def _on_alpha(self, event: viser.GuiEvent) -> None:
        if event.client is not None:
            self.app.set_alpha(self.alpha.value, event.client_id)

    def _on_joint(self, event: viser.GuiEvent) -> None:
        value = self.joint.value
        if value in self.joint_options:
            self.app.set_plot_joint(self.joint_options.index(value))
        else:
            self.app.refuse(event.client_id, "plot joint", repr(value)[:60] + ": not a joint")

    def _on_mode(self, event: viser.GuiEvent) -> None:
        action = {
            "Record": self.app.record,
            "Play": self.app.play,
            "ReTouch": self.app.retouch,
            "Home": self.app.home,
        }.get(event.target.value)
        self._press(event, action, "mode")

    def _on_take(self, event: viser.GuiEvent) -> None:
        action = {"Stop": self.app.stop, "Save": self.app.save, "Speed up": self.app.speed_up}
        self._press(event, action.get(event.target.value), "take")

    def _on_gripper(self, event: viser.GuiEvent) -> None:
        value = event.target.value
        if value == "Let go":
            self.app.let_go(event.client_id)
        elif value in ("Open", "Close"):
            self.app.set_gripper(value == "Close", event.client_id)
        else:
            self._press(event, None, "hand")

    def _press(self, event: viser.GuiEvent, action, group: str) -> None:
        if action is None:
            self.app.refuse(event.client_id, group, repr(event.target.value)[:60] + ": no such button")
        else:
            action(event.client_id)

    # Console -> widgets.
    def set_recordings(self, names: list[str], selected: str | None) -> None:
        options = tuple(names) if names else (NO_RECORDING,)
        self.recording.options = options
        if selected in options:
            self.recording.value = selected

    def set_timeline(self, duration: float, value: float) -> None:
        top = max(float(duration), 0.01)
        if self.timeline.max != top:
            self.timeline.max = top
        self.timeline.value = min(max(float(value), 0.0), self.timeline.max)
