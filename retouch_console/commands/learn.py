"""``train``: a bilateral policy from recordings (the ``[learn]`` extra: PyTorch on the CPU);
``demonstrate``: a demonstration of the test-tube transfer to train on (``--seed``: varied as a
person's repeats and a trial's scene are, the seed's variation printed).

    retouch-console train NAME [NAME ...] [--out DIR] [--epochs N] [--seed S]
    retouch-console demonstrate [--seed S] [--name NAME]

prints ``trained: saved 'POLICY'``; the policy is a folder (backend/learn/policy_folder.py), by
default ``DATA/policies/<first name>-policy`` (``-2``, ``-3`` … when taken).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from retouch_console.commands.options import add_data_dir, add_no_progress, add_seed, count
from retouch_console.errors import ConfigError

#: Training options' bounds: a few epochs to check, a few hundred to converge; the anchor's size.
MAX_EPOCHS, MAX_HIDDEN, MAX_LAYERS = 10_000, 2048, 8


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "train",
        help="train a bilateral policy on recordings (follower state in, the command's next out)",
        description="Train a bilateral policy (an LSTM in the Sakaino/Tsuji form) on recordings.",
    )
    p.add_argument("names", nargs="+", metavar="NAME", help="recordings to train on")
    p.add_argument("--out", default=None, metavar="DIR", help="the policy's folder (must not exist)")
    p.add_argument(
        "--epochs", type=count(1, MAX_EPOCHS), default=30, help="passes over the data (default 30)"
    )
    p.add_argument(
        "--hidden", type=count(1, MAX_HIDDEN), default=400, help="LSTM units per layer (default 400)"
    )
    p.add_argument("--layers", type=count(1, MAX_LAYERS), default=2, help="LSTM layers (default 2)")
    p.add_argument(
        "--learning-rate", type=float, default=1e-3, metavar="R", help="Adam's learning rate (default 1e-3)"
    )
    p.add_argument("--noise", type=float, default=None, help="input noise (default: [policy] input_noise)")
    p.add_argument(
        "--gripper-weight",
        type=float,
        default=None,
        help="the gripper's loss weight (default: [policy] gripper_weight)",
    )
    p.add_argument(
        "--angle-noise", type=float, default=None, metavar="RAD", help="[policy] angle_noise, in rad"
    )
    p.add_argument(
        "--angle-drift", type=float, default=None, metavar="S", help="[policy] angle_drift, in s"
    )
    p.add_argument(
        "--velocity-noise", type=float, default=None, help="[policy] velocity_noise (normalised units)"
    )
    add_seed(p, 0, "the weights' initialisation and the training noise")
    add_data_dir(p)
    add_no_progress(p)
    p.set_defaults(func=run_train)

    p = subparsers.add_parser(
        "demonstrate",
        help="record the scripted demonstration of the test-tube transfer (bilateral, simulated)",
        description="Record the test-tube transfer by bilateral control with the scripted demonstrator.",
    )
    add_seed(
        p,
        None,
        "the demonstration's variation: the tube's start and the frictions within a trial's"
        " randomization, the hand's timing, the encoders' noise (none: the noiseless original)",
    )
    p.add_argument("--name", default=None, help="the recording's name (default: tube-demo-SEED)")
    add_data_dir(p)
    p.set_defaults(func=run_demonstrate)


def run_demonstrate(args: argparse.Namespace) -> int:
    from retouch_console.backend.store import RecordingStore
    from retouch_console.backend.store.paths import check_name
    from retouch_console.backend.tasks.demonstrator import (
        demo_variation,
        demonstration_waypoints,
        record_demonstration,
    )
    from retouch_console.backend.tasks.task_config import load_task
    from retouch_console.errors import RefusedError
    from retouch_console.robot import load_robot

    name = args.name or f"tube-demo-{'original' if args.seed is None else args.seed}"
    check_name(name)
    store = RecordingStore(args.data_dir)
    if store.exists(name):
        raise RefusedError(f"a recording named {name!r} exists already; choose another --name")
    store.check_writable()
    config, task = load_robot(), load_task()
    variation = None
    if args.seed is not None:
        segments = len(demonstration_waypoints(config, task).times) - 1
        variation = demo_variation(task, args.seed, segments)
        print(variation.describe())
    with tempfile.TemporaryDirectory() as folder:  # the demonstrator saves under its own name
        scratch = RecordingStore(folder)
        saved, _, verdict, _ = record_demonstration(
            config, scratch, task, noise_seed=args.seed, variation=variation
        )
        store.save(scratch.load(saved), name)
    take = store.info(name)
    print(f"demonstrated: saved '{name}' ({take.duration:.2f} s, {verdict.outcome})")
    return 0 if verdict.success else 1


#: train's flags for the training knobs: flag -> the knob whose bounds it takes.
TRAINING_FLAGS = {
    "learning_rate": "learning_rate",
    "noise": "input_noise",
    "gripper_weight": "gripper_weight",
    "angle_noise": "angle_noise",
    "velocity_noise": "velocity_noise",
    "angle_drift": "angle_drift",
}


def _check_training_flags(args: argparse.Namespace) -> None:
    """Each given training knob within the bounds the robot file's [policy] has (one line)."""
    from retouch_console.robot.policy import training_value_problem

    for flag, key in TRAINING_FLAGS.items():
        value = getattr(args, flag)
        problem = None if value is None else training_value_problem(key, value)
        if problem is not None:
            raise ConfigError(f"--{flag.replace('_', '-')} {value:g}: {problem}")


def _free_folder(root: Path, stem: str) -> Path:
    folder, k = root / f"{stem}-policy", 2
    while folder.exists():
        folder, k = root / f"{stem}-policy-{k}", k + 1
    return folder


def run_train(args: argparse.Namespace) -> int:
    from retouch_console.backend.learn import training_set
    from retouch_console.backend.learn.model import torch_module
    from retouch_console.backend.learn.policy_folder import save_policy
    from retouch_console.backend.learn.training import TrainOptions, train
    from retouch_console.backend.store import RecordingStore
    from retouch_console.errors import RefusedError
    from retouch_console.robot import load_robot

    _check_training_flags(args)  # before any file is opened
    config = load_robot()
    store = RecordingStore(args.data_dir, create=False)
    policies = store.root / "policies"  # the data folder's own place for policies
    out = Path(args.out) if args.out is not None else None
    if out is not None:
        if out.exists():
            raise RefusedError(f"--out {out}: exists already; a policy is written to a new folder")
        if not out.resolve().is_relative_to(policies.resolve()):
            store.check_outside(out, "--out")
    missing = [name for name in args.names if not store.exists(name)]
    if missing:
        raise RefusedError(f"no recording named {missing[0]!r} in {store.root}")
    torch_module()  # say how to install it before loading anything
    data = training_set([store.load(name) for name in args.names], config)
    policy = config.policy
    options = TrainOptions(
        epochs=args.epochs,
        seed=args.seed,
        hidden=args.hidden,
        layers=args.layers,
        learning_rate=args.learning_rate,
        noise=args.noise,
        gripper_weight=args.gripper_weight,
        angle_noise=args.angle_noise,
        velocity_noise=args.velocity_noise,
        angle_drift=args.angle_drift,
    )
    noise = policy.input_noise if args.noise is None else args.noise
    gripper_weight = policy.gripper_weight if args.gripper_weight is None else args.gripper_weight
    angle_noise = policy.angle_noise if args.angle_noise is None else args.angle_noise
    velocity_noise = policy.velocity_noise if args.velocity_noise is None else args.velocity_noise
    angle_drift = policy.angle_drift if args.angle_drift is None else args.angle_drift
    bar = None
    if not args.no_progress:
        from tqdm import tqdm

        bar = tqdm(total=options.epochs, unit="epoch", desc="train", leave=False)

    def progress(epoch: int, loss: float) -> None:
        if bar is not None:
            bar.update(1)
            bar.set_postfix(loss=f"{loss:.4f}")

    try:
        trained = train(
            data,
            options,
            noise,
            progress,
            gripper=config.gripper_index,
            gripper_weight=gripper_weight,
            angle_noise=angle_noise,
            warmup=policy.warmup_steps,
            velocity_noise=velocity_noise,
            angle_drift=angle_drift,
        )
    finally:
        if bar is not None:
            bar.close()
    folder = save_policy(
        out or _free_folder(store.root / "policies", args.names[0]), trained, data, config, options, noise
    )
    print(
        f"trained: saved '{folder}' ({len(args.names)} recordings, {data.n_pairs} pairs at {data.rate:g} Hz, "
        f"{options.epochs} epochs, loss {trained.losses[0]:.4f} -> {trained.losses[-1]:.4f}, "
        f"{trained.seconds:.1f} s CPU)"
    )
    return 0
