"""The control panel's widgets, and how each one calls the console's actions.

Widgets only forward to the console's actions (:class:`ConsoleActions`, which
:class:`~retouch_console.ui.app.ConsoleApp` implements) with the acting client's id; all checks
(who holds control, what the runtime accepts) happen there. A value the console sets itself
(the timeline following a motion) arrives with ``event.client is None`` and is ignored, so only
an operator's move acts.
"""

from __future__ import annotations

from typing import Protocol

import viser

from retouch_console.robot.config import RobotConfig

NO_RECORDING = "(no recordings)"
#: The speed factor's slider: slower than recorded (k < 1) is as valid as faster.
SPEED_RANGE = (0.25, 5.0)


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
        with gui.add_folder("Timeline"):
            self.timeline = gui.add_slider("Time [s]", 0.0, 1.0, 0.01, 0.0, hint="scrub the recording")
            self.joint = gui.add_dropdown(
                "Plot joint", tuple(f"J{i + 1} {n}" for i, n in enumerate(joint_names))
            )
        with gui.add_folder("Motion"):
            self.speed = gui.add_slider(
                "Speed ×k", SPEED_RANGE[0], SPEED_RANGE[1], 0.05, 1.0,
                hint="Play/ReTouch speed (below 1 slows down); Speed up saves ×k",
            )
            self.alpha = gui.add_slider(
                "α (0 rec · 1 editor)", 0.0, 1.0, 0.01, app.config.control.alpha,
                hint="ReTouch ratio, live: 0 keeps the recording, 1 takes the editor's motion",
            )
            row1 = gui.add_button_group("Mode", ("Record", "Play", "ReTouch", "Home"))
            row2 = gui.add_button_group("Take", ("Stop", "Save", "Speed up"))
            self.gripper = gui.add_button_group("Hand", ("Open", "Close", "Let go"))
            self.reset = gui.add_button("Reset safety", icon=viser.Icon.RESTORE, hint="after a safe stop")
        with gui.add_folder("View"):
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
        self.timeline.on_update(self._on_timeline)
        self.joint.on_update(lambda e: app.set_plot_joint(self.joint.options.index(self.joint.value)))
        self.speed.on_update(self._on_speed)
        self.alpha.on_update(self._on_alpha)
        row1.on_click(self._on_mode)
        row2.on_click(self._on_take)
        self.gripper.on_click(self._on_gripper)
        self.reset.on_click(lambda e: app.reset_safety(e.client_id))
        for unit, box in self.show.items():
            box.on_update(lambda e, unit=unit: app.set_visible(unit, e.target.value))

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

    def _on_mode(self, event: viser.GuiEvent) -> None:
        action = {
            "Record": self.app.record,
            "Play": self.app.play,
            "ReTouch": self.app.retouch,
            "Home": self.app.home,
        }
        action[event.target.value](event.client_id)

    def _on_take(self, event: viser.GuiEvent) -> None:
        action = {"Stop": self.app.stop, "Save": self.app.save, "Speed up": self.app.speed_up}
        action[event.target.value](event.client_id)

    def _on_gripper(self, event: viser.GuiEvent) -> None:
        if event.target.value == "Let go":
            self.app.let_go(event.client_id)
        else:
            self.app.set_gripper(event.target.value == "Close", event.client_id)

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
