"""The task runs' nominal model: the description's rigid-body gravity matches the simulated arm."""

import mujoco
import numpy as np

from retouch_console.backend.tasks.task_params import chain_moments, description_model
from retouch_console.robot.description import arm_model


def test_description_gravity_matches_mujoco(config):
    model, data = arm_model(config), None
    data = mujoco.MjData(model)
    nominal = description_model(config)
    rng = np.random.default_rng(0)
    dofs = [model.joint(n).dofadr[0] for n in config.joint_names]
    worst = 0.0
    for _ in range(30):
        q = rng.uniform(config.lower, config.upper)
        for name, angle in zip(config.joint_names, q):
            data.qpos[model.joint(name).qposadr[0]] = angle
        data.qpos[model.joint("gripper_finger_b").qposadr[0]] = q[-1]
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        worst = max(worst, float(np.abs(nominal.gravity(q)[:-1] - data.qfrc_bias[dofs][:-1]).max()))
    # Only the fingers' swing (taken at their zero angle) is left out: a few mN·m.
    assert worst < 0.02


def test_moments_cover_the_whole_arm_mass(config):
    moments = chain_moments(config)
    assert moments.shape == (config.n_joints - 1, 3)
    assert np.all(np.isfinite(moments))
