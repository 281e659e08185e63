"""The follower's scenes by name, for the console, the commands and the benchmarks.

A scene builder is a module-level function ``builder(config) -> mujoco.MjSpec`` (the arm inside,
with :func:`~retouch_console.robot.description.build_arm_spec`'s names): picklable, so it
crosses into the loop's process in ``RuntimeOptions.scene`` as it is.
"""

from __future__ import annotations

import mujoco

from retouch_console.backend.runtime.rig import desk_scene
from retouch_console.backend.tasks.scene import SceneVariation, build_scene_spec
from retouch_console.backend.tasks.task_config import TubeTask, load_task
from retouch_console.errors import ConfigError
from retouch_console.robot.config import RobotConfig
from retouch_console.robot.description import SceneBuilder


def tube_scene(config: RobotConfig) -> mujoco.MjSpec:
    """The test-tube transfer's nominal scene (the packaged task file): desk, racks, tube."""
    return build_scene_spec(config, load_task())


def task_scene(task: TubeTask, variation: SceneVariation | None = None) -> SceneBuilder:
    """A builder of ``task``'s scene with ``variation`` (one trial's; in-process only: a closure)."""

    def build(config: RobotConfig) -> mujoco.MjSpec:
        return build_scene_spec(config, task, variation)

    return build


#: name -> builder; the names the ``--scene`` options accept.
SCENES: dict[str, SceneBuilder] = {"desk": desk_scene, "tube": tube_scene}


def scene_named(name: str) -> SceneBuilder:
    """The builder of the scene called ``name`` (one of :data:`SCENES`)."""
    try:
        return SCENES[name]
    except KeyError:
        raise ConfigError(f"unknown scene '{name}' (known: {', '.join(SCENES)})") from None
