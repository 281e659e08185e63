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


def read_policy(reader: Any | None) -> PolicySetup:
    """The [policy] table (a robot-file reader, or None for the default)."""
    if reader is None:
        return DEFAULT_POLICY
    rate = reader.get("rate", float, DEFAULT_POLICY.rate)
    noise = reader.get("input_noise", float, DEFAULT_POLICY.input_noise)
    if not rate > 0:
        reader.fail("[policy] rate must be > 0 Hz")
    budget = reader.get("inference_budget", float, DEFAULT_POLICY.inference_budget)
    if not 0 <= noise <= 10:
        reader.fail("[policy] input_noise must be within 0 .. 10 (normalised units)")
    if not 0 < budget <= 1.0 / rate:
        reader.fail("[policy] inference_budget must be > 0 s and at most one policy step (1 / rate)")
    warmup = reader.get("warmup_steps", int, DEFAULT_POLICY.warmup_steps)
    if not 0 <= warmup <= 1000:
        reader.fail("[policy] warmup_steps must be within 0 .. 1000")
    gripper_weight = reader.get("gripper_weight", float, DEFAULT_POLICY.gripper_weight)
    if not 0 < gripper_weight <= 1000:
        reader.fail("[policy] gripper_weight must be > 0 and at most 1000")
    angle_noise = reader.get("angle_noise", float, DEFAULT_POLICY.angle_noise)
    if not 0 <= angle_noise <= 0.1:
        reader.fail("[policy] angle_noise must be within 0 .. 0.1 rad")
    velocity_noise = reader.get("velocity_noise", float, None)
    if velocity_noise is not None and not 0 <= velocity_noise <= 10:
        reader.fail("[policy] velocity_noise must be within 0 .. 10 (normalised units)")
    angle_drift = reader.get("angle_drift", float, DEFAULT_POLICY.angle_drift)
    if not 0 <= angle_drift <= 60:
        reader.fail("[policy] angle_drift must be within 0 .. 60 s")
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
