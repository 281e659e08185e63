"""The *Policies* folder of the Library tab: choose a trained policy to lead Play and ReTouch.

A policy is a folder of the data folder's ``policies/`` (made by ``retouch-console train``).
The panel lists them, shows what the chosen one was trained on (its config only: no weights
are read until it leads), and hands it to the loop by name (``SelectPolicy``): the loop's
door reads the folder, never the page. With a policy leading, Play runs it autonomously and
ReTouch lets the editor correct what it does; the leader's ghost shows its prediction and the
leader's force bars its predicted torque. Selecting a recording makes a recording lead again.
"""

from __future__ import annotations

from pathlib import Path

import viser

from retouch_console.backend.learn.policy_folder import summary_lines
from retouch_console.backend.runtime.commands import SelectPolicy
from retouch_console.errors import RefusedError, RetouchError
from retouch_console.ui import checks
from retouch_console.ui.host import ConsoleHost, Outcome
from retouch_console.ui.text import as_markdown_code

#: What the dropdown shows when the data folder has no policy.
NONE = "(no policies)"
#: Policies listed at most (a folder of thousands is a typo, not a library).
MAX_POLICIES = 200


def policy_names(root: Path) -> list[str]:
    """The policy folders in ``root/policies`` (those with a config.json), sorted."""
    folder = Path(root) / "policies"
    try:
        found = sorted(p.name for p in folder.iterdir() if (p / "config.json").is_file())
    except OSError:  # no policies folder yet
        return []
    return found[:MAX_POLICIES]


class PolicyPanel:
    """The widgets and the one action (:meth:`lead`); ``app`` is the console."""

    def __init__(self, gui: viser.GuiApi, app: ConsoleHost) -> None:
        self.app = app
        self.names: list[str] = []
        with gui.add_folder("Policies", expand_by_default=False):
            self.choice = gui.add_dropdown("Policy", (NONE,))
            self.summary = gui.add_markdown("")
            self.lead_button = gui.add_button(
                "Lead with this policy", icon=viser.Icon.ROBOT, hint="Play runs it; ReTouch corrects it"
            )
        self.choice.on_update(lambda e: self.show(self.choice.value))
        self.lead_button.on_click(lambda e: self.lead(self.choice.value, e.client_id))
        self.refresh()

    def refresh(self) -> None:
        """Re-read the data folder's policies into the dropdown."""
        self.names = policy_names(self.app.store.root)
        options = tuple(self.names) or (NONE,)
        current = self.choice.value if self.choice.value in options else options[0]
        self.choice.options = options
        self.choice.value = current
        self.show(current)

    def show(self, name: str) -> None:
        """What policy ``name`` is and what it was trained on (from its config)."""
        if name not in self.names:
            self.summary.content = "*train one: `retouch-console train NAME …`*"
            return
        try:
            lines = summary_lines(Path(self.app.store.root) / "policies" / name)
        except RetouchError as exc:
            lines = [str(exc)]
        self.summary.content = "  \n".join(as_markdown_code(line) for line in lines)

    def lead(self, name: str, client: int | None = None) -> Outcome:
        """Let policy ``name`` lead Play and ReTouch (refused unless no motion runs)."""

        def run() -> str:
            if self.app.state.mode != "idle":
                raise RefusedError(f"choose the leader when no motion runs ({self.app.state.mode} runs)")
            checks.choice(name, self.names, "policy")
            self.app.send(SelectPolicy(name))
            self.app.lead_with_policy(name)
            return f"policy '{name}' leads: Play runs it, ReTouch corrects it"

        return self.app.act("policy", client, run)
