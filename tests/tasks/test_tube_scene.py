"""The follower's scene: arm, desk, racks with 0.5 mm clearance holes, a free tube."""

import math

import mujoco
import numpy as np
import pytest

from retouch_console.backend.tasks.scene import TUBE_BODY, SceneVariation, build_scene_spec
from retouch_console.errors import ConfigError


@pytest.fixture(scope="module")
def scene(config, task):
    model = build_scene_spec(config, task).compile()
    return model, mujoco.MjData(model)


def surface(model, data, xy, start=0.3):
    """Height [m] of the first surface a ray down at (x, y) meets, and the geom's name."""
    geom = np.zeros(1, np.int32)
    dist = mujoco.mj_ray(
        model, data, np.array([xy[0], xy[1], start]), np.array([0, 0, -1.0]), None, 1, -1, geom
    )
    return start - dist, mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, geom[0])


def test_arm_is_inside_with_its_actuators(scene, config):
    model, _ = scene
    for name in config.joint_names:
        assert model.actuator(name).trnid[0] == model.joint(name).id


def test_tube_is_free_and_nothing_attaches_it(scene, config, task):
    model, _ = scene
    body = model.body(TUBE_BODY)
    assert model.jnt_type[body.jntadr[0]] == mujoco.mjtJoint.mjJNT_FREE
    assert body.mass[0] == pytest.approx(task.tube_mass)
    # The only equality constraints are the arm's finger coupling.
    mimics = sum(j.mimic is not None for j in config.all_joints)
    assert model.neq == mimics
    assert model.eq_type[0] == mujoco.mjtEq.mjEQ_JOINT


def test_hole_bore_has_the_stated_clearance(scene, task):
    model, data = scene
    mujoco.mj_forward(model, data)
    center = task.target_xy()
    radius = task.hole_diameter / 2.0
    # Straight down the hole: the desk (the tube stands on it).
    assert surface(model, data, center)[1] == "desk"
    assert surface(model, data, center + [radius * 0.97, 0.0])[1] == "desk"
    # Just outside the bore: the 45° chamfer, as far up as out (0.2 mm).
    chamfer_bottom = task.rack_height - task.top_chamfer
    height, name = surface(model, data, center + [radius + 0.0002, 0.0])
    assert name.startswith(f"rack_{task.target_rack}")
    assert height == pytest.approx(chamfer_bottom + 0.0002, abs=1e-5)
    # Beside the hole's chamfer: the rack's top face.
    height, _ = surface(model, data, center + [radius + task.top_chamfer + 0.001, 0.0])
    assert height == pytest.approx(task.rack_height, abs=1e-6)


def test_tube_stands_in_its_rack(scene, task):
    model, data = scene
    mujoco.mj_resetData(model, data)
    for _ in range(int(0.5 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    body = model.body(TUBE_BODY).id
    xy = data.xpos[body][:2]
    assert np.linalg.norm(xy - task.start_xy()) < 0.0015
    tilt = math.degrees(math.acos(abs(data.xmat[body].reshape(3, 3)[2, 2])))
    assert tilt < math.degrees(task.max_tilt)


def test_variation_moves_rack_and_tube_and_scales_friction(config, task):
    base = build_scene_spec(config, task).compile()
    moved = build_scene_spec(config, task, SceneVariation((0.001, -0.001), 1.1)).compile()
    d0, d1 = mujoco.MjData(base), mujoco.MjData(moved)
    mujoco.mj_forward(base, d0)
    mujoco.mj_forward(moved, d1)
    shift = d1.xpos[moved.body(TUBE_BODY).id] - d0.xpos[base.body(TUBE_BODY).id]
    assert shift == pytest.approx([0.001, -0.001, 0.0])
    rack = f"rack_{task.start_rack}"
    assert d1.xpos[moved.body(rack).id] - d0.xpos[base.body(rack).id] == pytest.approx([0.001, -0.001, 0.0])
    tube = base.geom("tube").id
    assert moved.geom_friction[tube][0] == pytest.approx(1.1 * base.geom_friction[tube][0])


def test_bad_variation_is_refused(config, task):
    with pytest.raises(ConfigError):
        build_scene_spec(config, task, SceneVariation((0.0, 0.0), 0.0))
