"""``retouch-console bench NAME``: every listed benchmark resolves to a function of the tools room."""

import importlib

import pytest

from retouch_console.cli import main
from retouch_console.commands.bench import BENCHMARKS

NAMES = (
    "bus", "cluster", "console", "control", "edits", "free-arm", "headless", "recordings", "runtime", "soak",
    "tube-pd",
)


def test_the_benchmark_names_are_kept():
    assert sorted(BENCHMARKS) == sorted(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_each_benchmark_is_a_function_in_the_tools_room(name):
    module_name, function_name = BENCHMARKS[name]
    assert module_name.startswith("retouch_console.tools.")
    assert callable(getattr(importlib.import_module(module_name), function_name))


def test_an_unknown_benchmark_is_refused_with_the_known_names(capsys):
    assert main(["bench", "nosuch"]) != 0
    err = capsys.readouterr().err
    assert "unknown benchmark 'nosuch'" in err and "tube-pd" in err
