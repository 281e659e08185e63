"""How a learned leader reads and predicts this robot: ``[policy]`` of ``robot.toml``.

The bilateral imitation-learning recipe (Sakaino/Tsuji and the CRANE-X7 code that follows it):
the policy reads the follower's angle, velocity and reaction torque at one policy step and
predicts the leader's (the command values') angle, velocity and torque at the next. It runs at
``rate`` [Hz], a divisor of the control rate: the 500 Hz log is decimated, and every phase of
the decimation is a training sequence of its own. ``input_noise`` is the standard deviation of
the Gaussian noise added to the normalised inputs while training (robustness to the follower
drifting from the demonstrations).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from retouch_console.errors import ConfigError


@dataclass(frozen=True)
class PolicySetup:
    """rate: the policy's step rate [Hz]; input_noise: training noise [normalised units];
    inference_budget: how long after a policy step its prediction is due [s] (a leader that
    gets it later holds and counts it late); warmup_steps: policy steps a leader feeds the
    network the follower's first state before leading (a fresh recurrent state's first
    outputs are its worst)."""

    rate: float
    input_noise: float
    inference_budget: float = 0.01
    warmup_steps: int = 10
    gripper_weight: float = 1.0
    angle_noise: float = 0.0
    velocity_noise: float | None = None
    angle_drift: float = 0.0

    def decimation(self, control_rate: float) -> int:
        """Control ticks per policy step (the control rate [Hz] must be a multiple of ``rate``)."""
        ratio = control_rate / self.rate
        steps = round(ratio)
        if steps < 1 or abs(ratio - steps) > 1e-9:
            raise ConfigError(
                f"[policy] rate {self.rate:g} Hz does not divide the control rate {control_rate:g} Hz"
            )
        return steps


#: What a robot file without a [policy] table gets: the anchors' 50 Hz and 0.1 noise.
DEFAULT_POLICY = PolicySetup(rate=50.0, input_noise=0.1, inference_budget=0.01, warmup_steps=10)


#: The training knobs' bounds, for the robot file's [policy] and ``train``'s flags alike:
#: key -> (low, high, whether low itself is allowed, how the bound is said).
TRAINING_BOUNDS: dict[str, tuple[float, float, bool, str]] = {
    "input_noise": (0.0, 10.0, True, "within 0 .. 10 (normalised units)"),
    "gripper_weight": (0.0, 1000.0, False, "> 0 and at most 1000"),
    "angle_noise": (0.0, 0.1, True, "within 0 .. 0.1 rad"),
    "velocity_noise": (0.0, 10.0, True, "within 0 .. 10 (normalised units)"),
    "angle_drift": (0.0, 60.0, True, "within 0 .. 60 s"),
    "learning_rate": (0.0, 1.0, False, "> 0 and at most 1"),
}


def training_value_problem(key: str, value: float) -> str | None:
    """What is wrong with training knob ``key`` = ``value`` ("must be …"), or None (NaN never
    passes)."""
    low, high, low_allowed, said = TRAINING_BOUNDS[key]
    if (low <= value if low_allowed else low < value) and value <= high:
        return None
    return f"must be {said}"


def _training_value(reader: Any, key: str, default: float | None) -> float | None:
    value = reader.get(key, float, default)
    problem = None if value is None else training_value_problem(key, value)
    if problem is not None:
        reader.fail(f"[policy] {key} {problem}")
    return value


def read_policy(reader: Any | None) -> PolicySetup:
    """The [policy] table (a robot-file reader, or None for the default)."""
    if reader is None:
        return DEFAULT_POLICY
    rate = reader.get("rate", float, DEFAULT_POLICY.rate)
    noise = _training_value(reader, "input_noise", DEFAULT_POLICY.input_noise)
    if not rate > 0:
        reader.fail("[policy] rate must be > 0 Hz")
    budget = reader.get("inference_budget", float, DEFAULT_POLICY.inference_budget)
    if not 0 < budget <= 1.0 / rate:
        reader.fail("[policy] inference_budget must be > 0 s and at most one policy step (1 / rate)")
    warmup = reader.get("warmup_steps", int, DEFAULT_POLICY.warmup_steps)
    if not 0 <= warmup <= 1000:
        reader.fail("[policy] warmup_steps must be within 0 .. 1000")
    gripper_weight = _training_value(reader, "gripper_weight", DEFAULT_POLICY.gripper_weight)
    angle_noise = _training_value(reader, "angle_noise", DEFAULT_POLICY.angle_noise)
    velocity_noise = _training_value(reader, "velocity_noise", None)
    angle_drift = _training_value(reader, "angle_drift", DEFAULT_POLICY.angle_drift)
    return PolicySetup(
        rate=rate,
        input_noise=noise,
        inference_budget=budget,
        warmup_steps=warmup,
        gripper_weight=gripper_weight,
        angle_noise=angle_noise,
        velocity_noise=velocity_noise,
        angle_drift=angle_drift,
    )
