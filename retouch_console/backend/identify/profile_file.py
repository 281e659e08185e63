"""Writing a plant profile (``profiles/<name>.toml``) of the extended structure, and checking one.

The file is what :meth:`NominalModel.from_profile` reads; comments at the top say how it was made
and how well it fits. Written atomically (a temporary file renamed over the old one).
:func:`check_profile` reads a profile a user names as :meth:`NominalModel.from_profile` would,
but looks first (``stat``: never a FIFO or a device opened) and says in one line what is wrong.
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

import numpy as np

from retouch_console.backend.control.nominal import NominalModel
from retouch_console.backend.store.files import regular_file
from retouch_console.errors import ConfigError, RecordingError

#: A plant profile is a few kB of TOML; anything far larger is not one (and is not read whole).
MAX_PROFILE_BYTES = 1 << 20


def check_profile(config, name: str) -> NominalModel:
    """The nominal model of plant profile ``name`` (a name or a path, resolved as
    :meth:`RobotConfig.profile_path` does), or a one-line ConfigError: missing, not a regular
    file, too large, not UTF-8 text, not TOML, not the profile format."""
    path = config.profile_path(name)
    try:
        st = regular_file(path)
    except RecordingError as exc:
        hint = " (run 'retouch-console identify --sim' to make it)" if path.stem == "sim" else ""
        raise ConfigError(f"{exc}{hint}") from None
    if st.st_size > MAX_PROFILE_BYTES:
        raise ConfigError(f"{path}: {st.st_size} bytes, not a plant profile (at most {MAX_PROFILE_BYTES})")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not UTF-8 text, not a plant profile") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from None
    try:
        return NominalModel.from_tables(config, raw, str(path))
    except ConfigError:
        raise
    except Exception as exc:  # a table where a number belongs, and the like: still one line
        raise ConfigError(f"{path}: not a plant profile ({type(exc).__name__}: {exc})") from None


def _floats(values) -> str:
    return "[" + ", ".join(f"{float(v):.9g}" for v in np.ravel(values)) + "]"


def profile_text(model: NominalModel, comments: list[str], source: str) -> str:
    """The TOML text of ``model`` (structure "extended") with ``comments`` as its header."""
    lines = [f"# {c}" if c else "#" for c in comments]
    lines += [
        "",
        "[profile]",
        f'name = "{model.name}"',
        f'source = "{source}"',
        'structure = "extended"',
        "",
        "[sign]",
        "# joint sign mapping onto the paper's convention (θ_paper = sign·θ); +1: the coefficients carry it",
        f"angle = {_floats(model.sign)}",
        "",
        "[inertia]",
        "# kg·m²: J1 = j1·[1, s2², Q, s2²s3²s4² − 2s2²s4² + s4², s2² cos θ4, s2 c2 s4 c3],",
        "# J2 = j2·[1, s3²s4², cos θ4], J3 = j3·[1, s4²], J4.. = j_const (see nominal.py)",
        f"j1 = {_floats(model.j1)}",
        f"j2 = {_floats(model.j2)}",
        f"j3 = {_floats(model.j3)}",
        f"j_const = {_floats(model.j_const)}",
    ]
    if model.joint_floor is not None:
        lines.append(
            "# per-joint lower bound of J_i [kg·m²]: half the least inertia seen over the excitation"
        )
        lines.append(f"floor = {_floats(model.joint_floor)}")
    lines += [
        "",
        "[friction]",
        "# D θ̇ + F_c tanh(θ̇ / v_c): viscous [N·m·s/rad], coulomb [N·m], coulomb_velocity [rad/s]",
        f"viscous = {_floats(model.viscous)}",
        f"coulomb = {_floats(model.coulomb)}",
        f"coulomb_velocity = {model.coulomb_velocity:.9g}",
        "",
        "[gravity]",
    ]
    if np.any(model.gravity_paper != 0):
        lines.append(f"paper = {_floats(model.gravity_paper)}")
    if model.chain is not None:
        lines.append("# first mass moments w_j [kg·m] of the frames after joints 1.. (ChainGravity)")
        lines.append("chain = [")
        lines += [f"  {_floats(row)}," for row in model.chain.moments]
        lines.append("]")
    return "\n".join(lines) + "\n"


def write_profile(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
