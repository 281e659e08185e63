"""The controller's nominal model of one arm: inertia J(θ), friction, gravity g(θ), per joint.

Plant model per joint (paper, "Robot system"): ``J θ̈ = τ_ref − τ_res − D θ̇ − g(θ)``; J and D are
diagonal. Parameters belong to a *plant profile* (``robots/<robot>/profiles/<name>.toml``):

- ``structure = "paper"``: the paper's physical parameters (m2, m3, m4, c2, c3, c4, l24, ix2, ix3,
  iy2, J4..J8, D1..D8) put into the paper's formulas for J1..J3 and g2..g4.
- ``structure = "extended"``: the same formulas written as linear combinations of their
  trigonometric terms with free (identified) coefficients, plus documented extensions the paper
  leaves out: a constant term in J3, Coulomb friction, and the rigid-body gravity of the whole
  chain (:class:`ChainGravity`, which adds the wrist terms g5..g7). See ``retouch-console
  identify``.

Joint sign mapping. The paper's formulas are written in the paper's joint convention; ``sign``
(+1/−1 per joint) maps ours onto it: θ_paper = sign·θ and τ = sign·τ_paper. Checked against
MuJoCo's gravity torques (``qfrc_bias`` at rest) at 400 random poses of our arm (zero pose = arm
straight up; joints 2, 4, 6 turn about −y): the paper's g2..g4, with their two coefficients
A = g(c2 m2 + m4 l24) and B = g m4 c4 fitted, match (≈ 0.03 N·m rms) only with θ4_paper = θ4 + π
(the paper's elbow zero is the folded arm: its J2 = … − 2 c4 l2 m4 cos θ4 is smallest at θ4 = 0)
and a consistent direction flip (e.g. joint 4 reversed); even then A ≈ −2.33 and B ≈ −1.28 N·m
come out *negative* against the paper's +1.10 and +1.27: in our convention the paper's g is the
torque gravity exerts, and used as written it makes the arm fall. Without the π offset no sign
choice fits with A and B of equal sign. The "extended" structure needs none of this: its
coefficients are free (every J term is invariant under the offset up to a coefficient's sign)
and its gravity is the chain's own, so identified profiles keep ``sign = +1``
(:func:`retouch_console.backend.control.identification.paper_gravity_mapping`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from retouch_console.errors import ConfigError
from retouch_console.robot.config import RobotConfig

# Number of coefficients of each formula (see the functions below).
N_J1, N_J2, N_J3, N_GRAVITY_PAPER = 6, 3, 2, 6


@dataclass(frozen=True)
class ChainGravity:
    """Rigid-body gravity of a serial chain with principal joint axes, linear in its parameters.

    The potential is ``U = g Σ_j e_zᵀ R_j(θ) w_j`` (plus a constant), where R_j is the rotation of
    the frame after joint j and w_j [kg·m] the first mass moment carried by that frame (its links'
    m·c plus the joint offset to the next joint times all mass beyond). The holding torque is
    ``τ_i = ∂U/∂θ_i = g (e_zᵀ R_i)·(a_i × W_i)`` with ``W_i = w_i + Rot_{i+1} W_{i+1}`` (backward).
    The paper's g2..g4 are this formula for lumped point masses on links 2 and 4.

    axes: (n,) index of each joint's principal axis (0 x, 1 y, 2 z); axis_sign: (n,) ±1;
    moments: (n, 3) w_j [kg·m]; gravity [m/s²].
    """

    axes: tuple[int, ...]
    axis_sign: tuple[float, ...]
    moments: np.ndarray
    gravity: float

    def __post_init__(self) -> None:
        # Python floats for the per-tick math (indexing a numpy array per element is slow)
        object.__setattr__(self, "_w", np.asarray(self.moments, dtype=float).tolist())
        object.__setattr__(self, "_plan", tuple(zip(self.axes, (float(s) for s in self.axis_sign))))
        object.__setattr__(self, "_fast", _straight_line(self._plan, self._w, float(self.gravity)))

    @staticmethod
    def principal_axes(config: RobotConfig, count: int) -> tuple[tuple[int, ...], tuple[float, ...]]:
        """The first ``count`` controlled joints' axes as (index, sign); other axes are refused."""
        axes, signs = [], []
        for joint in config.joints[:count]:
            nonzero = [k for k, v in enumerate(joint.axis) if v != 0.0]
            if len(nonzero) != 1 or abs(abs(joint.axis[nonzero[0]]) - 1.0) > 1e-9:
                raise ConfigError(f"joint '{joint.name}': chain gravity needs a unit principal axis")
            axes.append(nonzero[0])
            signs.append(math.copysign(1.0, joint.axis[nonzero[0]]))
        return tuple(axes), tuple(signs)

    def torques(self, angle: list[float]) -> list[float]:
        """Holding torques [N·m] of the chain's joints at ``angle`` [rad] (Python floats, fast).

        Runs a straight-line function generated for this chain's axes and moments (no loops, no
        branches): the same arithmetic as :meth:`torques_reference`, a few times faster.
        """
        return self._fast(angle)

    def torques_reference(self, angle: list[float]) -> list[float]:
        """The chain's holding torques [N·m], written as loops (the definition :meth:`torques` runs)."""
        plan, w, n = self._plan, self._w, len(self.axes)
        cos, sin = math.cos, math.sin
        cs = [(cos(angle[i]), s * sin(angle[i])) for i, (_, s) in enumerate(plan)]
        rows = []
        rx, ry, rz = 0.0, 0.0, 1.0  # e_zᵀ R_0 (the base frame is the world frame)
        for i in range(n):
            a = plan[i][0]
            c, sn = cs[i]  # the row turns by −angle: r Rot = Rotᵀ r
            if a == 0:
                ry, rz = c * ry + sn * rz, -sn * ry + c * rz
            elif a == 1:
                rx, rz = c * rx - sn * rz, sn * rx + c * rz
            else:
                rx, ry = c * rx + sn * ry, -sn * rx + c * ry
            rows.append((rx, ry, rz))
        out = [0.0] * n
        wx = wy = wz = 0.0
        g = self.gravity
        for i in range(n - 1, -1, -1):
            if i < n - 1:
                a = plan[i + 1][0]
                c, sn = cs[i + 1]  # W turns by +angle into the frame before
                if a == 0:
                    wy, wz = c * wy - sn * wz, sn * wy + c * wz
                elif a == 1:
                    wx, wz = c * wx + sn * wz, -sn * wx + c * wz
                else:
                    wx, wy = c * wx - sn * wy, sn * wx + c * wy
            wi = w[i]
            wx, wy, wz = wx + wi[0], wy + wi[1], wz + wi[2]
            a, s = plan[i]
            rx, ry, rz = rows[i]
            # row · (s e_a × W): e_x×W = (0, −Wz, Wy), e_y×W = (Wz, 0, −Wx), e_z×W = (−Wy, Wx, 0)
            if a == 0:
                dot = -ry * wz + rz * wy
            elif a == 1:
                dot = rx * wz - rz * wx
            else:
                dot = -rx * wy + ry * wx
            out[i] = g * s * dot
        return out


def _straight_line(plan, moments, gravity: float):
    """Compile ``angle -> torques`` for one chain as straight-line Python (see ChainGravity)."""
    n = len(plan)
    code = ["def chain(q):", "    cos, sin = _cos, _sin"]
    for i, (_, s) in enumerate(plan):
        code.append(f"    c{i} = cos(q[{i}]); s{i} = {s!r} * sin(q[{i}])")
    code.append("    rx, ry, rz = 0.0, 0.0, 1.0")
    rotate_row = {
        0: "ry, rz = c{i} * ry + s{i} * rz, -s{i} * ry + c{i} * rz",
        1: "rx, rz = c{i} * rx - s{i} * rz, s{i} * rx + c{i} * rz",
        2: "rx, ry = c{i} * rx + s{i} * ry, -s{i} * rx + c{i} * ry",
    }
    for i, (a, _) in enumerate(plan):
        code.append("    " + rotate_row[a].format(i=i))
        code.append(f"    r{i}x, r{i}y, r{i}z = rx, ry, rz")
    rotate_w = {
        0: "wy, wz = c{i} * wy - s{i} * wz, s{i} * wy + c{i} * wz",
        1: "wx, wz = c{i} * wx + s{i} * wz, -s{i} * wx + c{i} * wz",
        2: "wx, wy = c{i} * wx - s{i} * wy, s{i} * wx + c{i} * wy",
    }
    dot = {
        0: "-r{i}y * wz + r{i}z * wy",
        1: "r{i}x * wz - r{i}z * wx",
        2: "-r{i}x * wy + r{i}y * wx",
    }
    code.append("    wx = wy = wz = 0.0")
    for i in range(n - 1, -1, -1):
        if i < n - 1:
            code.append("    " + rotate_w[plan[i + 1][0]].format(i=i + 1))
        wx, wy, wz = (repr(float(v)) for v in moments[i])
        code.append(f"    wx += {wx}; wy += {wy}; wz += {wz}")
        code.append(f"    t{i} = {gravity * plan[i][1]!r} * ({dot[plan[i][0]].format(i=i)})")
    code.append("    return [" + ", ".join(f"t{i}" for i in range(n)) + "]")
    namespace = {"_cos": math.cos, "_sin": math.sin}
    exec("\n".join(code), namespace)  # noqa: S102 - generated from numbers we own, not input text
    return namespace["chain"]


def j1_terms(
    s2: float, c2: float, s3: float, c3: float, s4: float, c4: float, t2: float, t3: float, t4: float
):
    """The paper's J1 as 6 terms: 1, s2², Q, s2²s3²s4² − 2s2²s4² + s4², s2² cos θ4, s2 c2 s4 c3.

    Q = cos(−2θ2+θ3+2θ4) − cos(2θ2−θ3+2θ4) + cos(2θ2+θ3−2θ4) − cos(2θ2+θ3+2θ4).
    """
    q = (
        math.cos(-2 * t2 + t3 + 2 * t4)
        - math.cos(2 * t2 - t3 + 2 * t4)
        + math.cos(2 * t2 + t3 - 2 * t4)
        - math.cos(2 * t2 + t3 + 2 * t4)
    )
    s2s, s4s = s2 * s2, s4 * s4
    return (1.0, s2s, q, s2s * s3 * s3 * s4s - 2 * s2s * s4s + s4s, s2s * c4, s2 * c2 * s4 * c3)


def paper_coefficients(model: dict[str, Any], gravity: float) -> dict[str, np.ndarray]:
    """The paper's physical parameters turned into the coefficients of the formulas' terms."""
    m2, m3, m4 = model["m2"], model["m3"], model["m4"]
    c2, c3, c4, l2 = model["c2"], model["c3"], model["c4"], model["l24"]
    ix2, ix3, iy2 = model["ix2"], model["ix3"], model["iy2"]
    sq = c2 * c2 * m2 + c3 * c3 * m3 + 2 * c3 * l2 * m3 + ix2 + ix3 + l2 * l2 * m3 + l2 * l2 * m4
    k4 = c4 * c4 * m4
    j1 = [iy2, sq + k4 - iy2, -k4 / 8, k4, -2 * c4 * l2 * m4, 2 * c4 * l2 * m4]
    j2 = [sq + k4, -k4, -2 * c4 * l2 * m4]
    j3 = [0.0, k4]
    moment4 = gravity * m4 * c4
    g = [gravity * (c2 * m2 + m3 * (c3 + l2) + m4 * l2), moment4, -moment4, -moment4, moment4, -moment4]
    return {"j1": np.array(j1), "j2": np.array(j2), "j3": np.array(j3), "gravity_paper": np.array(g)}


def paper_inertia_tables(config: RobotConfig, name: str, gravity: dict[str, Any]) -> dict[str, Any]:
    """Profile tables of an extended model: the paper profile's inertia and viscous friction, and
    the ``gravity`` table given ({}: none; {"chain": moments}: a rigid chain's)."""
    model = config.load_profile("paper")["model"]
    coeffs = paper_coefficients(model, config.control.gravity)
    return {
        "profile": {"name": name, "structure": "extended"},
        "inertia": {
            "j1": coeffs["j1"].tolist(),
            "j2": coeffs["j2"].tolist(),
            "j3": coeffs["j3"].tolist(),
            "j_const": model["j_const"],
        },
        "friction": {"viscous": model["d"]},
        "gravity": gravity,
    }


@dataclass(frozen=True)
class NominalModel:
    """Nominal model of one arm. Arrays are per controlled joint (n,) unless noted.

    sign: joint sign mapping to the paper's convention (±1). j1 (6,), j2 (3,), j3 (2,): the
    coefficients [kg·m²] of the terms of J1..J3 (:func:`j1_terms`; J2 = j2·[1, s3²s4², cos θ4];
    J3 = j3·[1, s4²]); j_const (n−3,): J4..Jn [kg·m²]; floor [kg·m²]: lower bound of every J_i
    ([control].inertia_floor); joint_floor (n,) [kg·m²]: optional per-joint lower bounds from the
    profile (identification sets them from the inertia seen over the excitation).
    viscous [N·m·s/rad], coulomb [N·m], coulomb_velocity [rad/s]: friction
    ``D θ̇ + F_c tanh(θ̇ / v_c)``. gravity_paper (6,) [N·m]: g2 = p0 s2 + p1 s4c2c3 + p2 cos4 s2,
    g3 = p3 s2s3s4, g4 = p4 s2c3cos4 + p5 s4c2 (paper's convention). chain: optional
    :class:`ChainGravity` (our convention), added to the paper's terms.
    """

    name: str
    structure: str
    sign: np.ndarray
    j1: np.ndarray
    j2: np.ndarray
    j3: np.ndarray
    j_const: np.ndarray
    floor: float
    viscous: np.ndarray
    coulomb: np.ndarray
    coulomb_velocity: float
    gravity_paper: np.ndarray
    chain: ChainGravity | None = None
    joint_floor: np.ndarray | None = None

    @property
    def n_joints(self) -> int:
        return len(self.viscous)

    @property
    def has_coulomb(self) -> bool:
        """True when any joint has Coulomb friction (else friction is D θ̇ alone)."""
        return self._has_coulomb

    # ------------------------------------------------------------------ evaluation

    def inertia(self, angle: np.ndarray) -> np.ndarray:
        """Nominal inertia J_i(θ) [kg·m²], (n,), floored at ``floor``."""
        return np.array(self.inertia_list(np.asarray(angle, dtype=float).tolist()))

    def inertia_list(self, angle: list[float]) -> list[float]:
        """J(θ) [kg·m²] as a list, from ``angle`` as a list of floats (the per-tick path)."""
        sg = self._sign_list
        t2, t3, t4 = sg[1] * angle[1], sg[2] * angle[2], sg[3] * angle[3]
        s2, c2, s3, c4 = math.sin(t2), math.cos(t2), math.sin(t3), math.cos(t4)
        s4 = math.sin(t4)
        k1, k2, k3 = self._j_lists
        s2s, s4s, s3s = s2 * s2, s4 * s4, s3 * s3
        if k1[2] != 0.0:
            q = (
                math.cos(-2 * t2 + t3 + 2 * t4)
                - math.cos(2 * t2 - t3 + 2 * t4)
                + math.cos(2 * t2 + t3 - 2 * t4)
                - math.cos(2 * t2 + t3 + 2 * t4)
            )
        else:
            q = 0.0
        j1 = (
            k1[0]
            + k1[1] * s2s
            + k1[2] * q
            + k1[3] * (s2s * s3s * s4s - 2 * s2s * s4s + s4s)
            + k1[4] * s2s * c4
            + k1[5] * s2 * c2 * s4 * math.cos(t3)
        )
        j2 = k2[0] + k2[1] * s3s * s4s + k2[2] * c4
        j3 = k3[0] + k3[1] * s4s
        f = self._floors
        return [max(j1, f[0]), max(j2, f[1]), max(j3, f[2]), *self._j_const_floored]

    def inertia_into(self, angle: list[float], out: np.ndarray) -> None:
        """Write J(θ) [kg·m²] into ``out`` (n,)."""
        out[:] = self.inertia_list(angle)

    def friction(self, velocity: np.ndarray) -> np.ndarray:
        """Modelled friction torque D θ̇ + F_c tanh(θ̇/v_c) [N·m] at ``velocity`` [rad/s]."""
        velocity = np.asarray(velocity, dtype=float)
        out = self.viscous * velocity
        if self._has_coulomb:
            out += self.coulomb * np.tanh(velocity / self.coulomb_velocity)
        return out

    def gravity(self, angle: np.ndarray) -> np.ndarray:
        """Modelled gravity (holding) torque g(θ) [N·m], (n,)."""
        return np.array(self.gravity_list(np.asarray(angle, dtype=float).tolist()))

    def gravity_list(self, angle: list[float]) -> list[float]:
        """g(θ) [N·m] as a list, from ``angle`` as a list of floats (the per-tick path)."""
        if self.chain is not None:
            out = self.chain.torques(angle)
            out += [0.0] * (len(angle) - len(out))
        else:
            out = [0.0] * len(angle)
        p = self._gp_list
        if p is not None:
            sg = self._sign_list
            t2, t3, t4 = sg[1] * angle[1], sg[2] * angle[2], sg[3] * angle[3]
            s2, c2, s3, c3 = math.sin(t2), math.cos(t2), math.sin(t3), math.cos(t3)
            s4, c4 = math.sin(t4), math.cos(t4)
            out[1] += sg[1] * (p[0] * s2 + p[1] * s4 * c2 * c3 + p[2] * c4 * s2)
            out[2] += sg[2] * p[3] * s2 * s3 * s4
            out[3] += sg[3] * (p[4] * s2 * c3 * c4 + p[5] * s4 * c2)
        return out

    def gravity_into(self, angle: list[float], out: np.ndarray) -> None:
        """Write g(θ) [N·m] into ``out`` (n,)."""
        out[:] = self.gravity_list(angle)

    # ------------------------------------------------------------------ cached lists

    def __post_init__(self) -> None:
        # Python-float copies for the per-tick math (indexing numpy scalars is slow).
        object.__setattr__(self, "_sign_list", [float(v) for v in self.sign])
        object.__setattr__(self, "_j_lists", (self.j1.tolist(), self.j2.tolist(), self.j3.tolist()))
        floors = [float(self.floor)] * len(self.viscous)
        if self.joint_floor is not None:
            floors = [max(f, float(j)) for f, j in zip(floors, self.joint_floor)]
        object.__setattr__(self, "_floors", floors)
        object.__setattr__(
            self, "_j_const_floored", [max(float(v), f) for v, f in zip(self.j_const, floors[3:])]
        )
        gp = self.gravity_paper
        object.__setattr__(self, "_gp_list", gp.tolist() if np.any(gp != 0.0) else None)
        object.__setattr__(self, "_has_coulomb", bool(np.any(self.coulomb != 0.0)))

    # ------------------------------------------------------------------ loading

    @classmethod
    def from_profile(cls, config: RobotConfig, name: str | None = None) -> NominalModel:
        """Load the plant profile ``name`` (default: [control].profile) of the robot.

        A missing or malformed profile raises a one-line :class:`ConfigError` that names the file.
        """
        path = config.profile_path(name)
        if not path.exists():
            hint = " (run 'retouch-console identify --sim' to make it)" if path.stem == "sim" else ""
            raise ConfigError(f"{path}: plant profile not found{hint}")
        raw = config.load_profile(name)
        return cls.from_tables(config, raw, str(path))

    @classmethod
    def from_tables(cls, config: RobotConfig, raw: dict[str, Any], where: str = "profile") -> NominalModel:
        """Build from a profile's parsed TOML tables (see the module docstring for the layout)."""
        n = config.n_joints
        try:
            info = raw.get("profile", {})
            structure = info.get("structure", "paper")
            name = info.get("name", "unnamed")
            floor = config.control.inertia_floor
            sign = _vector(raw.get("sign", {}).get("angle", [1.0] * n), n, "sign.angle")
            if structure == "paper":
                model = raw["model"]
                coeffs = paper_coefficients(model, config.control.gravity)
                return cls(
                    name=name,
                    structure=structure,
                    sign=sign,
                    j1=coeffs["j1"],
                    j2=coeffs["j2"],
                    j3=coeffs["j3"],
                    j_const=_vector(model["j_const"], n - 3, "model.j_const"),
                    floor=floor,
                    viscous=_vector(model["d"], n, "model.d"),
                    coulomb=np.zeros(n),
                    coulomb_velocity=1.0,
                    gravity_paper=coeffs["gravity_paper"],
                )
            if structure != "extended":
                raise ConfigError(f"{where}: [profile] structure must be 'paper' or 'extended'")
            inertia, friction, gravity = raw["inertia"], raw["friction"], raw["gravity"]
            chain = None
            if "chain" in gravity:
                moments = np.array(gravity["chain"], dtype=float)
                if moments.ndim != 2 or moments.shape[1] != 3 or not np.all(np.isfinite(moments)):
                    raise ConfigError(f"{where}: [gravity] chain must be rows of 3 finite numbers")
                axes, signs = ChainGravity.principal_axes(config, len(moments))
                chain = ChainGravity(axes, signs, moments, config.control.gravity)
            return cls(
                name=name,
                structure=structure,
                sign=sign,
                j1=_vector(inertia["j1"], N_J1, "inertia.j1"),
                j2=_vector(inertia["j2"], N_J2, "inertia.j2"),
                j3=_vector(inertia["j3"], N_J3, "inertia.j3"),
                j_const=_vector(inertia["j_const"], n - 3, "inertia.j_const"),
                floor=floor,
                viscous=_vector(friction["viscous"], n, "friction.viscous"),
                coulomb=_vector(friction.get("coulomb", [0.0] * n), n, "friction.coulomb"),
                coulomb_velocity=float(friction.get("coulomb_velocity", 0.01)),
                gravity_paper=_vector(
                    gravity.get("paper", [0.0] * N_GRAVITY_PAPER), N_GRAVITY_PAPER, "gravity.paper"
                ),
                chain=chain,
                joint_floor=_vector(inertia["floor"], n, "inertia.floor") if "floor" in inertia else None,
            )
        except KeyError as exc:
            raise ConfigError(f"{where}: missing key {exc}") from None
        except ValueError as exc:
            raise ConfigError(f"{where}: {exc}") from None


def _vector(value: Any, length: int, key: str) -> np.ndarray:
    """A finite float vector of ``length`` or a ValueError naming ``key``."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"'{key}' must be {length} numbers") from None
    if arr.shape != (length,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"'{key}' must be {length} finite numbers")
    return arr
