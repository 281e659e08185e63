"""Every message type of viser's protocol, against every widget, from a watcher and the holder:
nothing changes what another page sees or what the e-stop does.

Two raw websocket clients speak to a console on the simulation. Each sends messages of every
type a page can send (widget updates with any property, commands, button holds, handle drags,
scene clicks and drags, pointer events, cameras, render and storage answers, share, upload and
form requests) with fields drawn from the targets the console has (every widget, command and
handle id, the other page's own widgets) and hostile values, plus frames that are not messages.

- The watcher: every widget, command and handle of the server and of both pages is as before,
  value, properties and callbacks (0 changes); no command reaches the loop.
- The holder: callbacks and property objects are as before; every value is one the server's
  widget could hold. Then the e-stop, pressed by the watcher, still stops the loop.
Before the guard, one widget update from the watcher emptied the e-stop's callbacks.
"""

from __future__ import annotations

import math
import random
import typing

import msgspec
import pytest
from viser import _messages as messages

from retouch_console.ui.guard import value_problem
from tests.ui.conftest import record_take, running_console, settle, wait_for
from tests.ui.test_fuzz import Client, crashes, quiet  # noqa: F401 (crashes: a fixture)
from tests.waiting import wait_until

pytestmark = pytest.mark.slow

MESSAGES_PER_PHASE = 1500
#: Every message type a page of viser 1.1 sends.
PAGE_TYPES = (
    "GuiUpdateMessage", "CommandTriggerMessage", "GuiButtonHoldMessage", "TransformControlsUpdateMessage",
    "TransformControlsDragStartMessage", "TransformControlsDragEndMessage", "SceneNodeClickMessage",
    "SceneNodeDragMessage", "ScenePointerMessage", "ViewerCameraMessage", "GetRenderResponseMessage",
    "LocalStorageGetItemResponseMessage", "ShareUrlRequest", "ShareUrlDisconnect", "FileTransferStartUpload",
    "FileTransferPart", "GuiFormSubmitMessage", "GuiFormDirtyMessage",
)  # fmt: skip
NUMBERS = [math.nan, math.inf, -math.inf, 1e308, -1e308, 0, -1, 0.25, 0.5, 1, 2.5, 1e9, -0.0, True]
VALUES = [
    *NUMBERS,
    "abc",
    "",
    "x" * 5000,
    "../../etc/passwd",
    None,
    False,
    [],
    {},
    [1, 2, 3],
    [0.1, 0.2, 0.3],
]
#: Widget properties a page might try to set (viser's state fields, props, nonsense).
PROPERTIES = [
    "value", "update_cb", "props", "sync_cb", "removed", "is_button", "parent_container_id", "uuid",
    "update_timestamp", "hold_cbs_from_freq", "min", "max", "options", "disabled", "visible", "label", "nope",
]  # fmt: skip


def targets(app) -> dict[str, list[str]]:
    """Every id a message can name: widgets and commands (the server's and each page's), handles."""
    server = app.server
    guis = [server.gui, *(client.gui for client in server.get_clients().values())]
    widgets = [uuid for gui in guis for uuid in gui._gui_input_handle_from_uuid]
    commands = [uuid for gui in guis for uuid in gui._command_handle_from_uuid]
    names = (
        list(server.scene._handle_from_transform_controls_name)
        + list(server.scene._handle_from_node_name)[:20]
    )
    return {"uuid": widgets + commands + ["no-such-id"], "name": names + ["/nowhere"]}


def field_value(rng: random.Random, name: str, hint, ids: dict[str, list[str]]):
    """A value for a message field: a real target or a hostile one, of the field's type or not."""
    if rng.random() < 0.08:
        return rng.choice(VALUES)  # any type
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is typing.Union:
        return None if rng.random() < 0.3 else field_value(rng, name, args[0], ids)
    if origin is typing.Literal:
        return rng.choice([*args, "nonsense"])
    if origin is tuple:
        length = len(args) if args and args[-1] is not Ellipsis else rng.randint(0, 3)
        inner = args[0] if args else float
        return [field_value(rng, name, inner, ids) for _ in range(length)]
    if name in ("uuid", "source_component_uuid"):
        return rng.choice(ids["uuid"])
    if name == "name":
        return rng.choice(ids["name"])
    if hint is str:
        return rng.choice(["", "owner", "../x", "<img src=x>", "a" * 300])
    if hint is bytes:
        return rng.randbytes(rng.randint(0, 64))
    if hint in (int, float):
        return rng.choice(NUMBERS) if rng.random() < 0.6 else rng.uniform(-2, 2)
    if name == "updates":
        keys = ["value"] if rng.random() < 0.5 else rng.sample(PROPERTIES, rng.randint(1, 3))
        return {key: rng.choice(VALUES) for key in keys}
    return rng.choice(VALUES)


def page_message(rng: random.Random, ids: dict[str, list[str]]) -> bytes | str:
    """One frame: a message of any type a page sends, or (one in 20) a frame that is none."""
    if rng.random() < 0.05:
        return rng.choice(
            ["text", rng.randbytes(12), msgspec.msgpack.encode([1, 2]), msgspec.msgpack.encode({})]
        )
    kind = rng.choice(PAGE_TYPES)
    cls = getattr(messages, kind)
    hints = typing.get_type_hints(cls)
    body = {"type": kind}
    for field in cls.__dataclass_fields__:
        if rng.random() < 0.03:
            continue  # a field left out
        body[field] = field_value(rng, field, hints[field], ids)
    return msgspec.msgpack.encode(body)


def snapshot(app, *, values: bool) -> dict:
    """What every widget, command and handle is: its value and properties (``values``), and
    always its callbacks and property object."""
    server = app.server
    seen = {}
    guis = [("server", server.gui)] + [(f"page {c}", h.gui) for c, h in server.get_clients().items()]
    for where, gui in guis:
        for uuid, handle in gui._gui_input_handle_from_uuid.items():
            impl = handle._impl
            shape = (
                where, id(impl.props), tuple(map(id, impl.update_cb)), id(impl.sync_cb), impl.removed,
                impl.is_button, impl.parent_container_id, tuple(sorted(vars(impl))),
                repr(getattr(impl, "hold_cbs_from_freq", None)),
            )  # fmt: skip
            seen[uuid] = shape + ((repr(impl.value), repr(impl.props)) if values else ())
        for uuid, command in gui._command_handle_from_uuid.items():
            seen[uuid] = (where, tuple(map(id, command._impl.trigger_cb)), repr(command._impl.props))
    for name, handle in server.scene._handle_from_transform_controls_name.items():
        aux = handle._impl_aux
        callbacks = (tuple(map(id, aux.update_cb)), id(aux.sync_cb))
        pose = (tuple(handle.position), tuple(handle.wxyz)) if values else ()
        seen[name] = callbacks + pose
    return seen


def changes(before: dict, after: dict) -> list[str]:
    return [key for key in before.keys() | after.keys() if before.get(key) != after.get(key)]


@pytest.fixture(scope="module")
def pages(tmp_path_factory, crashes):  # noqa: F811
    with running_console(tmp_path_factory.mktemp("fuzz-protocol"), paced=False) as app:
        record_take(app, seconds=0.5)
        sent: list[tuple[str, object]] = []
        who = ["nobody"]
        send = app.runtime.send

        def recording_send(command, **kwargs):
            sent.append((who[0], command))
            return send(command, **kwargs)

        app.runtime.send = recording_send
        port = app.server.get_port()
        holder = Client(port)
        wait_until(lambda: len(app.arbiter.clients) == 1, what="the holder")
        watcher = Client(port)
        wait_until(lambda: len(app.arbiter.clients) == 2, what="the watcher")
        holder_id, watcher_id = app.arbiter.clients
        assert app.arbiter.holder == holder_id
        yield app, holder, watcher, watcher_id, sent, who
        holder.close()
        watcher.close()


def fuzz(app, client: Client, seed: int, exclude: set[str]) -> int:
    rng = random.Random(seed)
    ids = targets(app)
    ids["uuid"] = [uuid for uuid in ids["uuid"] if uuid not in exclude]
    for _ in range(MESSAGES_PER_PHASE):
        assert client.send_frame(page_message(rng, ids))
    return MESSAGES_PER_PHASE


def counting(app) -> list:
    """A counter of the console's actions (quiet() waits until it stops moving)."""
    acted = [0]
    act = app.act

    def counted(*args, **kwargs):
        acted[0] += 1
        return act(*args, **kwargs)

    app.act = counted
    return acted


def own_take_control(app, client_id: int) -> str:
    return app._client_widgets[client_id][2]._impl.uuid


def fuzzed_phase(app, client: Client, seed: int, exclude: set[str], who: list, name: str, *, values: bool):
    """From idle, ``client`` fuzzes (as ``name``) until the console goes quiet; the snapshot of
    before (:func:`snapshot`)."""
    settle(app)
    acted = counting(app)
    before = snapshot(app, values=values)
    who[0] = name
    fuzz(app, client, seed, exclude)
    quiet(app, acted)
    who[0] = "nobody"
    return before


def the_watchers_estop_stops(app, watcher: Client) -> None:
    watcher.send({"type": "GuiUpdateMessage", "uuid": app.estop._impl.uuid, "updates": {"value": True}})
    wait_until(lambda: app.runtime.state().safety.state != "ok", what="the watcher's e-stop")
    settle(app)


def test_a_watcher_changes_nothing_any_page_sees(pages, crashes):  # noqa: F811
    app, holder, watcher, watcher_id, sent, who = pages
    # its own Take control would make it the holder (allowed), and its e-stop is tried below
    exclude = {own_take_control(app, watcher_id), app.estop._impl.uuid, app.push_pad.estop_command._impl.uuid}
    before = fuzzed_phase(app, watcher, 7, exclude, who, "watcher", values=True)
    after = snapshot(app, values=True)
    changed = changes(before, after)
    reached = [command for sender, command in sent if sender == "watcher"]
    counts = app.guard.counts
    print(
        f"\nwatcher: {MESSAGES_PER_PHASE} messages of {len(PAGE_TYPES)} types, changes {len(changed)}, "
        f"commands that reached the loop {len(reached)}, refused {sum(counts.values()) - counts['passed']}, "
        f"crashes {crashes.count}"
    )
    assert changed == [] and reached == []
    assert not watcher.closed.is_set() and app.runtime.running
    assert crashes.count == 0, crashes.seen[:3]
    the_watchers_estop_stops(app, watcher)  # and the e-stop still works, from the watcher


def test_the_holder_changes_no_callback_or_property_and_sets_only_bounded_values(pages, crashes):  # noqa: F811
    app, holder, watcher, watcher_id, sent, who = pages
    before = fuzzed_phase(app, holder, 11, {own_take_control(app, watcher_id)}, who, "holder", values=False)
    settle(app)
    after = snapshot(app, values=False)
    changed = changes(before, after)
    out_of_bounds = [
        (uuid, handle.value)
        for uuid, handle in app.server.gui._gui_input_handle_from_uuid.items()
        if value_problem(handle, handle.value) is not None and not handle._impl.is_button
    ]
    print(
        f"\nholder: {MESSAGES_PER_PHASE} messages, callback or property changes {len(changed)}, "
        f"values out of bounds {len(out_of_bounds)}, "
        f"commands that reached the loop {sum(s == 'holder' for s, _ in sent)}, "
        f"crashes {crashes.count}"
    )
    assert changed == [] and out_of_bounds == []
    assert not holder.closed.is_set() and app.runtime.running and crashes.count == 0, crashes.seen[:3]
    the_watchers_estop_stops(app, watcher)
    assert app.select(app.latest_name()).ok and app.play().ok  # a working console still
    wait_for(app, lambda s: s.mode.name == "IDLE", what="the play to end")
