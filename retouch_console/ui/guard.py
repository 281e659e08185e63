"""What a page may send: what a person can do with a widget; the server owns everything else.

viser applies a client's ``GuiUpdateMessage`` to *any* attribute of a widget's server-side
state: one message can empty a button's callback list (the emergency stop then does nothing
for everyone), replace its properties (the update thread then fails on every frame), or set a
value the widget could never show. Other message types ask the server to open a public share
tunnel, upload files or submit forms. So every frame a client sends is screened here, in the
web server's receive path, before viser decodes it for itself:

- a frame that is not one of viser's messages is dropped (one log line per connection);
- a widget update may carry only ``value``, for a widget the page shows enabled, of the type
  and within the bounds the *server's* widget has (a slider's min/max, a list's options, a
  button's click); everything else a person cannot do is refused;
- only the client holding control may act on the shared widgets, the scene's drag handle and
  the command palette; a watcher may press the emergency stop and its own *Take control*
  (its own widgets), so nothing a watcher sends changes what another page shows or uses;
- the emergency stop (its button, its hotkey) is not handed to viser's thread pool at all: it
  is pressed here, on the receiving thread, and returns at once (``on_press``);
- share-tunnel, upload and form messages are refused, as is any type this list does not name.

A refusal changes nothing on the server, is logged once per client and kind, and is counted
(``counts``); a refused value is put back on the sender's page.
"""

from __future__ import annotations

import logging
import math
import threading
import warnings
from collections import Counter
from collections.abc import Callable
from typing import Any

import viser
from viser import _messages as messages

log = logging.getLogger("retouch_console.ui.guard")

#: The longest text a person types into one field [characters].
MAX_TEXT = 4000
#: Messages any client may send: its own view's camera and answers to the server's requests.
ANYONE = frozenset({"ViewerCameraMessage", "GetRenderResponseMessage", "LocalStorageGetItemResponseMessage"})
#: Messages of the holder's hands on the 3D scene.
SCENE = frozenset({"SceneNodeClickMessage", "SceneNodeDragMessage", "ScenePointerMessage"})
TRANSFORM = frozenset(
    {"TransformControlsUpdateMessage", "TransformControlsDragStartMessage", "TransformControlsDragEndMessage"}
)
#: Messages no page of the console may send (what they ask is not the console's).
REFUSED = {
    "ShareUrlRequest": "the console is never shared through a public tunnel",
    "ShareUrlDisconnect": "the console is never shared through a public tunnel",
    "FileTransferStartUpload": "the console takes no uploads",
    "FileTransferPart": "the console takes no uploads",
    "GuiFormSubmitMessage": "the console has no forms",
    "GuiFormDirtyMessage": "the console has no forms",
}


def _finite(values: Any, length: int) -> bool:
    """True for a sequence of ``length`` finite numbers (no bools, no strings)."""
    if not isinstance(values, (list, tuple)) or len(values) != length:
        return False
    return all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in values
    )


def _number(value: Any, low: float | None, high: float | None) -> bool:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        return False
    return (low is None or value >= low) and (high is None or value <= high)


def _camera_problem(message: messages.ViewerCameraMessage) -> str | None:
    """Why a page's report of its own view is not one a browser makes, or None."""
    vectors = (message.position, 3), (message.wxyz, 4), (message.look_at, 3), (message.up_direction, 3)
    if not all(_finite(values, n) for values, n in vectors):
        return "a camera of non-finite numbers"
    if not all(_number(v, 0.0, 1e6) for v in (message.fov, message.near, message.far)):
        return "a camera's fov, near or far out of range"
    size = (message.image_width, message.image_height)
    if not all(isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 65536 for v in size):
        return "a camera image size out of range"
    return None


def value_problem(handle: Any, value: Any) -> str | None:
    """Why ``value`` is not what a person could give ``handle`` (a viser input widget), or None."""
    if isinstance(handle, viser.GuiButtonHandle):
        return None if value is True else "a button is clicked, never set"
    if isinstance(handle, (viser.GuiButtonGroupHandle, viser.GuiDropdownHandle)):
        return None if isinstance(value, str) and value in handle.options else "not one of its options"
    if isinstance(handle, viser.GuiCheckboxHandle):
        return None if isinstance(value, bool) else "a checkbox is true or false"
    if isinstance(handle, viser.GuiTextHandle):
        if not isinstance(value, str):
            return "a text field holds text"
        return None if len(value) <= MAX_TEXT else f"longer than {MAX_TEXT} characters"
    if isinstance(handle, (viser.GuiSliderHandle, viser.GuiNumberHandle)):
        return None if _number(value, handle.min, handle.max) else "not a number within its range"
    if isinstance(handle, (viser.GuiVector2Handle, viser.GuiVector3Handle, viser.GuiMultiSliderHandle)):
        if not _finite(value, len(handle.value)):
            return f"not {len(handle.value)} finite numbers"
        low, high = getattr(handle, "min", None), getattr(handle, "max", None)
        if isinstance(low, (int, float)) and isinstance(high, (int, float)):
            if not all(low <= v <= high for v in value):
                return "outside its range"
        return None
    if isinstance(handle, (viser.GuiRgbHandle, viser.GuiRgbaHandle)):
        ok = _finite(value, len(handle.value)) and all(0 <= v <= 255 for v in value)
        return None if ok else "not a colour"
    return f"a {type(handle).__name__} is not set by a page"


class MessageGuard:
    """Screens every client message of one viser server (see the module's docstring).

    ``bind`` names the server (``access.open_server`` does, as it makes it); ``attach`` names
    who may act (the holder's test); ``on_press`` names the buttons and commands that act on
    the receiving thread (the emergency stop). Until attached, only a client's own widgets and
    the messages any client may send pass.
    """

    def __init__(self) -> None:
        self._server: viser.ViserServer | None = None
        self._may_act: Callable[[int], bool] = lambda client: False
        self._tell: Callable[[int, str], None] | None = None
        self._pressed: dict[str, Callable[[int], None]] = {}
        self._lock = threading.Lock()
        self._told: set[tuple[int | None, str]] = set()
        self.counts: Counter[str] = Counter()  #: "passed", "pressed", "malformed", and each refusal's kind

    def bind(self, server: viser.ViserServer) -> None:
        """Guard ``server``'s widgets."""
        self._server = server

    def attach(self, may_act: Callable[[int], bool], tell: Callable[[int, str], None] | None = None) -> None:
        """``may_act(client)`` is True for the client holding control; ``tell(client, text)``
        shows a watcher why its click did nothing (it must not wait for anything)."""
        self._may_act, self._tell = may_act, tell

    def on_press(self, handle: Any, press: Callable[[int], None]) -> None:
        """Call ``press(client_id)`` on the receiving thread when ``handle`` (a button or a
        command) is pressed, instead of viser's callbacks: it must return at once."""
        self._pressed[handle._impl.uuid] = press

    # ------------------------------------------------------------------------------ screening
    def screen(self, client: int | None, message: messages.Message) -> bool:
        """True when ``message`` from ``client`` goes on to viser; False when it was refused or
        handled here (an e-stop press)."""
        kind = type(message).__name__
        try:
            if kind == "GuiUpdateMessage":
                reason = self._widget_update(client, message)
            elif kind == "CommandTriggerMessage":
                reason = self._command(client, message)
            elif kind == "GuiButtonHoldMessage":
                reason = self._hold(client, message)
            elif kind in TRANSFORM:
                reason = self._transform(client, message)
            elif kind in SCENE:
                reason = None if self._acts(client) else "only the client holding control acts on the scene"
            elif kind == "ViewerCameraMessage":
                reason = _camera_problem(message)
            elif kind in ANYONE:
                reason = None
            else:
                reason = REFUSED.get(kind, "not a message a page of the console sends")
        except Exception as exc:  # a message of an unexpected shape is refused, never a crash
            reason = f"could not be read ({type(exc).__name__})"
        if reason is None:
            self.counts["passed"] += 1
            return True
        if reason:  # "" = handled here (a press)
            self._refused(client, kind, reason)
        return False

    def malformed(self, client: int | None, problem: str) -> None:
        """A frame that is not a viser message: dropped, told once per connection."""
        self._refused(client, "frame", problem, counted="malformed")

    def _acts(self, client: int | None) -> bool:
        return client is not None and bool(self._may_act(client))

    def _refused(self, client: int | None, kind: str, reason: str, counted: str | None = None) -> None:
        key = counted or f"{kind}: {reason}"
        with self._lock:
            self.counts[key] += 1
            first = (client, key) not in self._told
            self._told.add((client, key))
        if first:
            log.warning("refused from client %s: %s: %s (told once)", client, kind, reason)

    def _input(self, client: int | None, uuid: str) -> tuple[Any, bool] | None:
        """(the input widget ``uuid``, whether it is the client's own), or None."""
        server = self._server
        if server is None:
            return None
        handle = server.gui._gui_input_handle_from_uuid.get(uuid)
        if handle is not None:
            return handle, False
        own = server.get_clients().get(client) if client is not None else None
        if own is not None:
            handle = own.gui._gui_input_handle_from_uuid.get(uuid)
            if handle is not None:
                return handle, True
        return None

    def _widget_update(self, client: int | None, message: messages.GuiUpdateMessage) -> str | None:
        updates = message.updates
        if not isinstance(updates, dict) or set(updates) != {"value"}:
            return "a page may only change a widget's value, never its other properties or callbacks"
        found = self._input(client, message.uuid)
        if found is None:
            return "no widget of this page has that id"
        handle, own = found
        if handle._impl.removed or handle.disabled or not handle.visible:
            return "the widget is not shown enabled"
        value = updates["value"]
        if message.uuid in self._pressed:
            if value is not True:
                return "a button is clicked, never set"
            self._press(client, message.uuid)
            return ""
        if not own and not self._acts(client):
            self._put_back(client, handle)
            return self._watching(client)
        problem = value_problem(handle, value)
        if problem is not None:
            self._put_back(client, handle)
            return problem
        return None

    def _command(self, client: int | None, message: messages.CommandTriggerMessage) -> str | None:
        if message.uuid in self._pressed:
            self._press(client, message.uuid)
            return ""
        server = self._server
        if server is None or message.uuid not in server.gui._command_handle_from_uuid:
            return "no command of this page has that id"
        return None if self._acts(client) else self._watching(client)

    def _hold(self, client: int | None, message: messages.GuiButtonHoldMessage) -> str | None:
        found = self._input(client, message.uuid)
        if found is None or not isinstance(found[0], viser.GuiButtonHandle):
            return "no button of this page has that id"
        if not _number(message.frequency, 0.0, 1000.0):
            return "not a hold frequency"
        return None if found[1] or self._acts(client) else self._watching(client)

    def _transform(self, client: int | None, message: Any) -> str | None:
        server = self._server
        if server is None or message.name not in server.scene._handle_from_transform_controls_name:
            return "no handle of this page has that name"
        if not self._acts(client):
            if type(message).__name__ == "TransformControlsDragStartMessage":
                return self._watching(client)  # told once per drag, not per pointer move
            return "only the client holding control drags the handle"
        if type(message).__name__ == "TransformControlsUpdateMessage":
            if not (_finite(message.position, 3) and _finite(message.wxyz, 4)):
                return "a handle pose of non-finite numbers"
        return None

    def _watching(self, client: int | None) -> str:
        """The refusal of a watcher's click or key, told to its page too."""
        reason = "only the client holding control uses the shared widgets and keys; press 'Take control'"
        if self._tell is not None and client is not None:
            try:
                self._tell(client, reason)
            except Exception:  # telling must never take the web server's thread down
                log.exception("telling client %s failed", client)
        return reason

    def _press(self, client: int | None, uuid: str) -> None:
        self.counts["pressed"] += 1
        try:
            self._pressed[uuid](-1 if client is None else client)
        except Exception:  # the press must never take the web server's thread down
            log.exception("a press of %s failed", uuid)

    def _put_back(self, client: int | None, handle: Any) -> None:
        """Show the server's value again on the sender's page (the page showed its own)."""
        if isinstance(handle, viser.GuiButtonHandle) or self._server is None or client is None:
            return
        page = self._server.get_clients().get(client)
        if page is not None:
            page._websock_connection.queue_message(
                messages.GuiUpdateMessage(handle._impl.uuid, {"value": handle.value})
            )


class GuardedConnection:
    """A websocket connection whose ``recv`` returns only the frames ``guard`` lets through.

    Everything else is the connection itself: viser sends, closes and reads its attributes
    through this object as it would through the connection.
    """

    def __init__(self, inner: Any, guard: MessageGuard, live: Callable[[], dict]) -> None:
        self._inner, self._guard, self._live = inner, guard, live
        self._client: int | None = None

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)

    def _client_id(self) -> int | None:
        if self._client is None:
            for client, connection in list(self._live().items()):
                if connection is self:
                    self._client = int(client)
                    break
        return self._client

    async def recv(self, *args: Any, **kwargs: Any) -> Any:
        while True:
            frame = await self._inner.recv(*args, **kwargs)
            client = self._client_id()
            if not isinstance(frame, bytes):
                self._guard.malformed(client, "a text frame (viser speaks binary msgpack)")
                continue
            try:
                # viser warns (a line per frame, quoting the page's text) where a field has the
                # wrong shape: such a frame is not from a page of the console, and is dropped.
                with warnings.catch_warnings(record=True) as shapes:
                    warnings.simplefilter("always")
                    message = messages.Message.deserialize(frame)
            except Exception as exc:
                self._guard.malformed(client, f"not a viser message ({type(exc).__name__})")
                continue
            if shapes:
                self._guard.malformed(client, f"a {type(message).__name__} with fields of the wrong shape")
                continue
            if self._guard.screen(client, message):
                return frame
