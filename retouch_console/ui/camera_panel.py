"""The *Cameras* tab: what a camera saw at the timeline's instant, and what it sees now.

For the selected recording, the chosen camera's frame in effect at the timeline's instant: the
last frame taken at or before it, as the exports hold a frame (``docs/recording-format.md``,
"Cameras"). Frames are read from the file one at a time, only when the instant's frame changes
(a minute of two cameras is 14.7 MB compressed, 829 MB raw: never the whole stream). While a
motion runs, the follower's live frame of the same camera is shown below it, from the runtime's
door (``camera_names()``, ``latest_camera_frame(name)``); a door without these methods, or
without cameras, shows "no cameras". The line above the images says how old the live frame is:
the state's loop time minus the frame's stamp on the same clock (:func:`live_line`), in red from
:data:`STALE_S` on (the cameras lag behind the arms, or stopped drawing).

The console calls :meth:`CameraPanel.update` at the bars' rate (10 Hz), so a scrub or a replay
sends at most that many frames a second per image, whatever the camera's rate, and only frames
that changed (JPEG, encoded by viser). A frame wider than :data:`MAX_WIDTH` is sent subsampled.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import viser

from retouch_console.backend.store.cameras import CameraStream, camera_streams
from retouch_console.errors import RetouchError
from retouch_console.ui import checks
from retouch_console.ui.host import ConsoleHost, Outcome
from retouch_console.ui.text import as_markdown_text

log = logging.getLogger("retouch_console.ui")

#: Widest frame sent to the page [px]: the left panel is 430 px wide.
MAX_WIDTH = 400
#: JPEG quality of the frames sent (viser's default is 75; a desk scene stays near 10 kB a frame).
JPEG_QUALITY = 80
#: What the panel says when there is nothing to show.
NO_CAMERAS = "no cameras"
#: A live frame this old [s] or older is told in red: the picture no longer shows the arms now.
STALE_S = 1.0
#: The colour of a stale live frame's line (the status's warning red).
STALE_COLOUR = "#c92a2a"
#: The image both elements hold while hidden (viser's image element needs one).
_BLANK = np.zeros((8, 8, 3), dtype=np.uint8)


class LiveCameras(Protocol):
    """The runtime door's cameras: the follower's newest frame of each camera."""

    def camera_names(self) -> tuple[str, ...]: ...
    def latest_camera_frame(self, name: str) -> tuple[float, np.ndarray] | None: ...


@dataclass(frozen=True)
class Shown:
    """A recorded frame on the page: its camera, its index in the stream and its time stamp [s]
    on the recording's clock."""

    camera: str
    index: int
    time: float


def frame_at(frame_time: np.ndarray, t: float) -> int | None:
    """The index of the frame in effect at ``t`` [s]: the last taken at or before it; None before
    the first (a frame taken after an instant never shows it)."""
    index = int(np.searchsorted(frame_time, float(t), side="right")) - 1
    return index if index >= 0 else None


def fit(image: np.ndarray, max_width: int = MAX_WIDTH) -> np.ndarray:
    """``image`` (H, W, 3) subsampled by the smallest whole step that makes it at most
    ``max_width`` px wide (the same step down the rows, so it keeps its aspect)."""
    step = max(1, math.ceil(image.shape[1] / max_width))
    return np.ascontiguousarray(image[::step, ::step]) if step > 1 else image


def rgb_image(image: object) -> np.ndarray:
    """``image`` as (H, W, 3) uint8, or ValueError saying what it is instead."""
    if not isinstance(image, np.ndarray) or image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        what = f"{image.shape} {image.dtype}" if isinstance(image, np.ndarray) else type(image).__name__
        raise ValueError(f"not an (H, W, 3) uint8 image but {what}")
    if image.shape[0] == 0 or image.shape[1] == 0:
        raise ValueError("an empty image")
    return image


def live_names(door: object) -> tuple[str, ...]:
    """The door's live camera names; () when it has no ``camera_names``, none, or it fails."""
    method = getattr(door, "camera_names", None)
    if method is None:
        return ()
    try:
        names = method()
    except Exception as exc:  # the loop may be starting or stopping: no live view, not a crash
        log.debug("live cameras unavailable: %s", exc)
        return ()
    return tuple(str(n) for n in names or ())


def live_frame(door: object, name: str) -> tuple[float, np.ndarray] | None:
    """The door's newest frame of camera ``name`` as (time [s] on the loop's clock, image); None
    when there is none, the door cannot say, or what it gives is not an RGB image."""
    method = getattr(door, "latest_camera_frame", None)
    if method is None:
        return None
    try:
        frame = method(name)
        if frame is None:
            return None
        stamp, image = frame
        return float(stamp), rgb_image(image)
    except Exception as exc:
        log.debug("live camera %s: %s", name, exc)
        return None


def live_line(camera: object, stamp: float, now: float | None) -> str:
    """The panel's markdown line for the live frame of ``camera`` stamped ``stamp`` [s] on the
    loop's clock, at the state's loop time ``now`` [s] (None: unknown, the age is not told).
    The camera's name is data (escaped: it shows as text)."""
    name = as_markdown_text(camera)
    if now is None or not math.isfinite(now) or not math.isfinite(stamp):
        return f"live **{name}**, loop t {stamp:.2f} s"
    age = max(0.0, now - stamp)  # a frame read after the state may be a little newer than it
    if age < STALE_S:
        return f"live **{name}** · {age:.2f} s old (loop t {stamp:.2f} s)"
    return (
        f"<span style='color:{STALE_COLOUR}'>**live {name} · {age:.1f} s old**</span>:"
        " no newer frame, the cameras lag behind or stopped"
    )


def read_frame(stream: CameraStream, index: int) -> np.ndarray:
    """Frame ``index`` of ``stream`` (H, W, 3) uint8, read alone from the file (which is closed again)."""
    (block,) = list(stream.frames(np.array([index])))
    return block[0]


class CameraPanel:
    """The *Cameras* tab's widgets and what they show.

    host: the console (its selected recording, its store, its actions); door: the runtime's
    door, asked for live frames while a motion runs (anything without the two methods: none).
    """

    def __init__(self, gui: viser.GuiApi, host: ConsoleHost, door: LiveCameras | Any) -> None:
        self.host, self.door = host, door
        self.dropdown = gui.add_dropdown(
            "Camera", (NO_CAMERAS,), visible=False, hint="which camera the images show"
        )
        self.summary = gui.add_markdown(f"*{NO_CAMERAS}*")
        self.recorded = gui.add_image(
            _BLANK, label="recorded, at the timeline's instant", jpeg_quality=JPEG_QUALITY, visible=False
        )
        self.live = gui.add_image(_BLANK, label="live follower", jpeg_quality=JPEG_QUALITY, visible=False)
        self.recording: str | None = None
        self.streams: dict[str, CameraStream] = {}
        self.start = 0.0  # the recording's first time stamp [s]: the timeline's 0
        self.problem: str | None = None  # why the recording's cameras cannot be shown
        self.camera: str | None = None
        self.shown: Shown | None = None
        self.live_shown: tuple[str, float] | None = None  # (camera, time stamp [s], the loop's clock)
        self.live_names: tuple[str, ...] = ()
        self.sent = 0  # frames sent to the page (both images)
        self._t = 0.0
        self._running = False

        def chosen(event: viser.GuiEvent) -> None:
            if event.client is not None:  # an operator's choice, not the console's own
                self.choose(self.dropdown.value, event.client_id)

        self.dropdown.on_update(chosen)

    # ----------------------------------------------------------------- the console's calls
    def show_recording(self, name: str, start: float) -> None:
        """Recording ``name`` was selected (its first time stamp ``start`` [s]): its cameras'
        time stamps are read (no frames), and its frame at the timeline's 0 is shown."""
        self.recording, self.start, self.shown = name, float(start), None
        self.streams, self.problem = {}, None
        try:
            self.streams = camera_streams(self.host.store.path(name))
        except (RetouchError, OSError, KeyError, ValueError) as exc:
            self.problem = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            log.warning("cameras of '%s' cannot be shown: %s", name, self.problem)
        self._set_options()
        self.update(0.0, self._running)

    def update(self, t: float, running: bool) -> None:
        """Show the frames at the timeline's ``t`` [s] of the selected recording and, when a
        motion is ``running``, the follower's newest; send only what changed."""
        self._t, self._running = float(t), bool(running)
        names = live_names(self.door) if running else ()
        if names != self.live_names:
            self.live_names = names
            self._set_options()
        self._show_recorded()
        self._show_live()
        self.summary.content = self._describe()

    def choose(self, name: str, client: int | None = None) -> Outcome:
        """Show camera ``name`` (a view setting: any browser may change it)."""

        def run() -> str:
            self.camera = checks.choice(name, self.options(), "camera")
            self.shown = self.live_shown = None
            self.update(self._t, self._running)
            return ""

        outcome = self.host.act("camera", client, run, anyone=True)
        if not outcome.ok and self.camera is not None:  # every page shows the camera in force again
            self.dropdown.value = self.camera
        return outcome

    def options(self) -> list[str]:
        """The cameras there are: the selected recording's, then the live ones it lacks."""
        return [*self.streams, *(n for n in self.live_names if n not in self.streams)]

    # ------------------------------------------------------------------------ drawing
    def _selected(self) -> str | None:
        """The recording whose cameras are held, if it is still the console's selection."""
        loaded = self.host.loaded
        if loaded is None or self.recording is None or loaded.name != self.recording:
            return None
        return self.recording

    def _set_options(self) -> None:
        options = self.options()
        if self.camera not in options:
            self.camera = options[0] if options else None
            self.shown = self.live_shown = None
        self.dropdown.options = tuple(options) if options else (NO_CAMERAS,)
        self.dropdown.value = self.camera if self.camera is not None else NO_CAMERAS
        self.dropdown.visible = len(options) > 1

    def _show_recorded(self) -> None:
        readable = self._selected() is not None and self.problem is None
        stream = self.streams.get(self.camera) if readable else None
        if stream is None:
            self.shown = None
            self.recorded.visible = False
            return
        index = frame_at(stream.time, self.start + self._t)
        if index is None:  # before the camera's first frame: nothing of that instant to show
            self.shown = None
            self.recorded.visible = False
            return
        if self.shown is not None and (self.shown.camera, self.shown.index) == (stream.name, index):
            return
        try:
            image = read_frame(stream, index)
        except (OSError, KeyError, ValueError, RetouchError) as exc:
            self.problem = f"frame {index} of '{stream.name}' cannot be read ({exc})"
            log.warning("%s: %s", self.recording, self.problem)
            self.shown = None
            self.recorded.visible = False
            return
        self.recorded.image = fit(image)
        self.recorded.visible = True
        self.shown = Shown(stream.name, index, float(stream.time[index]))
        self.sent += 1

    def _show_live(self) -> None:
        wanted = self._running and self.camera in self.live_names
        frame = live_frame(self.door, self.camera) if wanted else None
        if frame is None:
            self.live_shown = None
            self.live.visible = False
            return
        stamp, image = frame
        if self.live_shown == (self.camera, stamp):
            return
        self.live.image = fit(image)
        self.live.visible = True
        self.live_shown = (self.camera, stamp)
        self.sent += 1

    def _describe(self) -> str:
        """The panel's line: which frame is shown, or in a few words why none is. Names and
        reasons come from the file (or the camera process): escaped, they show as text."""
        name = self._selected()
        name_md = as_markdown_text(name)
        camera = as_markdown_text(self.camera)
        if name is None:
            recorded = "no recording selected"
        elif self.problem is not None:
            recorded = f"cameras of '{name_md}': {as_markdown_text(self.problem)}"
        elif not self.streams:
            recorded = f"'{name_md}' has {NO_CAMERAS}"
        elif self.shown is None:
            recorded = f"'{name_md}' has no camera '{camera}'"
        else:
            stream = self.streams[self.shown.camera]
            height, width, _ = stream.shape
            recorded = (
                f"**{as_markdown_text(self.shown.camera)}** frame {self.shown.index + 1} / {len(stream.time)}"
                f" at {self.shown.time - self.start:.2f} s ({width}×{height})"
            )
        if not self._running:
            return recorded
        if not self.live_names:
            return f"{recorded}  \nlive: {NO_CAMERAS}"
        if self.live_shown is None:
            return f"{recorded}  \nlive: no frame of '{camera}' yet"
        return f"{recorded}  \n{live_line(self.camera, self.live_shown[1], self._loop_time())}"

    def _loop_time(self) -> float | None:
        """The loop time [s] of the state the console draws (None: a host without one)."""
        state = getattr(self.host, "state", None)
        now = getattr(state, "time", None)
        return None if now is None else float(now)
