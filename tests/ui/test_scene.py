"""The 3D scene's world: a task scene's geoms drawn as few batched meshes, placed as MuJoCo has them."""

import mujoco
import numpy as np
import pytest
import viser

from retouch_console.backend.tasks.scenes import tube_scene
from retouch_console.robot import load_robot
from retouch_console.tools.console_driver import free_port
from retouch_console.ui.arm_geometry import BOX, CYLINDER, SPHERE
from retouch_console.ui.scene import ConsoleScene, world_shape


@pytest.mark.parametrize(
    ("geom_type", "size", "kind", "scale"),
    [
        (mujoco.mjtGeom.mjGEOM_BOX, (0.1, 0.2, 0.3), BOX, (0.2, 0.4, 0.6)),
        (mujoco.mjtGeom.mjGEOM_CYLINDER, (0.01, 0.09, 0.0), CYLINDER, (0.01, 0.01, 0.18)),
        (mujoco.mjtGeom.mjGEOM_SPHERE, (0.05, 0.0, 0.0), SPHERE, (0.05, 0.05, 0.05)),
    ],
)
def test_world_shapes_scale_the_unit_meshes(geom_type, size, kind, scale):
    got_kind, got_scale = world_shape(int(geom_type), np.array(size))
    assert got_kind == kind and np.allclose(got_scale, scale)


@pytest.mark.parametrize("geom_type", [mujoco.mjtGeom.mjGEOM_MESH, mujoco.mjtGeom.mjGEOM_PLANE])
def test_meshes_and_planes_are_not_drawn(geom_type):
    # A plane is the floor: the ground grid draws it.
    assert world_shape(int(geom_type), np.ones(3)) is None


@pytest.fixture(scope="module")
def drawn_world():
    """The tube scene drawn on a server, with every batched mesh the scene asked for."""
    config = load_robot()
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    calls = []
    add = server.scene.add_batched_meshes_simple

    def recording_add(name, *args, **kwargs):
        calls.append((name, kwargs))
        return add(name, *args, **kwargs)

    server.scene.add_batched_meshes_simple = recording_add
    spec = tube_scene(config)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    links = {link.name for link in config.links}
    arm = {b for b in range(model.nbody) if model.body(b).name in links}
    scene = ConsoleScene(server, config)
    calls.clear()  # the arms' meshes
    scene.add_world(model, data, arm)
    yield model, arm, scene, [c for c in calls if c[0].startswith("/world/")]
    server.stop()


def test_each_body_is_a_few_batched_meshes_holding_every_visible_geom(drawn_world):
    model, arm, scene, calls = drawn_world
    visible = [
        g
        for g in range(model.ngeom)
        if model.geom_bodyid[g] not in arm
        and model.geom_rgba[g][3] > 0
        and model.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE
    ]
    assert sum(len(kw["batched_positions"]) for _, kw in calls) == len(visible)
    bodies = {name.split("/")[2] for name, _ in calls}
    assert len(calls) <= 2 * len(bodies)  # one per shape kind and opacity, not one per geom
    assert "tube" in scene.bodies  # the free body moves as a frame


def test_rack_boxes_sit_where_mujoco_puts_them(drawn_world):
    model, _, _, calls = drawn_world
    rack = model.body("rack_A").id
    boxes = [g for g in range(model.ngeom) if model.geom_bodyid[g] == rack]
    (kw,) = [kw for name, kw in calls if name.startswith("/world/rack_A/")]
    assert np.allclose(kw["batched_positions"], model.geom_pos[boxes])
    assert np.allclose(kw["batched_scales"], 2.0 * model.geom_size[boxes])
