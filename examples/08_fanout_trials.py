"""Fan out trials: motion-copy one recording over several seeds through the fan-out room.

``evaluate`` runs many independent trials (each a simulation of its own, its scene randomized
by its seed: the tube's start within ±3 mm, the friction, encoder noise). They go through a
:class:`Fanout`: hand it a module-level function and a list of argument tuples, get the results
back by index. ``open_fanout()`` runs them serially in this process; ``open_fanout(workers=2)``
runs the very same calls as Ray tasks on a local Ray of 2 CPUs (``open_fanout(address=...)``: a
running Ray cluster), after ``pip install 'retouch-console[cluster]'``, with the same results bit
for bit, since nothing a trial gives depends on where it ran. This example stays serial, so it
needs no Ray.

The recording is a 0.4 s hold of the home pose (the tube is never touched), so every verdict is
"missed"; what differs between seeds is where the randomized tube ends up.

Run from the repository: ``python examples/08_fanout_trials.py`` (a few seconds; writes nothing).
"""

from __future__ import annotations

import numpy as np

from retouch_console.backend.fanout import open_fanout
from retouch_console.backend.store import CommandTrack, Recording, RecordingMeta, UnitTrack
from retouch_console.backend.tasks.task_config import load_task
from retouch_console.backend.tasks.trial import copy_trial
from retouch_console.robot import load_robot

#: The trials' seeds, and the hold's length [s].
SEEDS, HOLD = (1, 2, 3), 0.4


def hold(config) -> Recording:
    """A recording that holds the home pose for ``HOLD`` seconds, at rest (no velocity, no force)."""
    period = config.control.period  # [s]
    n = int(round(HOLD / period))
    angle = np.tile(config.runtime.home, (n, 1))  # (n, n_joints) [rad]
    zeros = np.zeros_like(angle)
    track = UnitTrack(angle, zeros, zeros, zeros)  # angle, velocity, reaction torque, torque reference
    meta = RecordingMeta(robot=config.name, backend="simulation", controller="bilateral", name="hold")
    return Recording(np.arange(n) * period, 1.0 / period, tuple(config.joint_names),
                     {"leader": track, "follower": track}, CommandTrack(angle, zeros, zeros), meta)


def main() -> None:
    config, task = load_robot(), load_task()
    with open_fanout() as fanout:  # serial; open_fanout(workers=2) for Ray, same results
        shared = fanout.put(hold(config))  # sent to each worker once (here: the object itself)
        calls = [(config, task, shared, seed) for seed in SEEDS]
        print(f"{len(calls)} trials of a {HOLD:g} s hold, {fanout.describe()}")
        trials = []
        for index, trial in fanout.in_order(copy_trial, calls):  # results in the calls' order
            v = trial.verdict
            print(f"  trial {index} (seed {trial.seed}): {v.outcome}, tube {v.offset * 1e3:.1f} mm from the "
                  f"target hole, tilt {np.degrees(v.tilt):.2f} deg, {len(trial.time)} ticks copied")
            trials.append(trial)
        again = fanout.map(copy_trial, calls[:1])[0]  # a seed is a trial: the same again, bit for bit
    assert np.array_equal(again.angle, trials[0].angle) and again.verdict == trials[0].verdict
    outcomes = ", ".join(t.verdict.outcome for t in trials)
    print(f"fanned out {len(trials)} trials (seeds {', '.join(map(str, SEEDS))}): {outcomes}; "
          f"seed {SEEDS[0]} repeated bit for bit")


if __name__ == "__main__":
    main()
