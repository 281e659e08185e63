"""Training a bilateral policy on a :class:`~.dataset.TrainingSet` (PyTorch, on the CPU).

Stateful truncated backpropagation through time: every sequence runs from its first step with
a zero state, as the policy does when it leads, and the state is carried from one window of
``window`` policy steps to the next (gradients stop at the window's start). An epoch runs one
decimation phase of every recording (drawn anew each epoch) side by side as one batch, padded
at the end and masked there. Trained on independent windows that each started from a zero
state, the same network never saw a state older than one window, yet leading a run builds one
over the whole run: its angle drifted 1–1.5 rad from the demonstration within 10 s. The loss is
the mean squared error of the normalised targets; Gaussian noise of ``[policy] input_noise`` is
added to the normalised inputs (robustness to a follower that drifts from the demonstrations).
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


@dataclass
class Trained:
    """The weights (a state dict), the model's shape, the loss of every epoch, the seconds taken."""

    shape: ModelShape
    weights: dict
    losses: list[float] = field(default_factory=list)
    seconds: float = 0.0


def padded(data: TrainingSet) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every sequence normalised and padded to the longest: inputs (B, T, in), targets
    (B, T, out) and the mask (B, T) of real steps."""
    longest = max(s.inputs.shape[0] for s in data.sequences)
    b, n_in, n_out = len(data.sequences), data.inputs.mean.shape[0], data.targets.mean.shape[0]
    x = np.zeros((b, longest, n_in), np.float32)
    y = np.zeros((b, longest, n_out), np.float32)
    mask = np.zeros((b, longest), np.float32)
    for i, sequence in enumerate(data.sequences):
        t = sequence.inputs.shape[0]
        x[i, :t] = data.inputs.apply(sequence.inputs)
        y[i, :t] = data.targets.apply(sequence.targets)
        x[i, t:] = x[i, t - 1]  # padding holds the last step (masked out of the loss)
        mask[i, :t] = 1.0
    return x, y, mask


def train(
    data: TrainingSet,
    options: TrainOptions,
    noise: float,
    progress: Callable[[int, float], None] | None = None,
) -> Trained:
    """Train a fresh model on ``data``; ``progress(epoch, loss)`` after each epoch."""
    torch = torch_module()
    torch.manual_seed(options.seed)
    rng = np.random.default_rng(options.seed)
    x_np, y_np, mask_np = padded(data)
    x_all, y_all, mask_all = (torch.from_numpy(a) for a in (x_np, y_np, mask_np))
    shape = ModelShape(data.inputs.mean.shape[0], data.targets.mean.shape[0], options.hidden, options.layers)
    model = build_model(shape)
    optimiser = torch.optim.Adam(model.parameters(), lr=options.learning_rate)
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
        for begin in range(0, length, options.window):
            x = x_epoch[:, begin : begin + options.window]
            y = y_epoch[:, begin : begin + options.window]
            mask = mask_epoch[:, begin : begin + options.window]
            if noise > 0:
                x = x + noise * torch.from_numpy(rng.standard_normal(x.shape).astype(np.float32))
            prediction, state = model(x, state)
            state = tuple(s.detach() for s in state)  # carried on, but no gradient through it
            real = float(mask.sum())
            if real == 0:
                continue
            loss = (((prediction - y) ** 2).mean(dim=2) * mask).sum() / real
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total, weight = total + float(loss.detach()) * real, weight + real
        losses.append(total / max(weight, 1.0))
        if progress is not None:
            progress(epoch, losses[-1])
    weights = {key: value.detach().clone() for key, value in model.state_dict().items()}
    return Trained(shape, weights, losses, time.process_time() - started)
