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
(:func:`retouch_console.backend.identify.identification.paper_gravity_mapping`).

One definition of J(θ), g(θ) and the friction: the :func:`~.jit.kernel` s below, which the tick
(:mod:`.tick`), the public methods of :class:`NominalModel` and identification's regressors run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from retouch_console.backend.control.jit import kernel, pick, uncompiled
from retouch_console.errors import ConfigError
from retouch_console.robot.config import RobotConfig

# Number of coefficients of each formula (see inertia_terms and the paper's gravity below).
N_J1, N_J2, N_J3, N_GRAVITY_PAPER = 6, 3, 2, 6
N_INERTIA_TERMS = N_J1 + N_J2 + N_J3

# Columns of a chain table (k, 5): the joint's principal axis (0 x, 1 y, 2 z), its sign, and the
# first mass moment w (x, y, z) [kg·m] its frame carries.
CHAIN_AXIS, CHAIN_SIGN, CHAIN_MOMENT = 0, 1, 2
# Columns of the chain's frames (k, 5): cos θ_i, sign·sin θ_i, and the row e_zᵀ R_i (x, y, z).
FRAME_COS, FRAME_SIN, FRAME_ROW = 0, 1, 2


class ModelLayout(NamedTuple):
    """Offsets into the model vector of n joints (:func:`model_layout`, :meth:`NominalModel.vector`).

    sign (n), j1 (6), j2 (3), j3 (2), floor (n), j_const (n − 3, already floored), paper (6),
    viscous (n), coulomb (n); then one value each: has_paper, has_q (J1's Q term is used),
    has_coulomb (flags, 0 or 1), coulomb_velocity [rad/s], chain_gravity [m/s²]; size: the length.
    """

    sign: int
    j1: int
    j2: int
    j3: int
    floor: int
    j_const: int
    paper: int
    viscous: int
    coulomb: int
    has_paper: int
    has_q: int
    has_coulomb: int
    coulomb_velocity: int
    chain_gravity: int
    size: int


@kernel(inline=True)
def model_layout(n):
    """The :class:`ModelLayout` of n joints (the kernels compute it, packing reads it)."""
    sign = 0
    j1 = sign + n
    j2 = j1 + N_J1
    j3 = j2 + N_J2
    floor = j3 + N_J3
    j_const = floor + n
    paper = j_const + n - 3
    viscous = paper + N_GRAVITY_PAPER
    coulomb = viscous + n
    flags = coulomb + n
    return ModelLayout(
        sign,
        j1,
        j2,
        j3,
        floor,
        j_const,
        paper,
        viscous,
        coulomb,
        flags,
        flags + 1,
        flags + 2,
        flags + 3,
        flags + 4,
        flags + 5,
    )


# ---------------------------------------------------------------------- the model's kernels


@kernel
def inertia_terms(t2, t3, t4, with_q):
    """The terms of the paper's J1 (6), J2 (3) and J3 (2) at θ2..θ4 [rad] (paper's convention).

    J1: 1, s2², Q, s2²s3²s4² − 2s2²s4² + s4², s2² cos θ4, s2 c2 s4 c3 with
    Q = cos(−2θ2+θ3+2θ4) − cos(2θ2−θ3+2θ4) + cos(2θ2+θ3−2θ4) − cos(2θ2+θ3+2θ4) (0 unless with_q);
    J2: 1, s3²s4², cos θ4; J3: 1, s4².
    """
    s2, c2, s3, c3 = math.sin(t2), math.cos(t2), math.sin(t3), math.cos(t3)
    s4, c4 = math.sin(t4), math.cos(t4)
    q = 0.0
    if with_q:
        q = (
            math.cos(-2 * t2 + t3 + 2 * t4)
            - math.cos(2 * t2 - t3 + 2 * t4)
            + math.cos(2 * t2 + t3 - 2 * t4)
            - math.cos(2 * t2 + t3 + 2 * t4)
        )
    s2s, s3s, s4s = s2 * s2, s3 * s3, s4 * s4
    return (
        1.0, s2s, q, s2s * s3s * s4s - 2 * s2s * s4s + s4s, s2s * c4, s2 * c2 * s4 * c3,
        1.0, s3s * s4s, c4,
        1.0, s4s,
    )  # fmt: skip


@kernel
def inertia_into(angle, model, out):
    """J_n(θ) [kg·m²] (n,) of one unit into ``out``, each floored; angle [rad] (n,)."""
    at = model_layout(angle.shape[0])
    sg = at.sign
    terms = inertia_terms(
        model[sg + 1] * angle[1], model[sg + 2] * angle[2], model[sg + 3] * angle[3], model[at.has_q] != 0.0
    )
    a, b, c = at.j1, at.j2, at.j3  # coefficients · terms, written out (a loop over a tuple is slower)
    j1 = (
        model[a] * terms[0]
        + model[a + 1] * terms[1]
        + model[a + 2] * terms[2]
        + model[a + 3] * terms[3]
        + model[a + 4] * terms[4]
        + model[a + 5] * terms[5]
    )
    j2 = model[b] * terms[6] + model[b + 1] * terms[7] + model[b + 2] * terms[8]
    j3 = model[c] * terms[9] + model[c + 1] * terms[10]
    out[0] = max(j1, model[at.floor])
    out[1] = max(j2, model[at.floor + 1])
    out[2] = max(j3, model[at.floor + 2])
    for j in range(3, angle.shape[0]):
        out[j] = model[at.j_const + j - 3]


@kernel
def chain_frames(angle, chain, frames):
    """The chain's cos, sign·sin and rows e_zᵀ R_i at ``angle`` [rad] into ``frames`` (k, 5)."""
    rx, ry, rz = 0.0, 0.0, 1.0  # e_zᵀ R_0 (the base frame is the world frame)
    for i in range(chain.shape[0]):
        c, sn = math.cos(angle[i]), chain[i, CHAIN_SIGN] * math.sin(angle[i])
        axis = int(chain[i, CHAIN_AXIS])
        # the row turns by −angle: r Rot = Rotᵀ r
        if axis == 0:
            ry, rz = c * ry + sn * rz, -sn * ry + c * rz
        elif axis == 1:
            rx, rz = c * rx - sn * rz, sn * rx + c * rz
        else:
            rx, ry = c * rx + sn * ry, -sn * rx + c * ry
        frames[i, FRAME_COS], frames[i, FRAME_SIN] = c, sn
        frames[i, FRAME_ROW], frames[i, FRAME_ROW + 1], frames[i, FRAME_ROW + 2] = rx, ry, rz


@kernel
def chain_torques_into(frames, chain, gravity, out):
    """The chain's holding torques ``g s_i (e_zᵀ R_i)·(a_i × W_i)`` [N·m] into ``out[:k]``, from
    :func:`chain_frames`' ``frames``; W_i = w_i + Rot_{i+1} W_{i+1}, backward (see ChainGravity)."""
    k = chain.shape[0]
    wx = wy = wz = 0.0
    for i in range(k - 1, -1, -1):
        if i < k - 1:
            axis = int(chain[i + 1, CHAIN_AXIS])
            c, sn = frames[i + 1, FRAME_COS], frames[i + 1, FRAME_SIN]  # W turns by +angle
            if axis == 0:
                wy, wz = c * wy - sn * wz, sn * wy + c * wz
            elif axis == 1:
                wx, wz = c * wx + sn * wz, -sn * wx + c * wz
            else:
                wx, wy = c * wx - sn * wy, sn * wx + c * wy
        wx += chain[i, CHAIN_MOMENT]
        wy += chain[i, CHAIN_MOMENT + 1]
        wz += chain[i, CHAIN_MOMENT + 2]
        rx, ry, rz = frames[i, FRAME_ROW], frames[i, FRAME_ROW + 1], frames[i, FRAME_ROW + 2]
        axis = int(chain[i, CHAIN_AXIS])
        # row · (s e_a × W): e_x×W = (0, −Wz, Wy), e_y×W = (Wz, 0, −Wx), e_z×W = (−Wy, Wx, 0)
        if axis == 0:
            dot = -ry * wz + rz * wy
        elif axis == 1:
            dot = rx * wz - rz * wx
        else:
            dot = -rx * wy + ry * wx
        out[i] = gravity * chain[i, CHAIN_SIGN] * dot


@kernel
def gravity_into(angle, model, chain, frames, out):
    """g(θ) [N·m] (n,) of one unit into ``out``: the chain's (our convention) plus the paper's
    g2..g4 (paper's convention, mapped by the signs). frames: scratch (k, 5) of the chain."""
    at = model_layout(angle.shape[0])
    for j in range(angle.shape[0]):
        out[j] = 0.0
    if chain.shape[0] > 0:
        chain_frames(angle, chain, frames)
        chain_torques_into(frames, chain, model[at.chain_gravity], out)
    if model[at.has_paper] != 0.0:
        p, sg = at.paper, at.sign
        sg1, sg2, sg3 = model[sg + 1], model[sg + 2], model[sg + 3]
        t2, t3, t4 = sg1 * angle[1], sg2 * angle[2], sg3 * angle[3]
        s2, c2, s3, c3 = math.sin(t2), math.cos(t2), math.sin(t3), math.cos(t3)
        s4, c4 = math.sin(t4), math.cos(t4)
        out[1] += sg1 * (model[p] * s2 + model[p + 1] * s4 * c2 * c3 + model[p + 2] * c4 * s2)
        out[2] += sg2 * model[p + 3] * s2 * s3 * s4
        out[3] += sg3 * (model[p + 4] * s2 * c3 * c4 + model[p + 5] * s4 * c2)


@kernel(inline=True)
def friction_of(velocity, model, at, joint):
    """The modelled friction ``D θ̇ + F_c tanh(θ̇ / v_c)`` [N·m] of ``joint`` at ``velocity``
    [rad/s]; at: the :class:`ModelLayout`."""
    out = model[at.viscous + joint] * velocity
    if model[at.has_coulomb] != 0.0:
        out += model[at.coulomb + joint] * math.tanh(velocity / model[at.coulomb_velocity])
    return out


@kernel
def friction_into(velocity, model, out):
    """Friction [N·m] of every row of ``velocity`` (N, n) [rad/s] into ``out`` (N, n)."""
    at = model_layout(velocity.shape[1])
    for r in range(velocity.shape[0]):
        for j in range(velocity.shape[1]):
            out[r, j] = friction_of(velocity[r, j], model, at, j)


@kernel
def inertia_features_into(angle, out):
    """The terms of J1..J3 (:func:`inertia_terms`) of every row of ``angle`` (N, n) into ``out``
    (N, 11): the regressor of the inertia (identification; our convention = the paper's here)."""
    for r in range(angle.shape[0]):
        terms = inertia_terms(angle[r, 1], angle[r, 2], angle[r, 3], True)
        for c in range(N_INERTIA_TERMS):
            out[r, c] = terms[c]


@kernel
def chain_regressor_into(angle, chain, gravity, out):
    """The chain's holding torques for a unit mass moment on each frame (N, k, 3k) into ``out``:
    column 3j + c is the torque vector when w_j = e_c (the chain is linear in its moments)."""
    k = chain.shape[0]
    frames = np.empty((k, 5))
    unit = chain.copy()
    column = np.empty(k)
    for r in range(angle.shape[0]):
        chain_frames(angle[r], chain, frames)
        for j in range(k):
            for c in range(3):
                unit[:, CHAIN_MOMENT:] = 0.0
                unit[j, CHAIN_MOMENT + c] = 1.0
                chain_torques_into(frames, unit, gravity, column)
                out[r, :, 3 * j + c] = column


# ---------------------------------------------------------------------- the model


@dataclass(frozen=True)
class ChainGravity:
    """Rigid-body gravity of a serial chain with principal joint axes, linear in its parameters.

    The potential is ``U = g Σ_j e_zᵀ R_j(θ) w_j`` (plus a constant), where R_j is the rotation of
    the frame after joint j and w_j [kg·m] the first mass moment carried by that frame (its links'
    m·c plus the joint offset to the next joint times all mass beyond). The holding torque is
    ``τ_i = ∂U/∂θ_i = g (e_zᵀ R_i)·(a_i × W_i)`` with ``W_i = w_i + Rot_{i+1} W_{i+1}`` (backward:
    :func:`chain_torques_into`). The paper's g2..g4 are this formula for lumped point masses on
    links 2 and 4.

    axes: (k,) index of each joint's principal axis (0 x, 1 y, 2 z); axis_sign: (k,) ±1;
    moments: (k, 3) w_j [kg·m]; gravity [m/s²].
    """

    axes: tuple[int, ...]
    axis_sign: tuple[float, ...]
    moments: np.ndarray
    gravity: float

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

    def __post_init__(self) -> None:
        moments = np.asarray(self.moments, dtype=float).reshape(len(self.axes), 3)
        rows = [(float(a), float(s), *w) for a, s, w in zip(self.axes, self.axis_sign, moments.tolist())]
        table = np.ascontiguousarray(np.array(rows, dtype=float).reshape(-1, 5))
        table.flags.writeable = False
        object.__setattr__(self, "table", table)

    def torques(self, angle: np.ndarray) -> np.ndarray:
        """Holding torques [N·m] (k,) of the chain's joints at ``angle`` [rad] (k,)."""
        chain = self.table  # (k, 5) rows of axis, sign, w (x, y, z): what the kernels read
        frames, out = np.empty((len(chain), 5)), np.empty(len(chain))
        pick(chain_frames)(np.ascontiguousarray(angle, dtype=float), chain, frames)
        pick(chain_torques_into)(frames, chain, float(self.gravity), out)
        return out


def chain_regressor(axes, signs, angle: np.ndarray, gravity: float) -> np.ndarray:
    """Gravity torques of each joint for a unit mass moment on each frame, (N, k, 3k) [N·m per
    kg·m]: column 3j + c is the torque vector when w_j = e_c (see :class:`ChainGravity`)."""
    chain = ChainGravity(tuple(axes), tuple(signs), np.zeros((len(axes), 3)), gravity).table
    angle = np.ascontiguousarray(angle, dtype=float)
    out = np.empty((len(angle), len(axes), 3 * len(axes)))
    pick(chain_regressor_into)(angle, chain, float(gravity), out)
    return out


def inertia_features(angle: np.ndarray) -> list[np.ndarray]:
    """Per joint, the terms of J_i(θ) (N, k_i): J1 6 terms, J2 3, J3 2, J4.. 1 each."""
    angle = np.ascontiguousarray(angle, dtype=float)
    terms = np.empty((len(angle), N_INERTIA_TERMS))
    pick(inertia_features_into)(angle, terms)
    ones = np.ones((len(angle), 1))
    cut = np.cumsum([0, N_J1, N_J2, N_J3])
    return [terms[:, cut[i] : cut[i + 1]] for i in range(3)] + [ones] * (angle.shape[1] - 3)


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
    coefficients [kg·m²] of the terms of J1..J3 (:func:`inertia_terms`); j_const (n−3,): J4..Jn
    [kg·m²]; floor [kg·m²]: lower bound of every J_i ([control].inertia_floor); joint_floor (n,)
    [kg·m²]: optional per-joint lower bounds from the profile (identification sets them from the
    inertia seen over the excitation). viscous [N·m·s/rad], coulomb [N·m], coulomb_velocity
    [rad/s]: friction ``D θ̇ + F_c tanh(θ̇ / v_c)``. gravity_paper (6,) [N·m]: g2 = p0 s2 + p1
    s4c2c3 + p2 cos4 s2, g3 = p3 s2s3s4, g4 = p4 s2c3cos4 + p5 s4c2 (paper's convention). chain:
    optional :class:`ChainGravity` (our convention), added to the paper's terms.

    The kernels read the model as :attr:`vector` (laid out by :func:`model_layout`) and
    :attr:`chain_table` (:attr:`ChainGravity.table`), both made once here.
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

    def __post_init__(self) -> None:
        n = len(self.viscous)
        at = uncompiled(model_layout)(n)
        floors = np.full(n, float(self.floor))
        if self.joint_floor is not None:
            floors = np.maximum(floors, np.asarray(self.joint_floor, dtype=float))
        vec = np.zeros(at.size)
        vec[at.sign : at.sign + n] = self.sign
        vec[at.j1 : at.j1 + N_J1] = self.j1
        vec[at.j2 : at.j2 + N_J2] = self.j2
        vec[at.j3 : at.j3 + N_J3] = self.j3
        vec[at.floor : at.floor + n] = floors
        vec[at.j_const : at.j_const + n - 3] = np.maximum(np.asarray(self.j_const, dtype=float), floors[3:])
        vec[at.paper : at.paper + N_GRAVITY_PAPER] = self.gravity_paper
        vec[at.viscous : at.viscous + n] = self.viscous
        vec[at.coulomb : at.coulomb + n] = self.coulomb
        vec[at.has_paper] = bool(np.any(np.asarray(self.gravity_paper) != 0.0))
        vec[at.has_q] = float(self.j1[2]) != 0.0
        vec[at.has_coulomb] = bool(np.any(np.asarray(self.coulomb) != 0.0))
        vec[at.coulomb_velocity] = self.coulomb_velocity
        chain = np.zeros((0, 5))
        if self.chain is not None:
            vec[at.chain_gravity] = self.chain.gravity
            chain = self.chain.table
        vec.flags.writeable = False
        chain.flags.writeable = False
        object.__setattr__(self, "vector", vec)
        object.__setattr__(self, "chain_table", chain)

    @property
    def n_joints(self) -> int:
        return len(self.viscous)

    @property
    def has_coulomb(self) -> bool:
        """True when any joint has Coulomb friction (else friction is D θ̇ alone)."""
        return bool(np.any(np.asarray(self.coulomb) != 0.0))

    # ------------------------------------------------------------------ evaluation (the kernels)

    def _angle(self, angle: np.ndarray) -> np.ndarray:
        q = np.ascontiguousarray(angle, dtype=float)
        if q.shape != (self.n_joints,):
            raise ValueError(f"a pose of {self.n_joints} angles is needed, not shape {q.shape}")
        return q

    def inertia(self, angle: np.ndarray) -> np.ndarray:
        """Nominal inertia J_i(θ) [kg·m²], (n,), floored at ``floor`` (and ``joint_floor``)."""
        out = np.empty(self.n_joints)
        pick(inertia_into)(self._angle(angle), self.vector, out)
        return out

    def friction(self, velocity: np.ndarray) -> np.ndarray:
        """Modelled friction torque D θ̇ + F_c tanh(θ̇/v_c) [N·m] at ``velocity`` [rad/s] (…, n)."""
        velocity = np.asarray(velocity, dtype=float)
        flat = np.ascontiguousarray(velocity.reshape(-1, self.n_joints))
        out = np.empty_like(flat)
        pick(friction_into)(flat, self.vector, out)
        return out.reshape(velocity.shape)

    def gravity(self, angle: np.ndarray) -> np.ndarray:
        """Modelled gravity (holding) torque g(θ) [N·m], (n,)."""
        out = np.empty(self.n_joints)
        frames = np.empty((len(self.chain_table), 5))
        pick(gravity_into)(self._angle(angle), self.vector, self.chain_table, frames, out)
        return out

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
