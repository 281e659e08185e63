"""``retouch-console identify``: identify a plant profile (the controller's nominal model).

``--sim`` excites the simulated arm by unilateral control, fits the extended paper structure by
least squares (:mod:`retouch_console.backend.identify.identification`) and writes the profile as
the user's file: ``--out PATH``, else ``NAME.toml`` in the user's profiles folder
(:func:`retouch_console.robot.paths.user_profiles_dir`), where a profile name finds it first; the
profiles shipped with the robot are never rewritten. It then checks the identified gravity
against the simulator's own gravity torques at random poses within the limits and prints the
residual.
"""

from __future__ import annotations

import argparse
import datetime
import math
import os
import re
from pathlib import Path

import numpy as np

from retouch_console.errors import ConfigError, RefusedError

_PROFILE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,63}")
#: Longest excitation [s]: the run is held in memory at the control rate, and the fit converges
#: in a minute (the default); an hour is already far more than any fit needs.
MAX_EXCITATION_SECONDS = 3600.0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("identify", help="identify a plant profile (nominal model) by least squares")
    p.add_argument(
        "--sim", action="store_true", help="identify the simulated arm (writes the user's NAME.toml)"
    )
    from retouch_console.commands.options import add_robot, add_seed

    add_robot(p)
    p.add_argument(
        "--seconds",
        type=float,
        default=60.0,
        help=f"excitation length [s] (default 60; at most {MAX_EXCITATION_SECONDS:g})",
    )
    add_seed(p, 0, "the excitation")
    p.add_argument("--name", default="sim", help="profile name to write (default sim)")
    p.add_argument(
        "--out",
        metavar="PATH",
        default=None,
        help="profile file to write (default: the user's profiles folder)",
    )
    p.add_argument("--dry-run", action="store_true", help="fit and report, write nothing")
    p.add_argument("--no-rfob", action="store_true", help="skip the RFOB honesty runs (0.05 and 0.2 Hz)")
    p.add_argument(
        "--figure",
        metavar="PNG",
        help="also draw the checks (needs matplotlib), e.g. docs/control_identify.png",
    )
    p.add_argument(
        "--no-dither",
        action="store_true",
        help="skip the per-joint dither runs that refit each joint's inertia (J1..J3 then come out "
        "from the slow run alone, biased by the coupling torques)",
    )
    p.set_defaults(func=run_identify)


def profile_destination(config, name: str, out: str | None) -> Path:
    """Where ``identify`` writes: ``out``, else the user's profiles folder; never a shipped profile."""
    from retouch_console.backend.store.files import replaceable_file
    from retouch_console.robot.paths import user_profiles_dir

    path = Path(out).expanduser() if out else user_profiles_dir(config.name) / f"{name}.toml"
    shipped = config.directory.resolve() / "profiles"
    if path.resolve().parent == shipped:
        raise ConfigError(
            f"--out {path}: a profile shipped with the robot is not rewritten; choose another file"
        )
    if path.is_dir():
        raise ConfigError(f"--out {path}: a folder, not a file")
    replaceable_file(path, f"--out {path}")
    folder = path.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ConfigError(f"{path}: cannot write there ({folder} is not writable)")
    return path


def run_identify(args: argparse.Namespace) -> int:
    if not args.sim:
        raise RefusedError(
            "identify needs a plant: --sim (the simulated arm); hardware identification is not built yet"
        )
    if not (math.isfinite(args.seconds) and 0 < args.seconds <= MAX_EXCITATION_SECONDS):
        raise ConfigError(
            f"--seconds {args.seconds:g}: the excitation needs a duration > 0 s, at most"
            f" {MAX_EXCITATION_SECONDS:g} s"
        )
    if not _PROFILE_NAME.fullmatch(args.name):
        raise ConfigError(f"--name {args.name!r}: use letters, digits, '_' and '-' (at most 64)")
    if args.figure and not Path(args.figure).expanduser().parent.is_dir():
        raise ConfigError(f"--figure {args.figure}: no such folder")
    if args.figure:
        from retouch_console.backend.store.files import replaceable_file

        replaceable_file(Path(args.figure).expanduser(), f"--figure {args.figure}")
    from retouch_console.backend.control.params import ControlParams
    from retouch_console.backend.identify.identification import (
        excitation_trajectory,
        fit_profile,
        paper_gravity_mapping,
        random_poses,
        rfob_trace,
        run_excitation,
    )
    from retouch_console.backend.identify.profile_file import profile_text, write_profile
    from retouch_console.backend.plants.sim_arm import SimArm
    from retouch_console.robot import load_robot

    config = load_robot(args.robot)
    destination = None if args.dry_run else profile_destination(config, args.name, args.out)
    params = ControlParams.from_config(config, "paper")  # any nominal model can drive the excitation
    arm = SimArm(config, seed=args.seed)
    print(f"exciting the simulated arm by unilateral control for {args.seconds:.0f} s ...")
    trajectory = excitation_trajectory(config, args.seconds, params.period, seed=args.seed)
    data = run_excitation(arm, params, trajectory)
    dithered = None
    if not args.no_dither:
        print(f"dithering each joint in turn ({config.n_joints} × 10 s) ...")
        dithered = [
            run_excitation(
                arm,
                params,
                excitation_trajectory(
                    config, 10.0, params.period, seed=args.seed + 10 + i, dither=(i, 1.0, 0.1)
                ),
            )
            for i in range(config.n_joints)
        ]
    fit = fit_profile(config, data, args.name, dithered=dithered)
    print(f"fitted on {fit.samples} samples; torque residual rms [N·m] per joint:")
    print("  " + " ".join(f"{v:.3f}" for v in fit.residual_rms))

    # the check: identified gravity against the simulator's own, at random poses
    poses = random_poses(config, 400, seed=args.seed + 1)
    truth = np.array([_sim_gravity(arm, q) for q in poses])
    model = np.array([fit.model.gravity(q) for q in poses])
    rms = np.sqrt(((truth - model) ** 2).mean(axis=0))
    mapping = paper_gravity_mapping(poses, truth)[0]
    worst = int(np.argmax(rms))
    comments = [
        f"Plant profile '{args.name}': nominal model of the simulated CRANE-X7 (MuJoCo arm from robot.toml).",
        "Generated by `retouch-console identify --sim`; do not edit by hand, run it again.",
        f"Made {datetime.date.today().isoformat()}: {args.seconds:.0f} s unilateral excitation"
        f" (seed {args.seed}), least squares of the paper's structure",
        "extended with Coulomb friction and chain gravity"
        + ("." if args.no_dither else "; inertia refitted on one 1 Hz dither run per joint."),
        "Gravity residual against the simulator at 400 random poses [N·m rms] per joint:",
        "  " + " ".join(f"{v:.3f}" for v in rms),
        f"Paper's g2..g4 structure on the same poses: best mapping flips {list(mapping[1])},",
        f"  θ4 offset {mapping[2]:.4f} rad, A = {mapping[3][0]:.3f} N·m, B = {mapping[3][1]:.3f} N·m,",
        "  residual " + " ".join(f"{v:.3f}" for v in mapping[4]) + " N·m rms (joints 2..4)",
    ]
    text = profile_text(fit.model, comments, "identified by retouch-console identify --sim")
    print("gravity residual rms per joint [N·m]: " + " ".join(f"{v:.3f}" for v in rms))
    print(
        f"paper's g2..g4 structure: flips {list(mapping[1])}, θ4 offset {mapping[2]:.2f} rad, "
        f"A {mapping[3][0]:.3f}, B {mapping[3][1]:.3f} N·m, residual worst {mapping[0]:.3f} N·m"
    )
    if not args.no_rfob:
        # the honesty of the reaction force observer with this model: a free arm moved slowly
        for frequency, cycles in ((0.05, 1.0), (0.2, 2.0)):
            reading = rfob_trace(config, fit.model, frequency, 0.3, cycles).rms
            j = int(np.argmax(reading))
            print(
                f"RFOB of the free arm, every joint 0.3 rad at {frequency} Hz [N·m rms]: "
                + " ".join(f"{v:.3f}" for v in reading)
                + f" (worst joint {j + 1})"
            )
    if args.figure:
        _figure(args.figure, config, fit.model, poses, truth)
        print(f"drew {args.figure}")
    if args.dry_run:
        print("dry run: nothing written")
    else:
        write_profile(destination, text)
        if not args.out and args.name == config.control.profile:
            print(f"wrote {destination} (used by default: [control].profile is '{args.name}')")
        else:
            print(f"wrote {destination} (choose it with --profile {args.out or args.name})")
    print(f"gravity residual rms: {rms[worst]:.3f} N·m (worst joint {worst + 1})")
    return 0


def _sim_gravity(arm, angle: np.ndarray) -> np.ndarray:
    """The simulator's gravity torque at rest at ``angle`` [N·m] (MuJoCo qfrc_bias, zero velocity)."""
    arm.set_angles(angle)
    return arm.data.qfrc_bias[arm.dof_adr].copy()


def _figure(path: str, config, model, poses: np.ndarray, truth: np.ndarray) -> None:
    """Joint 2 under the identified and the paper's profile: gravity at random poses, and the
    RFOB of the free arm moved at 0.05 Hz (an honest observer reads ≈ 0)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise RefusedError("--figure needs matplotlib (pip install 'retouch-console[plots]')") from None
    from retouch_console.backend.control.nominal import NominalModel
    from retouch_console.backend.identify.identification import rfob_trace

    paper = NominalModel.from_profile(config, "paper")
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 3.8), dpi=110)
    order = np.argsort(truth[:, 1])
    left.plot(truth[order, 1], truth[order, 1], color="0.6", lw=1, label="simulator")
    left.scatter(truth[:, 1], [model.gravity(q)[1] for q in poses], s=6, label="identified (sim)")
    left.scatter(truth[:, 1], [paper.gravity(q)[1] for q in poses], s=6, label="paper's values")
    left.set(
        xlabel="simulator gravity torque, joint 2 [N·m]",
        ylabel="model [N·m]",
        title="gravity, 400 random poses",
    )
    left.legend(fontsize=8)
    for name, m in (("identified (sim)", model), ("paper's values", paper)):
        t, reading = rfob_trace(config, m, 0.05, 0.3, 1.0)
        right.plot(t, reading[:, 1], lw=1, label=name)
    right.set(
        xlabel="time [s]", ylabel="RFOB, joint 2 [N·m]", title="free arm, 0.3 rad at 0.05 Hz: should read 0"
    )
    right.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
