"""Autonomous trials: a trained policy leads the follower on the randomized test-tube transfer.

Each trial is :func:`~.trial.run_trial` with the policy in the leader's slot (the follower runs
the four-channel law against its predictions); the trials are randomized by their seeds as the
motion-copying trials are (the tube's and the rack's start, the frictions, the encoder noise).
A trial that ends in a safe stop (a prediction that is not finite, leaves the joint range or
exceeds the velocity limit; or the follower's own limits) fails with that reason, whatever the
tube did.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from retouch_console.backend.fanout import Fanout, SerialFanout
from retouch_console.backend.learn.policy_leader import LeadingPolicy
from retouch_console.backend.tasks.detector import SUCCESS
from retouch_console.backend.tasks.task_config import TubeTask
from retouch_console.backend.tasks.trial import TrialResult, copy_trial
from retouch_console.robot.config import RobotConfig

SAFE_STOP = "safe stop"


@dataclass(frozen=True)
class PolicyTrial:
    """A trial and its outcome: the tube's verdict, or ``safe stop`` when one ended it."""

    trial: TrialResult

    @property
    def outcome(self) -> str:
        return SAFE_STOP if self.trial.note is not None else self.trial.verdict.outcome

    @property
    def success(self) -> bool:
        return self.outcome == SUCCESS


def run_policy_trials(
    config: RobotConfig,
    task: TubeTask,
    policy: LeadingPolicy,
    seeds: list[int],
    progress: Callable[[int], None] | None = None,
    fanout: Fanout | None = None,
) -> list[PolicyTrial]:
    """One trial per seed with ``policy`` leading, on ``fanout`` (serial by default; the policy
    sent to the workers once); ``progress(seed)`` as each ends."""
    fanout = fanout or SerialFanout()
    shared = fanout.put(policy)
    calls = [(config, task, shared, seed) for seed in seeds]

    def done(index: int, trial: TrialResult) -> None:
        if progress is not None:
            progress(seeds[index])

    return [PolicyTrial(trial) for trial in fanout.map(copy_trial, calls, done)]


def trial_lines(trials: list[PolicyTrial]) -> list[str]:
    """One line per trial: seed, outcome, the tube's figures, late predictions, the reason."""
    lines = []
    for p in trials:
        t, v = p.trial, p.trial.verdict
        lines.append(
            f"policy seed {t.seed:<6} {p.outcome:<21} tilt {np.degrees(v.tilt):5.2f}°"
            f" bottom {v.bottom_height * 1000:6.1f} mm  axis {v.offset * 1000:6.1f} mm from the hole"
            f"  late {t.late}/{t.policy_steps}" + (f"  ({t.note})" if t.note else "")
        )
    return lines


def policy_line(policy: LeadingPolicy, trials: list[PolicyTrial]) -> str:
    """``policy: S/N (task T s)``: successes of N trials; T the time the policy leads."""
    done = sum(p.success for p in trials)
    return f"policy: {done}/{len(trials)} (task {policy.duration:.2f} s)"
