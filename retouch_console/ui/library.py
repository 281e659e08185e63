"""The *Library* tab: curate the data folder (labels, names, the trash, sort, filter, lineage).

Everything here reads metadata only (the store's listing, cached per file), so the tab stays
fast with a thousand recordings; edits go through the store (:mod:`...store.labels`), which
never touches the recorded arrays. The widgets forward to :class:`LibraryPanel` methods that
take the acting client's id; the console checks who holds control (``app.act``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import viser

from retouch_console.backend.runtime import Mode
from retouch_console.backend.store.labels import lineage, parse_tags
from retouch_console.backend.store.recording import QUALITIES, RecordingMeta
from retouch_console.errors import RefusedError
from retouch_console.ui.host import ConsoleHost, Outcome
from retouch_console.ui.text import as_markdown_code, as_markdown_text

if TYPE_CHECKING:
    from retouch_console.backend.store.info import RecordingInfo

#: Sort keys of the list: label -> key of a RecordingInfo (newest first for dates).
SORTS = ("newest", "oldest", "name", "duration", "quality")
#: Rows of the list shown at once (the rest is counted, not sent: the page stays light).
PAGE_ROWS = 40
QUALITY_MARK = {"accepted": "✔", "rejected": "✘", "unlabelled": "·"}


def origin_label(meta: RecordingMeta) -> str:
    """What made a recording, by the name ``list`` and the file use (recorded, copied, sped-up,
    retouched, re-timed, imported); a bilateral replay of a recording is "copied"."""
    if meta.operation == "copied" or (meta.operation == "recorded" and meta.controller == "motion-copying"):
        return "copied"
    return meta.operation


@dataclass(frozen=True)
class Query:
    """What the list shows: text in the name, notes or tags; a quality (or "any"); the sort."""

    text: str = ""
    quality: str = "any"
    sort: str = "newest"
    trash: bool = False


def filtered(infos: Sequence[RecordingInfo], query: Query) -> list[RecordingInfo]:
    """The recordings matching ``query``, sorted (unreadable files last, by name)."""
    text = query.text.strip().lower()
    good = [i for i in infos if i.meta is not None]
    bad = sorted((i for i in infos if i.meta is None), key=lambda i: i.name)
    if query.quality != "any":
        good = [i for i in good if i.meta.quality == query.quality]
        bad = []
    if text:
        good = [i for i in good if text in _haystack(i)]
        bad = [i for i in bad if text in i.name.lower()]
    keys: dict[str, Callable] = {
        "newest": lambda i: i.meta.created,
        "oldest": lambda i: i.meta.created,
        "name": lambda i: i.name,
        "duration": lambda i: i.duration or 0.0,
        # a file may hold any quality: an unknown one sorts last instead of failing the list
        "quality": lambda i: (_rank(i.meta.quality), i.name),
    }
    good.sort(key=keys[query.sort], reverse=query.sort in ("newest", "duration"))
    return good + bad


def _rank(quality: str) -> int:
    return QUALITIES.index(quality) if quality in QUALITIES else len(QUALITIES)


def _haystack(info: RecordingInfo) -> str:
    """The text a search looks in: name, origin, parent, notes and tags, lower case."""
    m = info.meta
    return " ".join((info.name, origin_label(m), m.parent or "", m.notes, *m.tags)).lower()


def row_markdown(info: RecordingInfo, selected: bool = False) -> str:
    """One line of the list: quality, name, duration, speed, origin, parent, tags (▶: the
    selected one). What the file says is escaped: it shows as text, never as markup."""
    name = ("▶ " if selected else "") + as_markdown_text(info.name)
    if info.meta is None:
        return f"- **{name}**: unreadable ({as_markdown_text(info.error)})"
    m = info.meta
    incomplete = " (incomplete)" if m.incomplete else ""
    parent = f" of {as_markdown_text(m.parent)}" if m.parent else ""
    tags = " · " + " ".join(as_markdown_code(t) for t in m.tags) if m.tags else ""
    return (
        f"- {QUALITY_MARK.get(m.quality, '·')} **{name}**: {info.duration:.1f} s · ×{m.speed_factor:g}"
        f" · {as_markdown_text(origin_label(m))}{incomplete}{parent}{tags}"
    )


def lineage_markdown(infos: Sequence[RecordingInfo], focus: str | None, limit: int = 60) -> str:
    """The lineage tree (which recording came from which, by what) of ``focus``'s family."""
    roots = lineage(infos)
    if focus is not None:
        family = [r for r in roots if _contains(r, focus)]
        roots = family or roots
    lines: list[str] = []

    def walk(node, depth: int) -> None:
        if len(lines) >= limit:
            return
        mark = "**" if node.name == focus else ""
        how = "" if depth == 0 else f"{as_markdown_text(node.operation)} → "
        name = as_markdown_text(node.name)
        lines.append(f"{'&nbsp;' * 4 * depth}{'└ ' if depth else ''}{how}{mark}{name}{mark}")
        for child in node.children:
            walk(child, depth + 1)

    for root in roots[:limit]:
        walk(root, 0)
    return "  \n".join(lines) if lines else "*no recordings*"


def _contains(node, name: str) -> bool:
    return node.name == name or any(_contains(c, name) for c in node.children)


class LibraryPanel:
    """The Library tab's widgets and actions. ``app`` is the console (store, selection, act)."""

    def __init__(self, gui: viser.GuiApi, app: ConsoleHost) -> None:
        self.app = app
        self.query = Query()
        self.undo: list[tuple[str, str]] = []  # (name in the trash, original name), newest last
        self.infos: list[RecordingInfo] = []
        self.shown: list[RecordingInfo] = []
        with gui.add_folder("Find"):
            self.search = gui.add_text("Search", "", hint="name, origin, parent, notes or tags")
            self.quality_filter = gui.add_dropdown("Quality", ("any", *QUALITIES))
            self.sort = gui.add_dropdown("Sort", SORTS)
            self.count = gui.add_markdown("")
        with gui.add_folder("Selected recording"):
            self.name = gui.add_text("Name", "", hint="edit and press Rename")
            self.quality = gui.add_button_group("Quality", ("Accept", "Reject", "Unlabel"))
            self.tags = gui.add_text("Tags", "", hint="comma-separated")
            self.notes = gui.add_text("Notes", "", multiline=True)
            self.edit_buttons = gui.add_button_group("Edit", ("Rename", "Save labels", "Delete"))
            self.undo_button = gui.add_button("Undo delete", icon=viser.Icon.ARROW_BACK_UP, disabled=True)
        with gui.add_folder("Lineage", expand_by_default=False):
            self.tree = gui.add_markdown("")
        with gui.add_folder("List"):
            self.listing = gui.add_markdown("")
        self.search.on_update(lambda e: self._requery(text=self.search.value))
        self.quality_filter.on_update(lambda e: self._requery(quality=self.quality_filter.value))
        self.sort.on_update(lambda e: self._requery(sort=self.sort.value))
        self.quality.on_click(self._on_quality)
        self.edit_buttons.on_click(self._on_edit)
        self.undo_button.on_click(lambda e: self.undo_delete(e.client_id))

    # widgets -> actions
    def _on_quality(self, event: viser.GuiEvent) -> None:
        verdict = {"Accept": "accepted", "Reject": "rejected", "Unlabel": "unlabelled"}[event.target.value]
        self.set_quality(verdict, event.client_id)

    def _on_edit(self, event: viser.GuiEvent) -> None:
        if event.target.value == "Rename":
            self.rename(self.name.value, event.client_id)
        elif event.target.value == "Save labels":
            self.save_labels(self.tags.value, self.notes.value, event.client_id)
        else:
            self.delete(event.client_id)

    def _requery(self, **changes) -> None:
        self.query = Query(**{**self.query.__dict__, **changes})
        self.render()

    # actions (each refused or done whole, through the console's act)
    def _selected(self) -> str:
        loaded = self.app.loaded
        if loaded is None:
            raise RefusedError("select a recording first")
        self._idle()
        return loaded.name

    def _idle(self) -> None:
        mode = self.app.state.mode
        if mode != Mode.IDLE:
            raise RefusedError(f"the library is editable when no motion runs ({mode} runs)")

    def set_quality(self, quality: str, client: int | None = None) -> Outcome:
        """Label the selected recording accepted / rejected / unlabelled."""

        def run() -> str:
            name = self._selected()
            meta = self.app.store.info(name).meta
            self.app.store.set_labels(name, quality, meta.notes, meta.tags)
            self._reload(name)
            return f"'{name}' is {quality}"

        return self.app.act("quality", client, run)

    def save_labels(self, tags: str, notes: str, client: int | None = None) -> Outcome:
        """Store the selected recording's tags (comma-separated) and notes."""

        def run() -> str:
            name = self._selected()
            meta = self.app.store.info(name).meta
            self.app.store.set_labels(name, meta.quality, notes, parse_tags(tags))
            self._reload(name)
            return f"labels of '{name}' saved"

        return self.app.act("labels", client, run)

    def rename(self, new: str, client: int | None = None) -> Outcome:
        """Rename the selected recording (its children's parent follows)."""

        def run() -> str:
            old = self._selected()
            new_name = new.strip()
            if new_name == old:
                raise RefusedError(f"'{old}' has that name already")
            stored = self.app.store.rename(old, new_name)  # "x.h5" is stored as "x"
            self._reload(stored)
            return f"renamed '{old}' to '{stored}'"

        return self.app.act("rename", client, run)

    def delete(self, client: int | None = None) -> Outcome:
        """Move the selected recording into the trash (Undo delete brings it back)."""

        def run() -> str:
            name = self._selected()
            trashed = self.app.store.trash(name)
            self.undo.append((trashed, name))
            self.undo_button.disabled = False
            self.app.loaded = None
            self.app.refresh_recordings(None)
            remaining = self.app.recording_names
            if remaining:
                self.app.select(self.app.latest_name(), None)
            return f"'{name}' moved to the trash (Undo delete brings it back)"

        return self.app.act("delete", client, run)

    def undo_delete(self, client: int | None = None) -> Outcome:
        """Bring the last deleted recording back and select it."""

        def run() -> str:
            if not self.undo:
                raise RefusedError("nothing to undo")
            self._idle()
            trashed, name = self.undo[-1]
            self.app.store.restore(trashed, name)
            self.undo.pop()
            self.undo_button.disabled = not self.undo
            self._reload(name)
            return f"'{name}' is back"

        return self.app.act("undo delete", client, run)

    def _reload(self, name: str) -> None:
        self.app.refresh_recordings(None)
        self.app.select(name, None)

    # the console -> widgets
    def set_infos(self, infos: list[RecordingInfo]) -> None:
        """A new listing of the store (metadata only)."""
        self.infos = infos
        self.render()

    def show_selected(self, name: str | None, meta: RecordingMeta | None) -> None:
        """The selected recording's labels in the edit fields."""
        self.name.value = name or ""
        self.tags.value = ", ".join(meta.tags) if meta is not None else ""
        self.notes.value = meta.notes if meta is not None else ""
        self.tree.content = lineage_markdown(self.infos, name)
        self.render()

    def render(self) -> None:
        """The list's page and count, for the current query."""
        self.shown = filtered(self.infos, self.query)
        selected = self.app.loaded.name if self.app.loaded is not None else None
        rows = [row_markdown(i, i.name == selected) for i in self.shown[:PAGE_ROWS]]
        self.listing.content = "\n".join(rows) if rows else "*no recordings match*"
        more = len(self.shown) - PAGE_ROWS
        trashed = len(self.undo)
        self.count.content = (
            f"{len(self.shown)} of {len(self.infos)} recordings"
            + (f" ({more} more below: refine the search)" if more > 0 else "")
            + (f" · {trashed} deleted this session" if trashed else "")
        )
