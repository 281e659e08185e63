"""The console as one thing to open and close: the runtime, the store, the viser server, the app.

``retouch-console console`` starts one; the console's benchmarks and screenshots and the tests do
too. A first run also records the task's demonstration, so there is something to show.
"""

from __future__ import annotations

import logging

from retouch_console.backend.runtime import Runtime, RuntimeOptions
from retouch_console.backend.store import RecordingStore
from retouch_console.backend.tasks.scenes import tube_scene
from retouch_console.errors import RetouchError
from retouch_console.robot import load_robot
from retouch_console.robot.description import SceneBuilder
from retouch_console.ui.access import open_server, stop_server
from retouch_console.ui.app import ConsoleApp

#: The follower's scene the console runs on: the test-tube transfer.
TASK_SCENE: SceneBuilder = tube_scene


class ConsoleSession:
    """Runtime + store + viser server + :class:`ConsoleApp`, started together, closed together.

    token: the secret every page and websocket must present (None: none; see ui/access.py).
    allow_origins: web origins besides the console's own whose pages may use it (a proxy's).
    cameras: the cameras takes record (a runtime ``CameraChoice``; None: none).
    """

    def __init__(
        self,
        host: str,
        port: int,
        data_dir: str | None,
        *,
        paced: bool = True,
        scene: SceneBuilder | None = TASK_SCENE,
        profile: str | None = None,
        watchdog: bool | None = None,
        ports: dict[str, str | None] | None = None,
        demo: bool = True,
        token: str | None = None,
        cameras=None,
        allow_origins: tuple[str, ...] = (),
    ) -> None:
        self.host, self.port, self.data_dir, self.paced, self.scene = host, port, data_dir, paced, scene
        self.profile, self.watchdog, self.ports = profile, watchdog, dict(ports or {})
        self.demo, self.token, self.cameras = demo, token, cameras
        self.allow_origins = tuple(allow_origins)
        self.runtime = self.server = self.app = None

    def __enter__(self):
        try:
            return self._open()
        except BaseException:  # Ctrl-C or a failure while starting: close what was opened
            self.__exit__(None, None, None)
            raise

    def _open(self):
        config = load_robot()
        self.store = RecordingStore(self.data_dir)
        self.store.check_writable()
        if self.demo:
            ensure_demo(self.store, config)
        self.runtime = Runtime(
            RuntimeOptions(
                data_root=str(self.store.root),
                paced=self.paced,
                scene=self.scene,
                profile=self.profile,
                overrun_watchdog=self.watchdog,
                ports=self.ports,
                cameras=self.cameras,
            )
        )
        self.runtime.start()
        self.server = open_server(self.host, self.port, self.token, self.allow_origins)
        self.app = ConsoleApp(self.runtime, self.store, self.server, config, scene=self.scene)
        self.app.start()
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            if self.app is not None:
                self.app.close()
            if self.server is not None:
                stop_server(self.server)
        finally:
            if self.runtime is not None:
                self.runtime.stop()


def ensure_demo(store, config) -> None:
    """A first run has something to show: the task's demonstration, recorded if it is missing.

    A failure to make it is logged and the console starts without it.
    """
    log = logging.getLogger("retouch_console.console")
    try:
        from retouch_console.backend.tasks.demonstrator import DEMO_NAME, record_demonstration
    except ImportError:
        return  # no demonstrator in this build
    if store.exists(DEMO_NAME):
        return
    log.info("recording the demonstration '%s' in the simulation (first run, about a minute)", DEMO_NAME)
    try:
        name, *_ = record_demonstration(config, store)
    except RetouchError as exc:
        log.warning("could not record the demonstration: %s", exc)
        return
    log.info("demonstration saved as '%s'", name)
