"""One source, two ways to run it: the control core's kernels compiled by numba, or interpreted.

Every per-tick function of the control core (the nominal model's J and g, the observers, the
laws, the clamp, the whole tick) is plain Python on scalars and numpy arrays, decorated with
:func:`kernel`. Where numba imports and ``RETOUCH_NO_JIT`` is unset or ``0`` (:func:`enabled`)
the compiled functions run; else their uncompiled twins (:func:`uncompiled`): the same code
objects run by the interpreter, calling each other's twins, so that a debugger can step through
the tick and a broken numba install still runs. ``tests/control/test_reference_ticks.py`` runs
every controller both ways against a plain reference.

Compiled code is cached on disk next to the module (or in ``NUMBA_CACHE_DIR``); where neither is
writable a kernel is compiled in memory once per process instead.
"""

from __future__ import annotations

import os
import sys
import types
from collections.abc import Callable
from typing import Any

try:  # optional at run time: without it the uncompiled twins run
    import numba
except ImportError:  # pragma: no cover - numba is a dependency; this keeps a broken install running
    numba = None

#: Set to 1 to run the uncompiled twins (tests run both; a debugging aid).
ENV_SWITCH = "RETOUCH_NO_JIT"

#: (compiled, plain function) of every kernel, in definition order
_KERNELS: list[tuple[Any, types.FunctionType]] = []
_twins: dict[int, Callable] = {}
_twins_built = 0


def enabled() -> bool:
    """True when the compiled kernels run: numba imports and ``RETOUCH_NO_JIT`` is unset/0."""
    return numba is not None and os.environ.get(ENV_SWITCH, "0") in ("", "0")


def kernel(function: types.FunctionType | None = None, *, inline: bool = False):
    """``numba.njit(cache=True)``, or an in-memory compile where no cache folder is writable (a
    read-only install without a writable home or NUMBA_CACHE_DIR); the function itself without
    numba. The plain function stays reachable through :func:`uncompiled`. ``@kernel(inline=True)``
    inlines a small step into its callers (a call per joint costs more than its arithmetic)."""
    if function is None:
        return lambda f: kernel(f, inline=inline)
    if numba is None:
        compiled = function
    else:
        # error_model "numpy": x/0 gives inf or nan (as the twin's numpy floats do, and the tick
        # then reports a non-finite torque) instead of raising; it also saves a test per division
        options = {"error_model": "numpy", **({"inline": "always"} if inline else {})}
        try:
            compiled = numba.njit(cache=True, **options)(function)
        except RuntimeError:  # "cannot cache function ...: no locator available"
            compiled = numba.njit(**options)(function)
    _KERNELS.append((compiled, function))
    return compiled


def uncompiled(compiled: Callable) -> Callable:
    """The interpreted twin of a :func:`kernel`: its code with globals in which every kernel is
    replaced by its twin (so the whole call tree runs uncompiled)."""
    global _twins_built
    if _twins_built != len(_KERNELS):  # a kernel module was imported since: rebuild all twins
        spaces: dict[int, dict[str, Any]] = {}
        for _, plain in _KERNELS:
            module = sys.modules[plain.__module__].__dict__
            spaces.setdefault(id(module), dict(module))
        twins: dict[int, Callable] = {}
        for made, plain in _KERNELS:
            space = spaces[id(sys.modules[plain.__module__].__dict__)]
            twins[id(made)] = types.FunctionType(
                plain.__code__, space, plain.__name__, plain.__defaults__, plain.__closure__
            )
        for space in spaces.values():
            for name, value in space.items():
                if id(value) in twins:  # a kernel (the kernels live as long as their modules)
                    space[name] = twins[id(value)]
        _twins.clear()
        _twins.update(twins)
        _twins_built = len(_KERNELS)
    return _twins[id(compiled)]


def pick(compiled: Callable) -> Callable:
    """The kernel as it runs now: compiled when :func:`enabled`, else its uncompiled twin."""
    return compiled if enabled() else uncompiled(compiled)
