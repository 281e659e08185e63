"""Training a bilateral policy on a :class:`~.dataset.TrainingSet` (PyTorch, on the CPU).

Stateful truncated backpropagation through time: every sequence runs from its first step with
a zero state, as the policy does when it leads, and the state is carried from one window of
``window`` policy steps to the next (gradients stop at the window's start). An epoch runs one
decimation phase of every recording (drawn anew each epoch) side by side as one batch, padded
at the end and masked there. Trained on independent windows that each started from a zero
state, the same network never saw a state older than one window, yet leading a run builds one
over the whole run: its angle drifted 1–1.5 rad from the demonstration within 10 s. Every
sequence starts with the leading policy's warm-up (``[policy] warmup_steps`` steps at rest, out
of the loss), so the state a run leads from is the one trained from. The loss is the mean
squared error of the normalised targets, the gripper's channels weighted ``[policy]
gripper_weight`` (its open and close are short, rare moves); Gaussian noise of ``[policy]
input_noise`` is added to the normalised inputs (robustness to a follower that drifts from the
demonstrations), optionally other noise on the velocities and a pull-back angle noise.
Seeded: the same data, options and seed give the same weights.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from retouch_console.backend.learn.dataset import TrainingSet
from retouch_console.backend.learn.model import ModelShape, build_model, torch_module


@dataclass(frozen=True)
class TrainOptions:
    """epochs; seed; hidden units and layers; window [policy steps] of the truncated
    backpropagation (an epoch's sequences, one per recording, run in one batch); learning rate; noise
    [normalised units] (None: the robot's ``[policy] input_noise``)."""

    epochs: int = 30
    seed: int = 0
    hidden: int = 400
    layers: int = 2
    window: int = 50
    learning_rate: float = 1e-3
    noise: float | None = None
    #: the loss's weight of the gripper's three target channels (θ, θ̇, τ) against 1 for every
    #: other channel (None: the robot's ``[policy] gripper_weight``)
    gripper_weight: float | None = None
    #: noise [rad] on the input angles whose target is the move from the noisy angle (the
    #: follower put off its path, the command bringing it back; None: ``[policy] angle_noise``)
    angle_noise: float | None = None
    #: the angle noise's time constant [s] (0: white; None: ``[policy] angle_drift``)
    angle_drift: float | None = None
    #: noise [normalised units] on the input velocities instead of ``noise`` (None: the same):
    #: a network that can read the follower's velocity learns to copy it into the next move, and
    #: leading, the follower it speeds up speeds it up
    velocity_noise: float | None = None


@dataclass
class Trained:
    """The weights (a state dict), the model's shape, the loss of every epoch, the seconds taken."""

    shape: ModelShape
    weights: dict
    losses: list[float] = field(default_factory=list)
    seconds: float = 0.0


def padded(data: TrainingSet, warmup: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every sequence normalised and padded to the longest: inputs (B, T, in), targets
    (B, T, out) and the mask (B, T) of real steps. warmup: steps put before every sequence,
    masked out of the loss, that read the start at rest as a leading policy's warm-up does
    (the angle and torque of ``data.start``, no velocity): the state a run leads from is the
    state the network was trained from."""
    longest = max(s.inputs.shape[0] for s in data.sequences) + warmup
    b, n_in, n_out = len(data.sequences), data.inputs.mean.shape[0], data.targets.mean.shape[0]
    x = np.zeros((b, longest, n_in), np.float32)
    y = np.zeros((b, longest, n_out), np.float32)
    mask = np.zeros((b, longest), np.float32)
    if warmup:
        n = n_in // 3
        at_rest = np.concatenate([data.start[:n], np.zeros(n), data.start[2 * n :]])
        x[:, :warmup] = data.inputs.apply(at_rest)
    for i, sequence in enumerate(data.sequences):
        t = warmup + sequence.inputs.shape[0]
        x[i, warmup:t] = data.inputs.apply(sequence.inputs)
        y[i, warmup:t] = data.targets.apply(sequence.targets)
        x[i, t:] = x[i, t - 1]  # padding holds the last step (masked out of the loss)
        mask[i, warmup:t] = 1.0
    return x, y, mask


def channel_weights(n_out: int, gripper: int | None, weight: float) -> np.ndarray:
    """The loss's weight of every target channel (n_out,): ``weight`` on the three channels of
    joint ``gripper`` (θ, θ̇, τ; None: no gripper), 1 elsewhere; scaled to a mean of 1."""
    w = np.ones(n_out, np.float32)
    if gripper is not None:
        n = n_out // 3
        w[[gripper, n + gripper, 2 * n + gripper]] = weight
    return w / w.mean()


def drift(rng, shape: tuple[int, int, int], std: float, steps: float) -> np.ndarray:
    """Offsets (B, T, n) that wander along T: per sequence and joint an Ornstein-Uhlenbeck
    process of stationary std ``std`` and time constant ``steps`` (policy steps), from ``rng``."""
    decay = float(np.exp(-1.0 / steps))
    kicks = rng.standard_normal(shape) * std
    out = np.empty(shape, np.float32)
    out[:, 0] = kicks[:, 0]
    spread = np.sqrt(1.0 - decay**2)
    for t in range(1, shape[1]):
        out[:, t] = decay * out[:, t - 1] + spread * kicks[:, t]
    return out


def train(
    data: TrainingSet,
    options: TrainOptions,
    noise: float,
    progress: Callable[[int, float], None] | None = None,
    gripper: int | None = None,
    gripper_weight: float = 1.0,
    angle_noise: float = 0.0,
    warmup: int = 0,
    velocity_noise: float | None = None,
    angle_drift: float = 0.0,
) -> Trained:
    """Train a fresh model on ``data``; ``progress(epoch, loss)`` after each epoch. gripper: the
    gripper's joint index, its channels weighted ``gripper_weight`` in the loss; angle_noise [rad]:
    noise on the input angles, taken off the angle's target too (:class:`TrainOptions`); warmup:
    the leading policy's warm-up steps, put before every sequence (:func:`padded`);
    velocity_noise: the input velocities' noise instead of ``noise`` (None: ``noise``);
    angle_drift [s]: the angle noise's time constant (0: a fresh draw every step; else an
    offset that wanders as a follower drifting off its path does, :func:`drift`)."""
    torch = torch_module()
    torch.manual_seed(options.seed)
    rng = np.random.default_rng(options.seed)
    x_np, y_np, mask_np = padded(data, warmup)
    x_all, y_all, mask_all = (torch.from_numpy(a) for a in (x_np, y_np, mask_np))
    shape = ModelShape(data.inputs.mean.shape[0], data.targets.mean.shape[0], options.hidden, options.layers)
    model = build_model(shape)
    optimiser = torch.optim.Adam(model.parameters(), lr=options.learning_rate)
    n_out = y_np.shape[2]
    n = n_out // 3
    weights = torch.from_numpy(channel_weights(n_out, gripper, gripper_weight))
    # an angle put off by e [rad] is e / scale in the input's units and, the target being the
    # move from that angle, −e / scale in the target's
    in_scale = torch.from_numpy(data.inputs.scale[:n].astype(np.float32))
    out_scale = torch.from_numpy(data.targets.scale[:n].astype(np.float32))
    spread = torch.full((x_np.shape[2],), float(noise))  # each input channel's noise
    if velocity_noise is not None:
        spread[n : 2 * n] = float(velocity_noise)
    started, losses = time.process_time(), []
    length = x_np.shape[1]
    phases: dict[str, list[int]] = {}
    for i, sequence in enumerate(data.sequences):
        phases.setdefault(sequence.recording, []).append(i)
    for epoch in range(options.epochs):
        # one phase of each recording, drawn anew each epoch (the phases are the same motion a
        # tick apart: over the epochs all are used, and an epoch costs one phase's steps)
        rows = torch.from_numpy(np.array([each[rng.integers(len(each))] for each in phases.values()]))
        x_epoch, y_epoch, mask_epoch = x_all[rows], y_all[rows], mask_all[rows]
        state, total, weight = None, 0.0, 0.0
        if angle_noise > 0 and angle_drift > 0:
            steps = angle_drift * data.rate
            wander = torch.from_numpy(drift(rng, (len(rows), length, n), angle_noise, steps))
        for begin in range(0, length, options.window):
            x = x_epoch[:, begin : begin + options.window]
            y = y_epoch[:, begin : begin + options.window]
            mask = mask_epoch[:, begin : begin + options.window]
            if noise > 0 or velocity_noise:
                x = x + spread * torch.from_numpy(rng.standard_normal(x.shape).astype(np.float32))
            if angle_noise > 0:
                if angle_drift > 0:
                    off = wander[:, begin : begin + options.window]
                else:
                    draw = rng.standard_normal((*x.shape[:2], n)).astype(np.float32)
                    off = angle_noise * torch.from_numpy(draw)
                x = torch.cat([x[..., :n] + off / in_scale, x[..., n:]], dim=2)
                y = torch.cat([y[..., :n] - off / out_scale, y[..., n:]], dim=2)
            prediction, state = model(x, state)
            state = tuple(s.detach() for s in state)  # carried on, but no gradient through it
            real = float(mask.sum())
            if real == 0:
                continue
            loss = ((((prediction - y) ** 2) * weights).mean(dim=2) * mask).sum() / real
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total, weight = total + float(loss.detach()) * real, weight + real
        losses.append(total / max(weight, 1.0))
        if progress is not None:
            progress(epoch, losses[-1])
    weights = {key: value.detach().clone() for key, value in model.state_dict().items()}
    return Trained(shape, weights, losses, time.process_time() - started)
