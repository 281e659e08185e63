import mujoco
import numpy as np
import pytest

from retouch_console.robot import load_robot
from retouch_console.robot.description import arm_model
from retouch_console.ui.arm_geometry import (
    BOX,
    CYLINDER,
    ArmKinematics,
    unit_box,
    unit_cylinder,
    unit_sphere,
)


@pytest.fixture(scope="module")
def kin():
    return ArmKinematics(load_robot())


@pytest.mark.parametrize("make", [unit_box, unit_cylinder])
def test_unit_meshes_face_outward_and_span_one_metre(make):
    vertices, faces = make()
    normals = np.cross(
        vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]]
    )
    centroids = vertices[faces].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", normals, centroids) > 0)
    assert np.allclose(vertices[:, 2].min(), -0.5) and np.allclose(vertices[:, 2].max(), 0.5)


def test_the_unit_sphere_faces_outward_with_radius_one():
    vertices, faces = unit_sphere()
    normals = np.cross(
        vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]]
    )
    assert np.all(np.einsum("ij,ij->i", normals, vertices[faces].mean(axis=1)) > 0)
    assert np.allclose(np.linalg.norm(vertices, axis=1), 1.0)
    assert len(np.unique(faces)) == len(vertices)  # every vertex is used


def test_every_shape_of_robot_toml_is_drawn_once(kin):
    config = kin.config
    n_shapes = sum(len(link.geometry) for link in config.links)
    drawn = sum(len(s.geom_ids) for s in kin.shapes.values())
    assert drawn == n_shapes
    boxes = sum(g.shape == "box" for link in config.links for g in link.geometry)
    assert len(kin.shapes[BOX].geom_ids) == boxes
    # a box's instance scale is its full extent from robot.toml
    first_box = next(g for link in config.links for g in link.geometry if g.shape == "box")
    assert np.allclose(kin.shapes[BOX].scales[0], first_box.size)


def test_shape_poses_match_a_full_mujoco_forward_pass(kin):
    config = kin.config
    model = arm_model(config)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(config.lower, config.upper)
        poses = kin.shape_poses(q)
        for name in config.joint_names:
            data.qpos[model.joint(name).qposadr[0]] = q[config.joint_names.index(name)]
        finger_b = next(j for j in config.all_joints if j.mimic is not None)
        data.qpos[model.joint(finger_b.name).qposadr[0]] = (
            finger_b.mimic.multiplier * q[config.joint_names.index(finger_b.mimic.joint)]
            + finger_b.mimic.offset
        )
        mujoco.mj_forward(model, data)
        for kind in (BOX, CYLINDER):
            ids = kin.shapes[kind].geom_ids
            positions, wxyzs = poses[kind]
            assert np.allclose(positions, data.geom_xpos[ids], atol=1e-9)
            for k, g in enumerate(ids):
                mat = np.empty(9)
                mujoco.mju_quat2Mat(mat, wxyzs[k])
                assert np.allclose(mat, data.geom_xmat[g], atol=1e-9)


def test_hand_pose_at_zero_is_straight_up(kin):
    position, wxyz = kin.hand_pose(np.zeros(kin.config.n_joints))
    assert position[0] == pytest.approx(0.0) and position[1] == pytest.approx(0.0)
    assert position[2] > 0.5
    assert np.allclose(wxyz, [1, 0, 0, 0])


def test_bad_angles_are_refused(kin):
    with pytest.raises(ValueError):
        kin.shape_poses(np.full(kin.config.n_joints, np.nan))
    with pytest.raises(ValueError):
        kin.shape_poses(np.zeros(3))


def test_shapes_held_by_their_links_land_where_mujoco_puts_them(kin):
    # The page composes each link's frame with its shapes' fixed poses: that must be the shape poses.
    q = np.random.default_rng(5).uniform(kin.config.lower, kin.config.upper)
    link_pos, link_quat = kin.link_poses(q)
    world = kin.shape_poses(q)
    composed = {kind: [] for kind in (BOX, CYLINDER)}
    for k, link in enumerate(kin.links):
        for kind, shapes in link.shapes.items():
            for p, w in zip(shapes.positions, shapes.wxyzs):
                out_p, out_q = np.empty(3), np.empty(4)
                mujoco.mju_rotVecQuat(out_p, p, link_quat[k])
                mujoco.mju_mulQuat(out_q, link_quat[k], w)
                composed[kind].append((link_pos[k] + out_p, out_q))
    for kind in (BOX, CYLINDER):
        positions, wxyzs = world[kind]
        got = composed[kind]
        assert len(got) == len(positions)  # every shape is held by exactly one link
        for p, w in got:
            k = int(np.argmin(np.linalg.norm(positions - p, axis=1)))
            assert np.allclose(p, positions[k], atol=1e-9)
            assert np.isclose(abs(np.dot(w, wxyzs[k])), 1.0, atol=1e-9)
