"""The rooms import one way: no file cycles, no two rooms importing each other, lower never higher.

The graph is read from the source (``ast``), so a lazy import inside a function counts as much as
one at the top of a file: both are arrows a reader has to follow.
"""

from __future__ import annotations

import ast
import pathlib
from collections import defaultdict

import retouch_console

PACKAGE = pathlib.Path(retouch_console.__file__).parent

#: The rooms from the bottom up: a room may import only rooms before it in this list.
ROOM_ORDER = [
    "errors",
    "fanout",
    "robot",
    "control",
    "edits",
    "dynamixel",
    "plants",
    "emulator",
    "store",
    "learn",
    "runtime",
    "identify",
    "tasks",
    "ui",
    "tools",
    "commands",
    "cli",
]


def module_name(path: pathlib.Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def room_of(module: str) -> str:
    parts = module.split(".")
    if len(parts) >= 3 and parts[1] == "backend":
        return parts[2]
    return parts[1] if len(parts) > 1 else "package"


def import_graph() -> dict[str, set[str]]:
    """module -> the project modules it imports (``from pkg import mod`` is an arrow to pkg.mod)."""
    modules = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    edges: dict[str, set[str]] = defaultdict(set)
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join(up + ([base] if base else []))
                submodules = [f"{base}.{alias.name}" for alias in node.names]
                found = [m for m in submodules if m in modules]
                targets = found if len(found) == len(submodules) else [base, *found]
            edges[name].update(t for t in targets if t in modules and t != name)
    return edges


def strongly_connected(edges: dict[str, set[str]]) -> list[list[str]]:
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


def test_no_file_imports_itself_through_others():
    assert strongly_connected(import_graph()) == []


def test_every_room_is_in_the_order():
    rooms = {room_of(m) for m in import_graph()} - {"package", "backend"}
    assert rooms <= set(ROOM_ORDER), f"rooms missing from ROOM_ORDER: {sorted(rooms - set(ROOM_ORDER))}"


def test_rooms_import_only_rooms_below_them():
    rank = {room: i for i, room in enumerate(ROOM_ORDER)}
    upward = sorted(
        f"{a} -> {b}"
        for a, targets in import_graph().items()
        for b in targets
        if room_of(a) in rank and room_of(b) in rank and rank[room_of(b)] > rank[room_of(a)]
    )
    assert upward == []


def test_the_control_core_imports_only_errors_and_the_robot_description():
    graph = import_graph()
    reached = {room_of(b) for a, targets in graph.items() if room_of(a) == "control" for b in targets}
    assert reached <= {"control", "errors", "robot"}
