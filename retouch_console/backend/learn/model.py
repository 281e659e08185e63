"""The policy's network: a recurrent model in the Sakaino/Tsuji form (PyTorch, on the CPU).

An LSTM reads the normalised follower state (3 n channels) one policy step at a time and a
linear head gives the normalised command one step later (3 n channels). The anchor is 2 layers
× 400 units (≈ 2 M parameters for 24 channels); the size is the training's option. torch is
imported here only, and only by whoever builds or runs a model (the ``[learn]`` extra).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from retouch_console.errors import RetouchError

#: The model's kind, as a policy folder names it.
KIND = "lstm"


@dataclass(frozen=True)
class ModelShape:
    """channels in and out, LSTM hidden units and layers."""

    inputs: int
    outputs: int
    hidden: int = 400
    layers: int = 2

    def to_dict(self) -> dict:
        return {"kind": KIND, **asdict(self)}

    @classmethod
    def from_dict(cls, data: dict) -> ModelShape:
        if data.get("kind") != KIND:
            raise RetouchError(f"a policy model of kind {data.get('kind')!r}: this version runs '{KIND}'")
        values = {key: data[key] for key in ("inputs", "outputs", "hidden", "layers")}
        if not all(isinstance(v, int) and 0 < v <= 4096 for v in values.values()):
            raise RetouchError("a policy model's sizes must be whole numbers in 1 .. 4096")
        return cls(**values)


def torch_module():
    """torch, or one line saying how to install it."""
    try:
        import torch
    except ImportError as exc:
        raise RetouchError(
            f"training and running a policy need PyTorch ({exc}); pip install 'retouch-console[learn]'"
        ) from None
    return torch


def build_model(shape: ModelShape):
    """A fresh network of ``shape`` (torch.nn.Module): ``forward(x (B, T, in), state)`` gives
    ``(y (B, T, out), state)``."""
    torch = torch_module()
    nn = torch.nn

    class BilateralLSTM(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.lstm = nn.LSTM(shape.inputs, shape.hidden, shape.layers, batch_first=True)
            self.head = nn.Linear(shape.hidden, shape.outputs)

        def forward(self, x, state=None):
            features, state = self.lstm(x, state)
            return self.head(features), state

    return BilateralLSTM()
