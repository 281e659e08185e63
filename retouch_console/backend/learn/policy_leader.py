"""A trained policy as the leader unit: it answers ``read()`` with its prediction of the leader.

Every ``decimation`` ticks (one policy step, 20 ms at 50 Hz) the leader posts the follower's
θ, θ̇, τ_res to its inference thread and goes on; the prediction of the next step is due
``budget`` ticks later (10 ms). From then to the next step the leader moves from where it is to
the prediction along a cubic (Hermite) in angle whose derivative is the velocity it reports, so
angle and velocity agree tick by tick and both meet the prediction at its own step, on time, as
in the recordings it was trained on; until the next prediction is due the leader goes on at the
predicted velocity. The torque is interpolated linearly. (Reaching each prediction a budget
late instead, the policy's run fell behind the demonstration step by step: the follower it read
was always behind the one the recordings showed.)

The tick never waits for the network (``wait=False``, the real-time loop): a prediction that is
not in when it is due is *late*; the leader holds where it is (velocity zero), counts it, and
the late result is dropped when it comes. Headless runs, which have no clock to keep, pass
``wait=True``: the due tick waits for the result, so a run is the same on a quiet and on a busy
machine. A prediction that is not finite, leaves the joint range or exceeds the velocity limit
sets :attr:`PolicyLeader.fault`; the engine turns it into a safe stop.
"""

from __future__ import annotations

import os
import queue
import threading
from collections.abc import Callable

import numpy as np

from retouch_console.backend.control.types import UnitReading
from retouch_console.backend.learn.runner import PolicyRunner
from retouch_console.backend.plants.base import Plant
from retouch_console.errors import RefusedError

#: How far below a real-time loop's priority its policy's inference thread runs.
PRIORITY_BELOW = 10
#: The longest a policy may lead in one run [s].
MAX_SECONDS = 600.0
#: How far a predicted angle may leave the joint's range before the policy counts as diverging [rad].
RANGE_SLACK = 0.2


def _below_the_loop() -> None:
    """A thread made by a real-time loop inherits its SCHED_FIFO priority: at the loop's own it
    would hold a core the loop's wake-up needs; below it, the loop preempts the network and
    the network still preempts every normal process (a loaded machine starved it: 139 of 150
    predictions late at load 8 on 2 cores)."""
    if not hasattr(os, "sched_getscheduler"):
        return
    try:
        if os.sched_getscheduler(0) == os.SCHED_FIFO:
            priority = os.sched_getparam(0).sched_priority
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(max(1, priority - PRIORITY_BELOW)))
    except OSError:  # not allowed: it runs as it was made
        pass


class Inference:
    """The policy's own thread: steps the runner on every posted input, in order (the recurrent
    state must see every step), and keeps the results by step."""

    def __init__(self, runner: PolicyRunner) -> None:
        self.runner = runner
        self._inbox: queue.SimpleQueue = queue.SimpleQueue()
        self._results: dict[int, np.ndarray] = {}
        self._arrived = threading.Condition()
        self.error: str | None = None
        self._thread = threading.Thread(target=self._serve, name="policy-inference", daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        _below_the_loop()
        while True:
            item = self._inbox.get()
            if item is None:
                return
            step, follower = item
            try:
                result = self.runner.step(follower)
            except Exception as exc:  # a broken network: the leader faults, the loop goes on
                self.error = f"the policy's network failed ({exc})"
                result = np.full(self.runner.shape.outputs, np.nan)
            if step is None:  # a warm-up step: only the state moves
                continue
            with self._arrived:
                self._results[step] = result
                self._arrived.notify_all()

    def post(self, step: int | None, follower: np.ndarray) -> None:
        """Ask for the prediction after ``follower``, the state at ``step`` (never blocks;
        ``step`` None: a warm-up step, whose result is not kept)."""
        self._inbox.put((step, follower))

    def take(self, step: int, wait: bool) -> np.ndarray | None:
        """The prediction posted at ``step`` (of step + 1), or None when it is not in
        (``wait``: wait until it is). Results of earlier steps are dropped."""
        if wait:
            with self._arrived:
                self._arrived.wait_for(lambda: step in self._results)
        result = self._results.pop(step, None)
        for old in [k for k in self._results if k < step]:
            self._results.pop(old, None)
        return result

    def close(self) -> None:
        self._inbox.put(None)


class PolicyLeader(Plant):
    """The leader of play and ReTouch when a policy leads.

    runner: the policy's network; start: its first leader state (3n,) [rad, rad/s, N·m] (where
    the follower eases in); duration [s]: how long it leads; decimation: control ticks per policy
    step; budget: ticks from a post to its prediction being due (1 .. decimation); warmup:
    policy steps the network is fed the start at rest before it leads (while the follower
    eases in: its recurrent state settles from zeros, whose first outputs are its worst);
    period [s];
    follower(): the follower's latest values (``angle``, ``velocity``, ``reaction_torque``);
    lower, upper, velocity_limit: (n,) [rad, rad/s], what a prediction must keep to.
    """

    def __init__(
        self,
        runner: PolicyRunner,
        *,
        start: np.ndarray,
        duration: float,
        decimation: int,
        budget: int,
        period: float,
        warmup: int = 0,
        follower: Callable[[], object],
        lower: np.ndarray,
        upper: np.ndarray,
        velocity_limit: np.ndarray,
        wait: bool,
    ) -> None:
        if not 1 <= budget < decimation:
            raise RefusedError(f"a policy's inference budget is 1 .. {decimation - 1} ticks, not {budget}")
        self.n_joints = n = len(lower)
        self.period = float(period)
        self.decimation, self.budget, self.wait = int(decimation), int(budget), bool(wait)
        self.warmup = int(warmup)
        self.n_samples = max(1, int(round(duration / period)))
        self.follower = follower
        self.lower, self.upper, self.velocity_limit = lower, upper, velocity_limit
        start = np.asarray(start, dtype=float)
        self._angle, self._velocity, self._torque = start[:n].copy(), np.zeros(n), start[2 * n :].copy()
        self._segment = (self._angle, np.zeros(n), self._torque, self._angle, np.zeros(n), self._torque)
        self._segment_start = self._segment_end = 0
        self.index = 0
        self.steps = 0  # predictions used
        self.late = 0  # predictions not in when due (held instead)
        self.fault: str | None = None
        self.prediction = start.copy()  # the latest prediction used (3n,)
        self.inference = Inference(runner.fresh())
        at_rest = np.concatenate([self._angle, np.zeros(n), self._torque])
        for _ in range(self.warmup):  # during the ease-in, where the follower is brought to rest
            self.inference.post(None, at_rest)
        self._reading = self._make_reading()

    # -------------------------------------------------------------- the unit

    @property
    def duration(self) -> float:
        return self.n_samples * self.period

    @property
    def time(self) -> float:
        return self.index * self.period

    @property
    def finished(self) -> bool:
        return self.index >= self.n_samples

    def read(self) -> UnitReading:
        """The leader at this tick: angle [rad], velocity [rad/s], reaction torque [N·m]."""
        return self._reading

    def apply(self, torque_ref: np.ndarray) -> None:
        """Advance one tick: post the follower at a policy step, take a prediction when due."""
        if self.index % self.decimation == 0:
            v = self.follower()
            state = np.concatenate([v.angle, v.velocity, v.reaction_torque]).astype(float)
            self.inference.post(self.index // self.decimation, state)
        self.index += 1
        self._reading = self._make_reading()  # where the segment so far has brought the leader
        if self.index >= self.budget and (self.index - self.budget) % self.decimation == 0:
            self._next_segment((self.index - self.budget) // self.decimation + 1)
            self._reading = self._make_reading()  # the new segment's start: the same place

    def close(self) -> None:
        """Stop the inference thread."""
        self.inference.close()

    # -------------------------------------------------------------- inside

    def _next_segment(self, step: int) -> None:
        n = self.n_joints
        here = (self._angle, self._velocity, self._torque)
        predicted = self.inference.take(step - 1, self.wait)  # posted one step before
        if predicted is None:  # not in: hold where the leader is
            self.late += 1
            still = np.zeros(n)
            self._segment = (self._angle, still, self._torque, self._angle, still, self._torque)
            self._segment_start = self._segment_end = self.index
            return
        self.fault = self.inference.error or self._check(step, predicted)
        if self.fault is not None:
            predicted = np.concatenate([self._angle, np.zeros(n), self._torque])
        self.steps += 1
        self.prediction = predicted
        self._segment = (*here, predicted[:n], predicted[n : 2 * n], predicted[2 * n :])
        self._segment_start, self._segment_end = self.index, step * self.decimation

    def _check(self, step: int, predicted: np.ndarray) -> str | None:
        n = self.n_joints
        if not np.all(np.isfinite(predicted)):
            return f"policy: a non-finite prediction at step {step}"
        angle, velocity = predicted[:n], predicted[n : 2 * n]
        # the move to the prediction in the ticks left to its step, as a velocity: a jump the arm
        # cannot make
        left = step * self.decimation - self.index
        jump = np.abs(angle - self._angle) / (max(left, 1) * self.period)
        velocity = np.where(np.abs(velocity) > jump, velocity, jump)
        outside = (angle < self.lower - RANGE_SLACK) | (angle > self.upper + RANGE_SLACK)
        if outside.any():
            j = int(np.argmax(outside))
            return f"policy: diverging at step {step} (joint {j + 1} predicted at {angle[j]:.2f} rad)"
        fast = np.abs(velocity) > self.velocity_limit
        if fast.any():
            j = int(np.argmax(fast))
            return (
                f"policy: diverging at step {step} (joint {j + 1} predicted at {velocity[j]:.2f} rad/s,"
                f" over {self.velocity_limit[j]:.2f})"
            )
        return None

    def _make_reading(self) -> UnitReading:
        a0, v0, t0, a1, v1, t1 = self._segment
        if self.index >= self._segment_end:  # at or past the prediction's step: on at its velocity
            angle = a1 + v1 * ((self.index - self._segment_end) * self.period)
            self._angle, self._velocity, self._torque = angle, v1, t1
            return UnitReading(angle=angle, velocity=v1, reaction_torque=t1)
        ticks = self._segment_end - self._segment_start
        span = ticks * self.period
        s = (self.index - self._segment_start) / ticks
        s2, s3 = s * s, s * s * s
        angle = (2 * s3 - 3 * s2 + 1) * a0 + (s3 - 2 * s2 + s) * span * v0 + (3 * s2 - 2 * s3) * a1
        angle = angle + (s3 - s2) * span * v1
        velocity = ((6 * s2 - 6 * s) * (a0 - a1)) / span + (3 * s2 - 4 * s + 1) * v0 + (3 * s2 - 2 * s) * v1
        torque = (1 - s) * t0 + s * t1
        self._angle, self._velocity, self._torque = angle, velocity, torque
        return UnitReading(angle=angle, velocity=velocity, reaction_torque=torque)


class LeadingPolicy:
    """A policy selected to lead play and ReTouch (what a recording is to motion copying): its
    name, network and config; :meth:`leader` makes the unit for one run."""

    def __init__(
        self, name: str, runner: PolicyRunner, spec: dict, config, seconds: float | None = None
    ) -> None:
        self.name, self.runner, self.spec, self.config = name, runner, spec, config
        self.seconds = float(spec["duration"]) if seconds is None else float(seconds)
        if not 0 < self.seconds <= MAX_SECONDS:
            raise RefusedError(f"a policy leads for 0 .. {MAX_SECONDS:g} s, not {self.seconds:g}")
        self.start = np.asarray(spec["start"], dtype=float)
        period = config.control.period
        self.decimation = int(spec["decimation"])
        self.budget = min(self.decimation - 1, max(1, int(round(config.policy.inference_budget / period))))

    @property
    def duration(self) -> float:
        return self.seconds

    def leader(self, follower: Callable[[], object], wait: bool) -> PolicyLeader:
        config = self.config
        return PolicyLeader(
            self.runner,
            start=self.start,
            duration=self.seconds,
            decimation=self.decimation,
            budget=self.budget,
            period=config.control.period,
            warmup=config.policy.warmup_steps,
            follower=follower,
            lower=config.lower,
            upper=config.upper,
            velocity_limit=np.minimum(config.velocity_limit, config.safety.velocity_limit),
            wait=wait,
        )


def open_policy(folder, config, seconds: float | None = None) -> LeadingPolicy:
    """The policy folder ``folder`` ready to lead (numpy only; one line when it cannot)."""
    from pathlib import Path

    from retouch_console.backend.learn.policy_folder import load_runner

    runner, spec = load_runner(Path(folder), config)
    return LeadingPolicy(Path(folder).name, runner, spec, config, seconds)
