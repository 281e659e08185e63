"""A watcher's typing never becomes the holder's input: the Library's Name, Tags and Notes and
the segment fields are the holder's; a watcher's edit is refused and put back on its page.

Before, the fields were one value for every page: a watcher's edit of Name was what the holder's
Rename then used.
"""

from __future__ import annotations

import pytest

from tests.ui.conftest import record_take, running_console, settle
from tests.ui.test_fuzz import Client
from tests.waiting import wait_until

pytestmark = pytest.mark.slow


def test_a_watchers_edits_never_reach_the_holders_rename_or_labels(tmp_path):
    with running_console(tmp_path, paced=False) as app:
        name = record_take(app, seconds=0.3)
        settle(app)
        assert app.select(name).ok
        port = app.server.get_port()
        holder = Client(port)
        wait_until(lambda: len(app.arbiter.clients) == 1, what="the holder")
        watcher = Client(port)
        wait_until(lambda: len(app.arbiter.clients) == 2, what="the watcher")
        library, segment = app.library, app.segment

        def update(client: Client, handle, value) -> None:
            client.send({"type": "GuiUpdateMessage", "uuid": handle._impl.uuid, "updates": {"value": value}})

        before = (library.name.value, library.tags.value, library.notes.value, segment.range.value)
        update(watcher, library.name, "watchers-name")
        update(watcher, library.tags, "watcher, tag")
        update(watcher, library.notes, "the watcher's notes")
        update(watcher, segment.range, (0.1, 0.2))
        update(watcher, library.edit_buttons, "Rename")
        wait_until(
            lambda: sum(app.guard.counts.values()) - app.guard.counts["passed"] >= 5, what="the refusals"
        )
        assert (library.name.value, library.tags.value, library.notes.value, segment.range.value) == before
        assert app.store.exists(name) and not app.store.exists("watchers-name")
        update(holder, library.name, "holders-name")
        wait_until(lambda: library.name.value == "holders-name", what="the holder's edit")
        update(holder, library.edit_buttons, "Rename")
        wait_until(lambda: app.store.exists("holders-name"), what="the holder's rename")
        assert not app.store.exists("watchers-name")
        holder.close()
        watcher.close()
