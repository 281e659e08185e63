"""A trained policy run with numpy alone: the network of ``model.py`` one policy step at a time.

The loop's process runs policies through this, never through torch: importing torch costs
seconds and hundreds of MB, its threads would compete with the loop for the two cores, and a
console that runs (but does not train) a policy should not need the ``[learn]`` extra. The
arithmetic is PyTorch's LSTM (gates i, f, g, o in that order; c' = f c + i g, h' = o tanh c')
in float64; a test holds it to torch's outputs.
"""

from __future__ import annotations

import copy

import numpy as np

from retouch_console.backend.learn.dataset import absolute
from retouch_console.backend.learn.model import ModelShape
from retouch_console.backend.learn.normalizer import Normalizer
from retouch_console.errors import RefusedError


def single_threaded_blas() -> None:
    """Keep numpy's BLAS on one thread in this process. A policy's matrix-vector products are
    small; BLAS's own threads, woken for each, cost more than the product on a loaded machine
    and compete with the loop for its cores: a 1600 × 400 product took 2.65 ms with OpenBLAS's
    threads and 0.44 ms on one, at load 7 on the 2-core machine (``bench runtime --policy``)."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(1, user_api="blas")


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * x))  # no overflow warning for large |x|


class PolicyRunner:
    """One policy's network and normalisers, with its recurrent state.

    weights: the state dict's arrays by name (``lstm.weight_ih_l0`` …, ``head.weight``);
    ``step(follower)`` takes the follower's θ, θ̇, τ_res (3n,) [rad, rad/s, N·m] and gives the
    predicted command one policy step later (3n,) [rad, rad/s, N·m]."""

    def __init__(
        self, shape: ModelShape, weights: dict[str, np.ndarray], inputs: Normalizer, targets: Normalizer
    ) -> None:
        single_threaded_blas()
        self.shape, self.inputs, self.targets = shape, inputs, targets
        gates = 4 * shape.hidden
        self.layers: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        try:
            for k in range(shape.layers):
                width = shape.inputs if k == 0 else shape.hidden
                w_ih = self._array(weights, f"lstm.weight_ih_l{k}", (gates, width))
                w_hh = self._array(weights, f"lstm.weight_hh_l{k}", (gates, shape.hidden))
                bias = self._array(weights, f"lstm.bias_ih_l{k}", (gates,)) + self._array(
                    weights, f"lstm.bias_hh_l{k}", (gates,)
                )
                self.layers.append((w_ih, w_hh, bias))
            self.head_w = self._array(weights, "head.weight", (shape.outputs, shape.hidden))
            self.head_b = self._array(weights, "head.bias", (shape.outputs,))
        except KeyError as exc:
            raise RefusedError(f"the policy's weights have no {exc.args[0]}") from None
        if inputs.mean.shape != (shape.inputs,) or targets.mean.shape != (shape.outputs,):
            raise RefusedError("the policy's normalisation does not fit its model's channels")
        self.reset()

    @staticmethod
    def _array(weights: dict[str, np.ndarray], key: str, shape: tuple[int, ...]) -> np.ndarray:
        value = np.asarray(weights[key], dtype=np.float64)
        if value.shape != shape or not np.all(np.isfinite(value)):
            raise RefusedError(f"the policy's '{key}' is not a finite {shape} array")
        return value

    def fresh(self) -> PolicyRunner:
        """A runner of the same network (weights shared, read-only) with a state of its own."""
        runner = copy.copy(self)
        runner.reset()
        return runner

    def reset(self) -> None:
        """Back to the state of a policy's first step (zeros, as in training)."""
        n = self.shape.hidden
        self.h = [np.zeros(n) for _ in self.layers]
        self.c = [np.zeros(n) for _ in self.layers]

    def step(self, follower: np.ndarray) -> np.ndarray:
        """The predicted command (3n,) for the next policy step; the state moves one step."""
        follower = np.asarray(follower, dtype=np.float64)
        x = self.inputs.apply(follower)
        n = self.shape.hidden
        for k, (w_ih, w_hh, bias) in enumerate(self.layers):
            z = w_ih @ x + w_hh @ self.h[k] + bias
            i, f = _sigmoid(z[:n]), _sigmoid(z[n : 2 * n])
            g, o = np.tanh(z[2 * n : 3 * n]), _sigmoid(z[3 * n :])
            self.c[k] = f * self.c[k] + i * g
            self.h[k] = x = o * np.tanh(self.c[k])
        return absolute(self.targets.invert(self.head_w @ x + self.head_b), follower)
