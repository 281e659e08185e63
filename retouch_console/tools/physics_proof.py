"""The scene's physics proven without the controllers: a position-controlled arm transfers the tube.

The demonstration's key poses are solved by inverse kinematics at every tick and tracked by a
joint PD with exact gravity compensation (MuJoCo's bias forces) straight on the scene's model;
the gripper squeezes with a bounded torque. The tube is held by friction only. Run as
``retouch-console bench tube-pd``; it prints the tube's way and the verdict.
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

from retouch_console.backend.plants.virtual_hand import WaypointScript
from retouch_console.backend.runtime.rig import home_pose
from retouch_console.backend.tasks.demonstrator import demonstration_waypoints
from retouch_console.backend.tasks.detector import TubePose, Verdict, judge
from retouch_console.backend.tasks.ik import SiteIK
from retouch_console.backend.tasks.scene import TUBE_BODY, build_scene_spec
from retouch_console.backend.tasks.task_config import TubeTask, load_task
from retouch_console.robot import load_robot
from retouch_console.robot.config import RobotConfig

#: PD gains per joint [N·m/rad], [N·m·s/rad]; the last is the gripper's.
KP = np.array([300.0, 300.0, 150.0, 150.0, 60.0, 60.0, 40.0, 20.0])
KD = np.array([6.0, 6.0, 3.0, 3.0, 1.0, 1.0, 0.5, 0.2])


def position_controlled_transfer(
    config: RobotConfig, task: TubeTask, grip: float = 0.3, log=None
) -> tuple[Verdict, float]:
    """Run the transfer; returns the verdict and the highest the tube's bottom rose [m].

    grip: the gripper's torque bound [N·m] (the squeeze on the tube)."""
    model = build_scene_spec(config, task).compile()
    data = mujoco.MjData(model)
    names = config.joint_names
    qpos = np.array([model.joint(n).qposadr[0] for n in names])
    dofs = np.array([model.joint(n).dofadr[0] for n in names])
    actuators = np.array([model.actuator(n).id for n in names])
    ik = SiteIK.for_arm(model, config)
    w = demonstration_waypoints(config, task)
    # The gripper channel of the script carries the finger angle (shifted to stay >= 0).
    fingers = WaypointScript(w.times, w.positions, w.quaternions, w.fingers - w.fingers.min())
    period = config.control.period
    substeps = int(round(period / model.opt.timestep))
    q = home_pose(config)[:-1]
    data.qpos[qpos[:-1]] = q
    mujoco.mj_forward(model, data)
    tube = model.body(TUBE_BODY).id
    start_bottom, highest = data.xpos[tube][2], data.xpos[tube][2]
    previous = None
    limit = config.torque_limit.copy()
    limit[-1] = min(limit[-1], grip)
    for k in range(int((w.duration + task.settle_seconds) / period)):
        target = fingers.at(k * period)
        rotation = np.zeros(9)
        mujoco.mju_quat2Mat(rotation, target.rotation)
        q = ik.solve(target.position, rotation.reshape(3, 3), q, iterations=30, strict=False)
        goal = np.r_[q, target.gripper + w.fingers.min()]
        rate = np.zeros(len(goal)) if previous is None else (goal - previous) / period
        previous = goal
        for _ in range(substeps):
            torque = KP * (goal - data.qpos[qpos]) + KD * (rate - data.qvel[dofs]) + data.qfrc_bias[dofs]
            data.ctrl[actuators] = np.clip(torque, -limit, limit)
            mujoco.mj_step(model, data)
        highest = max(highest, data.xpos[tube][2])
        if log is not None and k % int(1.0 / period) == 0:
            log(f"{k * period:5.1f} s  {w.phase_at(k * period):8s}  tube at {np.round(data.xpos[tube], 3)}")
    pose = TubePose.from_matrix(data.xpos[tube], data.xmat[tube])
    lifted = highest - start_bottom >= task.lift_height
    return judge(task, pose, lifted=lifted), highest - start_bottom


def run(argv: list[str]) -> int:
    """``bench tube-pd [--grip N·m]``: the position-controlled transfer; prints its verdict."""
    parser = argparse.ArgumentParser(prog="retouch-console bench tube-pd")
    parser.add_argument("--grip", type=float, default=0.3, help="gripper torque bound [N·m]")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    verdict, lift = position_controlled_transfer(load_robot(), load_task(), args.grip, print)
    print(f"command: retouch-console bench tube-pd --grip {args.grip:g}")
    print(
        f"tube lifted {lift * 1000:.0f} mm; final tilt {np.degrees(verdict.tilt):.2f}°, bottom "
        f"{verdict.bottom_height * 1000:.1f} mm above the desk, "
        f"axis {verdict.offset * 1000:.1f} mm from the hole"
    )
    print(f"wall time {time.perf_counter() - start:.1f} s")
    print(f"position-controlled transfer: {verdict.outcome}")
    return 0 if verdict.success else 1
