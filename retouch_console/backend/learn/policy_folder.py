"""A trained policy on disk: one folder, written whole or not at all.

    POLICY/config.json   format, robot and joints, rate [Hz], channels, model shape, the
                         normalisation, where it starts and how long it leads, the training's
                         options and loss curve, and the lineage of every recording it was
                         trained on (name, operation, edited share)
    POLICY/weights.npz   the network's weights, one array per state-dict entry (numpy's own
                         format, read without pickle: a policy folder someone hands you cannot
                         run code when it is loaded)
    POLICY/loss.png      the loss curve (when matplotlib is installed)

``read_config`` and ``load_runner`` need no torch (``inspect``, the Library and the loop's
process read them); ``load_policy`` builds the torch network. Both refuse a policy of another
robot with one line.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from retouch_console.backend.learn.dataset import (
    INPUT_SIGNALS,
    TARGET_ANGLE,
    TARGET_SIGNALS,
    TrainingSet,
    absolute,
)
from retouch_console.backend.learn.model import ModelShape, build_model, torch_module
from retouch_console.backend.learn.normalizer import Normalizer
from retouch_console.backend.learn.runner import PolicyRunner
from retouch_console.backend.learn.training import Trained, TrainOptions
from retouch_console.backend.store.recording import now_iso
from retouch_console.errors import RefusedError, RetouchError

#: The folder layout's version (config.json's ``format``).
FORMAT = 1
#: The largest config.json read [bytes] (a policy's is a few kB).
MAX_CONFIG_BYTES = 1 << 20
#: The largest weights.npz read [bytes] (the anchor's 2 × 400 LSTM is ≈ 8 MB in float32).
MAX_WEIGHTS_BYTES = 1 << 30
WEIGHTS = "weights.npz"


def channel_names(config) -> dict[str, list[str]]:
    """Every input and target channel's name, e.g. ``follower.angle.shoulder_pan``."""
    joints = list(config.joint_names)
    return {
        "inputs": [f"follower.{s}.{j}" for s in INPUT_SIGNALS for j in joints],
        "targets": [f"command.{s}.{j}" for s in TARGET_SIGNALS for j in joints],
    }


def save_policy(
    folder: Path, trained: Trained, data: TrainingSet, config, options: TrainOptions, noise: float
) -> Path:
    """Write the policy to ``folder`` (which must not exist yet), all of it or nothing."""
    folder = Path(folder)
    if folder.exists():
        raise RefusedError(f"{folder}: exists already; choose another --out")
    folder.parent.mkdir(parents=True, exist_ok=True)
    spec = {
        "format": FORMAT,
        "created": now_iso(),
        "robot": config.name,
        "joints": list(config.joint_names),
        "rate": data.rate,
        "decimation": data.decimation,
        "channels": channel_names(config),
        "model": trained.shape.to_dict(),
        "normalisation": {"inputs": data.inputs.to_dict(), "targets": data.targets.to_dict()},
        "target_angle": TARGET_ANGLE,
        "start": [float(v) for v in data.start],
        "duration": data.duration,
        "training": {
            **asdict(options),
            "noise": noise,
            "pairs": data.n_pairs,
            "losses": trained.losses,
            "cpu_seconds": trained.seconds,
        },
        "lineage": [asdict(source) for source in data.sources],
    }
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=folder.parent))
    try:
        (tmp / "config.json").write_text(json.dumps(spec, indent=1) + "\n", encoding="utf-8")
        arrays = {key: value.detach().cpu().numpy() for key, value in trained.weights.items()}
        np.savez(tmp / WEIGHTS, **arrays)
        _loss_figure(trained.losses, tmp / "loss.png")
        os.rename(tmp, folder)  # the folder appears whole
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return folder


def _loss_figure(losses: list[float], path: Path) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:  # the figure is optional (the [plots] extra); the curve is in config.json
        return
    figure, axes = plt.subplots(figsize=(5, 3), dpi=100)
    axes.semilogy(np.arange(1, len(losses) + 1), losses)
    axes.set_xlabel("epoch")
    axes.set_ylabel("loss (normalised MSE)")
    axes.set_title("training loss")
    figure.tight_layout()
    figure.savefig(path)
    plt.close(figure)


def read_config(folder: Path) -> dict:
    """The policy's config.json (no torch), or one line saying why it is not a policy."""
    path = Path(folder) / "config.json"
    try:
        if not path.is_file():
            raise RefusedError(f"{folder}: not a policy folder (no config.json)")
        if path.stat().st_size > MAX_CONFIG_BYTES:
            raise RefusedError(f"{path}: larger than a policy's config ({MAX_CONFIG_BYTES} bytes)")
        spec = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RefusedError(f"{path}: not a policy's config ({exc})") from None
    if not isinstance(spec, dict) or spec.get("format") != FORMAT:
        raise RefusedError(f"{path}: not a policy of format {FORMAT}")
    return spec


@dataclass
class Policy:
    """A loaded policy: its config, network (eval mode) and normalisers. ``run`` maps follower
    states (T, 3n) [rad, rad/s, N·m] to the predicted next commands (T, 3n), one policy step
    each, the recurrent state carried through (``state`` in, the new one out)."""

    spec: dict
    model: object
    inputs: Normalizer
    targets: Normalizer

    @property
    def rate(self) -> float:
        return float(self.spec["rate"])

    def run(self, follower: np.ndarray, state=None):
        torch = torch_module()
        x = torch.from_numpy(self.inputs.apply(np.asarray(follower, float)).astype(np.float32))[None]
        with torch.no_grad():
            y, state = self.model(x, state)
        return absolute(self.targets.invert(y[0].numpy().astype(float)), np.asarray(follower, float)), state


def _checked_spec(folder: Path, config) -> dict:
    spec = read_config(folder)
    if spec.get("robot") != config.name or spec.get("joints") != list(config.joint_names):
        raise RefusedError(f"{folder}: a policy of robot '{spec.get('robot')}', not '{config.name}'")
    control_rate = 1.0 / config.control.period
    try:
        rate, decimation = float(spec["rate"]), int(spec["decimation"])
        start, duration = np.asarray(spec["start"], float), float(spec["duration"])
    except (KeyError, TypeError, ValueError) as exc:
        raise RefusedError(f"{folder}: its config lacks {exc} (made by an older version: retrain)") from None
    if spec.get("target_angle") != TARGET_ANGLE:
        raise RefusedError(f"{folder}: its angle is not learnt {TARGET_ANGLE} (an older version: retrain)")
    if abs(rate * decimation - control_rate) > 1e-6 * control_rate:
        raise RefusedError(f"{folder}: its rate does not fit the control rate {control_rate:g} Hz")
    if start.shape != (3 * config.n_joints,) or not np.all(np.isfinite(start)):
        raise RefusedError(f"{folder}: its start is not {3 * config.n_joints} finite values")
    if not 0 < duration < 3600:
        raise RefusedError(f"{folder}: its duration {duration!r} s is not within 0 .. 3600 s")
    return spec


def _weights(folder: Path) -> dict[str, np.ndarray]:
    """The weights as numpy arrays: no pickle (an object array is refused, never run)."""
    path = Path(folder) / WEIGHTS
    try:
        if path.stat().st_size > MAX_WEIGHTS_BYTES:
            raise RefusedError(f"{path}: larger than a policy's weights ({MAX_WEIGHTS_BYTES} bytes)")
        with np.load(path, allow_pickle=False) as arrays:
            return {key: arrays[key] for key in arrays.files}
    except RefusedError:
        raise
    except Exception as exc:  # missing, truncated, foreign or pickled: one line
        raise RefusedError(f"{path}: cannot be read as a policy's weights ({exc})") from None


def _normalisers(spec: dict) -> tuple[Normalizer, Normalizer]:
    norm = spec["normalisation"]
    return Normalizer.from_dict(norm["inputs"]), Normalizer.from_dict(norm["targets"])


def read_parts(folder: Path, config) -> tuple[dict, dict[str, np.ndarray]]:
    """The policy's checked config and its weights as arrays (what :func:`runner_of` needs, and
    what the console hands the loop's process, which opens no files)."""
    spec, weights = _checked_spec(folder, config), _weights(folder)
    runner_of(spec, weights, str(folder))  # everything checked here, where a file is read
    return spec, weights


def runner_of(spec: dict, weights: dict[str, np.ndarray], where: str = "policy") -> PolicyRunner:
    """The numpy network of a checked config and its weights (one line when they do not fit)."""
    try:
        shape = ModelShape.from_dict(spec["model"])
        inputs, targets = _normalisers(spec)
    except (KeyError, TypeError, ValueError, RetouchError) as exc:
        raise RefusedError(f"{where}: its model or normalisation cannot be read ({exc})") from None
    return PolicyRunner(shape, weights, inputs, targets)


def load_runner(folder: Path, config) -> tuple[PolicyRunner, dict]:
    """The policy in ``folder`` as a numpy :class:`~.runner.PolicyRunner` and its config (no
    torch; one line when it is of another robot or its files are not a policy's)."""
    spec, weights = _checked_spec(folder, config), _weights(folder)
    return runner_of(spec, weights, str(folder)), spec


def load_policy(folder: Path, config) -> Policy:
    """The policy in ``folder`` for ``config``'s robot as a torch network (training, tests)."""
    spec = _checked_spec(folder, config)
    shape = ModelShape.from_dict(spec["model"])
    torch = torch_module()
    model = build_model(shape)
    try:
        model.load_state_dict({key: torch.from_numpy(value) for key, value in _weights(folder).items()})
    except RuntimeError as exc:  # another shape's weights
        raise RefusedError(f"{folder}/{WEIGHTS}: not this policy's weights ({exc})") from None
    model.eval()
    return Policy(spec, model, *_normalisers(spec))


def summary_lines(folder: Path) -> list[str]:
    """``inspect POLICY``: what the policy is and what it was trained on (no torch needed)."""
    spec = read_config(folder)
    model, training = spec.get("model", {}), spec.get("training", {})
    losses = training.get("losses") or [float("nan")]
    lines = [
        f"policy      {Path(folder).name} ({spec.get('created', '?')})",
        f"robot       {spec.get('robot')}, {len(spec.get('joints', []))} joints; at {spec.get('rate')} Hz"
        f" (every {spec.get('decimation')}th control tick)",
        f"model       {model.get('kind')} {model.get('layers')} x {model.get('hidden')}:"
        f" {model.get('inputs')} channels in (the follower's θ, θ̇, τ_res), {model.get('outputs')} out"
        " (the command's next θ, θ̇, τ)",
        f"training    {training.get('epochs')} epochs, seed {training.get('seed')},"
        f" {training.get('pairs')} pairs, noise {training.get('noise')},"
        f" loss {losses[0]:.4g} -> {losses[-1]:.4g},"
        f" {training.get('cpu_seconds', 0.0):.1f} s CPU",
        f"trained on  {len(spec.get('lineage', []))} recordings:",
    ]
    for source in spec.get("lineage", []):
        edited = (
            f", {100 * source.get('edited_share', 0.0):.0f} % edited" if source.get("edited_share") else ""
        )
        lines.append(
            f"  {source.get('name')}  {source.get('operation')}, {source.get('duration', 0.0):.2f} s{edited}"
        )
    return lines
