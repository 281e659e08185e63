"""``retouch-console info``: the robot's joints, limits and mass; ``describe``: regenerate URDF."""

from __future__ import annotations

import argparse
import math

from retouch_console.robot import load_robot
from retouch_console.robot.description import arm_model, urdf_string, write_urdf


def register(subparsers: argparse._SubParsersAction) -> None:
    from retouch_console.commands.options import add_robot

    p = subparsers.add_parser("info", help="print the robot's joints, limits and mass")
    add_robot(p)
    p.set_defaults(func=run_info)
    p = subparsers.add_parser("describe", help="check or regenerate the URDF from robot.toml")
    add_robot(p)
    p.add_argument("--write", action="store_true", help="write the URDF file")
    p.set_defaults(func=run_describe)


def run_info(args: argparse.Namespace) -> int:
    config = load_robot(args.robot)
    model = arm_model(config)
    print(f"{config.name}: {config.description}")
    print(f"{'#':>2} {'joint':<18} {'lower':>8} {'upper':>8} {'effort':>7} {'servo':>6}  model")
    for i, (joint, torque) in enumerate(zip(config.joints, config.torque_limit), start=1):
        servo = joint.servo
        print(
            f"{i:>2} {joint.name:<18} {math.degrees(joint.lower):>7.1f}° {math.degrees(joint.upper):>7.1f}°"
            f" {torque:>5.2f}Nm {servo.id:>6}  {servo.model}"
        )
    mass = float(model.body_subtreemass[0])
    print(f"{config.name}: {config.n_joints} joints, mass {mass:.3f} kg")
    return 0


def run_describe(args: argparse.Namespace) -> int:
    config = load_robot(args.robot)
    if args.write:
        write_urdf(config)
        print(f"wrote {config.urdf_path}")
        return 0
    current = config.urdf_path.read_text() if config.urdf_path.exists() else ""
    if current != urdf_string(config):
        print(f"{config.urdf_path}: stale; run 'retouch-console describe --write'")
        return 1
    print(f"{config.urdf_path}: up to date")
    return 0
