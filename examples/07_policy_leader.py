"""A policy as the leader: a (synthetic) policy folder drives the follower in a headless trial.

A trained policy takes the leader's place: every policy step (20 ms at 50 Hz) it reads the
follower's angle, velocity and reaction torque and predicts the leader's next ones, and the
follower tracks them by the same motion-copying law as a recording. A policy folder holds
``config.json`` (joints, rate, normalisation, the start pose) and its weights as ``.npz``;
running it needs numpy only (no torch).

The policy here has random weights (``synthetic_policy``: small and seeded, what the tests
use), so it keeps near its start, the robot's home pose, and the trial's tube stays where it is:
the verdict says so. A policy trained by ``retouch-console train`` opens the same way.

Run from the repository: ``python examples/07_policy_leader.py [--data-dir DIR]`` (a few
seconds; the policy folder goes into DIR, by default a new temporary folder).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from retouch_console.backend.learn.policy_leader import open_policy
from retouch_console.backend.tasks.task_config import load_task
from retouch_console.backend.tasks.trial import run_trial
from retouch_console.robot import load_robot
from retouch_console.tools.synthetic import synthetic_policy

#: How long the policy leads [s].
SECONDS = 1.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data-dir", default=None, help="where the policy folder goes (default: temporary)")
    args = parser.parse_args()
    root = Path(args.data_dir or tempfile.mkdtemp(prefix="retouch-example-"))

    config = load_robot()
    folder = synthetic_policy(root / "random-policy", config, duration=SECONDS)
    policy = open_policy(folder, config)  # numpy inference; refused in one line if the folder is wrong
    print(f"policy '{policy.name}': leads {policy.duration:g} s, one step every {policy.decimation} ticks "
          f"({policy.decimation * config.control.period * 1e3:g} ms), start = home pose")

    task = load_task()  # the paper's test-tube transfer: scene, tube, success criteria
    # The follower eases into the policy's start, the policy leads, then the tube settles and is judged.
    trial = run_trial(config, task, policy, seed=0, randomize=False)
    drift = np.abs(trial.angle - policy.start[: config.n_joints]).max()
    print(f"trial: {len(trial.time)} ticks led by the policy ({trial.time[-1] - trial.time[0]:.2f} s), "
          f"{trial.policy_steps} predictions, {trial.late} late")
    print(f"  the follower stayed within {np.degrees(drift):.2f} deg of the start pose; "
          f"largest reaction torque {np.abs(trial.reaction_torque).max():.2f} N·m")
    assert trial.policy_steps > 0 and trial.late == 0 and trial.note is None, trial.note
    print(f"policy-led trial done: verdict '{trial.verdict.outcome}' after {trial.policy_steps} policy steps")


if __name__ == "__main__":
    main()
