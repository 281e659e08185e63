"""The Ray fan-out: every call a Ray task, on a local Ray this command starts or on a cluster.

A task whose worker dies (killed, its node gone) runs again (``RETRIES``); its result is taken
once, by index, so nothing counts twice. Shared arguments go to the object store once
(:meth:`RayFanout.put`): a worker reads no file of the data folder, so a cluster needs no
shared disk. Threads inside a worker are pinned to one (``WORKER_ENV``): the parallelism is the
workers', and a trial's floating-point sums do not depend on a thread count.
"""

from __future__ import annotations

import logging
import os
import socket
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from retouch_console.backend.fanout.base import Fanout
from retouch_console.errors import ConfigError, RetouchError

#: Times Ray runs a task again after its worker died (not after the task raised: a trial's
#: exception is a verdict about the trial, and running it again would give the same).
RETRIES = 3
#: Seconds to wait for a cluster's address to answer before saying it does not.
CONNECT_SECONDS = 5.0
#: Port of a Ray cluster's head when an address names none (``ray start --head``'s default).
HEAD_PORT = 6379
#: Port of a Ray client server (``ray://host``) when the address names none.
CLIENT_PORT = 10001
#: One thread per worker for every library that would start its own pool.
WORKER_ENV = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "NUMBA_NUM_THREADS": "1",
}
INSTALL = "pip install 'retouch-console[cluster]'"


class WorkerDied(RetouchError):
    """A call's worker died (every try, or the one try of a call that writes)."""


def _call(fn: Callable[..., Any], *args: Any) -> Any:
    """What a Ray task runs: ``fn(*args)`` (Ray resolved the shared arguments already)."""
    return fn(*args)


def import_ray(flag: str):
    """The ``ray`` module, or one line saying how to install it."""
    try:
        import ray
    except ImportError:
        raise ConfigError(f"{flag} runs the work on Ray, which is not installed: {INSTALL}") from None
    return ray


def head_of(address: str) -> tuple[str, int] | None:
    """(host, port) an address names (``host[:port]``, ``ray://host[:port]``); None for Ray's own
    words (``auto``, ``local``), which Ray resolves itself."""
    if address in ("auto", "local"):
        return None
    client = address.startswith("ray://")
    rest = address[len("ray://") :] if client else address
    host, _, port = rest.rpartition(":") if ":" in rest else (rest, "", "")
    if not host or "/" in host or not rest.isprintable() or any(c.isspace() for c in rest):
        # (printable, no spaces: the address is printed with the figures, never a terminal escape)
        raise ConfigError(f"--ray-address {address!r}: not host:port or ray://host:port")
    try:
        number = int(port) if port else (CLIENT_PORT if client else HEAD_PORT)
    except ValueError:
        raise ConfigError(f"--ray-address {address}: the port is not a number") from None
    if not 0 < number < 65536:
        raise ConfigError(f"--ray-address {address}: no such port {number}")
    return host, number


def check_answers(address: str, seconds: float = CONNECT_SECONDS) -> None:
    """One line within ``seconds`` when nothing listens at ``address``'s head."""
    head = head_of(address)
    if head is None:
        return
    try:
        with socket.create_connection(head, timeout=seconds):
            pass
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ConfigError(f"--ray-address {address}: no Ray cluster answers there ({reason})") from None


class RayFanout(Fanout):
    """Ray tasks: ``workers`` CPUs of a local Ray started here (stopped by :meth:`close`), or
    the CPUs of the cluster at ``address`` (left running)."""

    def __init__(self, workers: int | None = None, address: str | None = None) -> None:
        ray = import_ray("--ray-address" if address else "--workers")
        self._ray = ray
        env = dict(WORKER_ENV, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
        options: dict[str, Any] = {"logging_level": logging.WARNING, "log_to_driver": False}
        if address:
            check_answers(address)
            try:
                # another machine's workers get the environment through Ray's runtime_env
                ray.init(address=address, runtime_env={"env_vars": env}, **options)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                raise ConfigError(f"--ray-address {address}: {str(exc).splitlines()[0]}") from None
        else:
            # a new local Ray, even where RAY_ADDRESS or `ray start` made a cluster on this
            # machine (Ray would join it): --workers asked for one of its own
            # machine (Ray would join it): --workers asked for one of its own. Its workers
            # inherit the environment Ray starts with, so they need no runtime_env (which would
            # make Ray start fresh workers at the first task: 1.2 s more, measured)
            saved = {name: os.environ.get(name) for name in (*env, "RAY_ADDRESS", "RAY_AUTH_MODE")}
            os.environ.pop("RAY_ADDRESS", None)
            os.environ.update(env)
            # Ray's servers listen on every interface, and whoever reaches them runs code here:
            # the Ray this command starts requires its token (written to ~/.ray, mode 0600)
            os.environ["RAY_AUTH_MODE"] = "token"
            try:
                ray.init(address="local", num_cpus=workers, include_dashboard=False, **options)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                why = str(exc).splitlines()[0]
                raise ConfigError(f"--workers {workers}: Ray did not start ({why})") from None
            finally:
                for name, value in saved.items():
                    if value is None:
                        os.environ.pop(name, None)
                    else:
                        os.environ[name] = value
        self.address = address
        self.workers = max(1, int(ray.cluster_resources().get("CPU", workers or 1)))
        self._task = ray.remote(max_retries=RETRIES, retry_exceptions=False)(_call)

    def put(self, value: Any) -> Any:
        return self._ray.put(value)

    def warm_up(self, fn: Callable[[], Any]) -> None:
        # one call per CPU, not waited for: the workers import and compile while the caller
        # prepares (a worker's first trial would otherwise pay 1.5 s of it)
        self._warming = [self._task.remote(fn) for _ in range(self.workers)]

    def completed(
        self, fn: Callable[..., Any], calls: Sequence[tuple], retry: bool = True
    ) -> Iterator[tuple[int, Any]]:
        ray = self._ray
        task = self._task if retry else self._task.options(max_retries=0)
        pending = {task.remote(fn, *call): index for index, call in enumerate(calls)}
        try:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    index = pending.pop(ref)
                    yield index, self._result(ref, index)
        finally:
            # Ctrl-C, an error or a reader that stopped early: nothing goes on running
            for ref in pending:
                ray.cancel(ref, force=True)

    def _result(self, ref: Any, index: int) -> Any:
        from ray import exceptions

        try:
            return self._ray.get(ref)
        except exceptions.RayTaskError as exc:
            cause = getattr(exc, "cause", None)
            if isinstance(cause, BaseException):
                raise cause from None  # the call's own error, with its own one line
            raise RetouchError(f"call {index} failed on a worker: {str(exc).splitlines()[0]}") from None
        except (exceptions.WorkerCrashedError, exceptions.NodeDiedError, exceptions.ObjectLostError) as exc:
            raise WorkerDied(f"call {index}: its worker died ({type(exc).__name__})") from None

    def describe(self) -> str:
        where = f"the Ray cluster at {self.address}" if self.address else "a local Ray"
        return f"{where}, {self.workers} CPU{'s' if self.workers != 1 else ''}"

    def close(self) -> None:
        # a local Ray started here stops with its processes; a cluster is only left
        if self._ray.is_initialized():
            self._ray.shutdown()
