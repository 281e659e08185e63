"""Training a bilateral policy on a :class:`~.dataset.TrainingSet` (PyTorch, on the CPU).

An epoch is one pass over every recording, each at one of its decimation phases drawn at random
(the phases are the same motion shifted by a tick: over the epochs every phase is used, and an
epoch costs one phase's pairs, not all ten). Each sequence is cut into windows of ``window``
policy steps (truncated backpropagation through time: the state starts at zero in every window,
as it does when the policy starts at a recording's first step); the windows are shuffled into
batches. The loss is the mean squared
error of the normalised targets; Gaussian noise of ``[policy] input_noise`` is added to the
normalised inputs (robustness to a follower that drifts from the demonstrations). Seeded: the
same data, options and seed give the same weights.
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
    """epochs; seed; hidden units and layers; window [policy steps]; batch [windows]; learning
    rate; noise [normalised units] (None: the robot's ``[policy] input_noise``)."""

    epochs: int = 30
    seed: int = 0
    hidden: int = 400
    layers: int = 2
    window: int = 50
    batch: int = 16
    learning_rate: float = 1e-3
    noise: float | None = None


@dataclass
class Trained:
    """The weights (a state dict), the model's shape, the loss of every epoch, the seconds taken."""

    shape: ModelShape
    weights: dict
    losses: list[float] = field(default_factory=list)
    seconds: float = 0.0


def windows(data: TrainingSet, sequence, length: int) -> tuple[np.ndarray, np.ndarray]:
    """The whole windows of ``sequence``, normalised: (W, length, in), (W, length, out)."""
    x, y = data.inputs.apply(sequence.inputs), data.targets.apply(sequence.targets)
    usable = (x.shape[0] // length) * length
    return (
        x[:usable].reshape(-1, length, x.shape[1]).astype(np.float32),
        y[:usable].reshape(-1, length, y.shape[1]).astype(np.float32),
    )


def by_recording(data: TrainingSet, length: int) -> list[list[tuple[np.ndarray, np.ndarray]]]:
    """For each recording, the windows of each of its phases."""
    grouped: dict[str, list] = {}
    for sequence in data.sequences:
        grouped.setdefault(sequence.recording, []).append(windows(data, sequence, length))
    return list(grouped.values())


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
    length = min(options.window, min(s.inputs.shape[0] for s in data.sequences))
    recordings = by_recording(data, length)
    shape = ModelShape(data.inputs.mean.shape[0], data.targets.mean.shape[0], options.hidden, options.layers)
    model = build_model(shape)
    optimiser = torch.optim.Adam(model.parameters(), lr=options.learning_rate)
    started, losses = time.process_time(), []
    for epoch in range(options.epochs):
        chosen = [phases[rng.integers(len(phases))] for phases in recordings]  # one phase each
        x_all = torch.from_numpy(np.concatenate([x for x, _ in chosen]))
        y_all = torch.from_numpy(np.concatenate([y for _, y in chosen]))
        order = rng.permutation(x_all.shape[0])
        total = 0.0
        for begin in range(0, order.shape[0], options.batch):
            index = torch.from_numpy(order[begin : begin + options.batch])
            x, y = x_all[index], y_all[index]
            if noise > 0:
                x = x + noise * torch.from_numpy(rng.standard_normal(x.shape).astype(np.float32))
            prediction, _ = model(x)
            loss = torch.nn.functional.mse_loss(prediction, y)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += float(loss.detach()) * index.shape[0]
        losses.append(total / order.shape[0])
        if progress is not None:
            progress(epoch, losses[-1])
    weights = {key: value.detach().clone() for key, value in model.state_dict().items()}
    return Trained(shape, weights, losses, time.process_time() - started)
