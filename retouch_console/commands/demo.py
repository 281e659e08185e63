"""``retouch-console demo``: a headless check that the model loads and the physics runs."""

from __future__ import annotations

import argparse

import mujoco
import numpy as np

from retouch_console.errors import ConfigError
from retouch_console.robot import load_robot
from retouch_console.robot.description import arm_model

#: Longest simulated fall [s]: the arm has settled long before; more only burns CPU.
MAX_DEMO_SECONDS = 600.0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("demo", help="load the simulated arm, let it fall limp, print a summary")
    p.add_argument(
        "--seconds",
        type=float,
        default=1.0,
        help=f"simulated time [s] (default 1; at most {MAX_DEMO_SECONDS:g})",
    )
    p.set_defaults(func=run_demo)


def run_demo(args: argparse.Namespace) -> int:
    if not (np.isfinite(args.seconds) and 0 < args.seconds <= MAX_DEMO_SECONDS):
        raise ConfigError(
            f"--seconds {args.seconds:g}: a fall of more than 0 s, at most {MAX_DEMO_SECONDS:g} s"
        )
    config = load_robot()
    model = arm_model(config)
    data = mujoco.MjData(model)
    hand = model.site("hand").id
    mujoco.mj_forward(model, data)
    zero_pose_height = float(data.site_xpos[hand][2])
    data.qpos[model.joint("shoulder_tilt").qposadr] = 0.3
    mujoco.mj_forward(model, data)
    start = data.site_xpos[hand].copy()
    steps = int(round(args.seconds / model.opt.timestep))
    for _ in range(steps):
        mujoco.mj_step(model, data)
    moved = np.linalg.norm(data.site_xpos[hand] - start)
    print(f"model {config.name}: {model.nbody - 1} bodies, {model.njnt} joints, {model.nu} actuators")
    print(f"mass {model.body_subtreemass[0]:.4f} kg, hand at zero pose {zero_pose_height:.3f} m high")
    print(f"limp for {args.seconds:.1f} s from shoulder tilt 0.3 rad: hand moved {moved * 1000:.0f} mm")
    return 0
