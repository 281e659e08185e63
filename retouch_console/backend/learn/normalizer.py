"""Per-channel normalisation of a policy's inputs and targets, stored with the policy.

A channel's values become (x − mean) / scale. The scale is the channel's standard deviation,
floored (a channel that never moves — a gripper held shut, a joint at rest — would otherwise
divide by zero and turn the training noise into huge excursions).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The smallest scale a channel gets [its own unit: rad, rad/s or N·m].
MIN_SCALE = 1e-3


@dataclass(frozen=True)
class Normalizer:
    """mean and scale, (channels,) each, in the channels' own units."""

    mean: np.ndarray
    scale: np.ndarray

    @classmethod
    def fit(cls, blocks: list[np.ndarray]) -> Normalizer:
        """The mean and floored standard deviation over every row of ``blocks`` ((n_i, c) each)."""
        rows = np.concatenate(blocks, axis=0)
        return cls(rows.mean(axis=0), np.maximum(rows.std(axis=0), MIN_SCALE))

    def apply(self, values: np.ndarray) -> np.ndarray:
        """``values`` (..., c) in normalised units."""
        return (values - self.mean) / self.scale

    def invert(self, normalised: np.ndarray) -> np.ndarray:
        """Normalised values (..., c) back in the channels' units."""
        return normalised * self.scale + self.mean

    def to_dict(self) -> dict[str, list[float]]:
        return {"mean": self.mean.tolist(), "scale": self.scale.tolist()}

    @classmethod
    def from_dict(cls, data: dict) -> Normalizer:
        mean, scale = np.asarray(data["mean"], float), np.asarray(data["scale"], float)
        if (
            mean.shape != scale.shape
            or mean.ndim != 1
            or not (np.all(np.isfinite(mean)) and np.all(scale > 0))
        ):
            raise ValueError("a normaliser's mean and scale must be finite vectors of one length, scale > 0")
        return cls(mean, scale)
