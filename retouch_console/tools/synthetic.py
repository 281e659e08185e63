"""Plausible synthetic recordings (for the benchmark and the tests), seeded and deterministic.

Angles are smooth random motions quantized to 4096 ticks per revolution (an encoder), velocities
their finite differences, torques slow random walks plus noise: data with the statistics of a
real take, so file sizes and throughputs are honest.
"""

from __future__ import annotations

import numpy as np

from retouch_console.backend.store.recording import (
    UNITS,
    CommandTrack,
    Recording,
    RecordingMeta,
    UnitTrack,
)
from retouch_console.robot import load_robot

_TICK = 2 * np.pi / 4096  # encoder resolution [rad]


def synthetic_recording(
    n_samples: int,
    *,
    rate: float = 500.0,
    units: tuple[str, ...] = ("leader", "follower"),
    joint_names: tuple[str, ...] | None = None,
    seed: int = 0,
    meta: RecordingMeta | None = None,
) -> Recording:
    """A recording of ``n_samples`` ticks at ``rate`` [Hz] for ``units``; joints and controller
    parameters are the default robot's unless given."""
    rng = np.random.default_rng(seed)
    config = load_robot() if joint_names is None or meta is None else None
    names = tuple(joint_names or config.joint_names)
    n_joints = len(names)
    period = 1.0 / rate
    time = np.arange(n_samples) * period

    def track() -> UnitTrack:
        phase = rng.uniform(0, 2 * np.pi, n_joints)
        freq = rng.uniform(0.05, 0.5, n_joints)  # [Hz]
        smooth = 0.8 * np.sin(2 * np.pi * freq * time[:, None] + phase)
        angle = np.round(smooth / _TICK) * _TICK
        velocity = np.gradient(angle, period, axis=0) if n_samples > 1 else np.zeros_like(angle)
        reaction = np.cumsum(rng.normal(0, 0.01, (n_samples, n_joints)), axis=0)
        reaction += rng.normal(0, 0.02, reaction.shape)
        torque_ref = reaction + rng.normal(0, 0.05, reaction.shape)
        return UnitTrack(angle, velocity, reaction, torque_ref)

    tracks = {u: track() for u in UNITS if u in units}
    source = tracks.get("leader", tracks["follower"])
    command = CommandTrack(source.angle.copy(), source.velocity.copy(), source.reaction_torque.copy())
    if meta is None:
        c = config.control
        params = {"period": c.period, "kp": c.kp, "kd": c.kd, "kf": c.kf, "cutoff": c.cutoff.tolist()}
        meta = RecordingMeta(robot=config.name, backend="simulation", controller="bilateral", params=params)
    return Recording(time, rate, names, tracks, command, meta)


def synthetic_policy(
    folder, config=None, *, hidden: int = 16, layers: int = 1, seed: int = 0, duration: float = 1.0
):
    """A policy folder with random weights (numpy only, no training): small, seeded, loadable by
    ``load_runner``. Its start is the robot's home pose at rest; its normalisation is unit."""
    import json
    from pathlib import Path

    from retouch_console.backend.learn.dataset import TARGET_ANGLE
    from retouch_console.backend.learn.policy_folder import FORMAT, WEIGHTS, channel_names

    config = config or load_robot()
    rng = np.random.default_rng(seed)
    n = config.n_joints
    channels = 3 * n
    arrays = {}
    for k in range(layers):
        width = channels if k == 0 else hidden
        arrays[f"lstm.weight_ih_l{k}"] = 0.1 * rng.standard_normal((4 * hidden, width))
        arrays[f"lstm.weight_hh_l{k}"] = 0.1 * rng.standard_normal((4 * hidden, hidden))
        arrays[f"lstm.bias_ih_l{k}"] = np.zeros(4 * hidden)
        arrays[f"lstm.bias_hh_l{k}"] = np.zeros(4 * hidden)
    arrays["head.weight"] = 0.01 * rng.standard_normal((channels, hidden))
    arrays["head.bias"] = np.zeros(channels)
    start = np.concatenate([config.runtime.home, np.zeros(2 * n)])
    control_rate = 1.0 / config.control.period
    spec = {
        "format": FORMAT,
        "robot": config.name,
        "joints": list(config.joint_names),
        "rate": config.policy.rate,
        "decimation": config.policy.decimation(control_rate),
        "channels": channel_names(config),
        "model": {
            "kind": "lstm",
            "inputs": channels,
            "outputs": channels,
            "hidden": hidden,
            "layers": layers,
        },
        # targets: the start pose ± small excursions (a policy that keeps near where it starts)
        "normalisation": {
            "inputs": {"mean": start.tolist(), "scale": [1.0] * channels},
            "targets": {"mean": [0.0] * n + start[n:].tolist(), "scale": [0.05] * channels},
        },
        "target_angle": TARGET_ANGLE,
        "start": start.tolist(),
        "duration": duration,
        "lineage": [],
    }
    folder = Path(folder)
    folder.mkdir(parents=True)
    (folder / "config.json").write_text(json.dumps(spec), encoding="utf-8")
    np.savez(folder / WEIGHTS, **{k: v.astype(np.float32) for k, v in arrays.items()})
    return folder
