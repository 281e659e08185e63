"""The nominal model: the paper's formulas, profile loading, floors and errors."""

import math

import numpy as np
import pytest

from retouch_console.backend.control import NominalModel
from retouch_console.errors import ConfigError


def paper_inertia(q, p):
    """The paper's J1..J3 written out as printed (spec "Nominal inertia and gravity")."""
    m2, m3, m4, c2, c3, c4, l2 = p["m2"], p["m3"], p["m4"], p["c2"], p["c3"], p["c4"], p["l24"]
    ix2, ix3, iy2 = p["ix2"], p["ix3"], p["iy2"]
    t2, t3, t4 = q[1], q[2], q[3]
    s2, s3, s4, co2, co3, co4 = (
        math.sin(t2),
        math.sin(t3),
        math.sin(t4),
        math.cos(t2),
        math.cos(t3),
        math.cos(t4),
    )
    j1 = (
        c2**2 * m2 * s2**2
        + c3**2 * m3 * s2**2
        + 2 * c3 * l2 * m3 * s2**2
        - c4**2
        * m4
        / 8
        * (
            math.cos(-2 * t2 + t3 + 2 * t4)
            - math.cos(2 * t2 - t3 + 2 * t4)
            + math.cos(2 * t2 + t3 - 2 * t4)
            - math.cos(2 * t2 + t3 + 2 * t4)
        )
        + c4**2 * m4 * s2**2 * s3**2 * s4**2
        - 2 * c4**2 * m4 * s2**2 * s4**2
        + c4**2 * m4 * s2**2
        + c4**2 * m4 * s4**2
        - 2 * c4 * l2 * m4 * s2**2 * co4
        + 2 * c4 * l2 * m4 * s2 * s4 * co2 * co3
        + ix2 * s2**2
        + ix3 * s2**2
        - iy2 * s2**2
        + iy2
        + l2**2 * m3 * s2**2
        + l2**2 * m4 * s2**2
    )
    j2 = (
        c2**2 * m2
        + c3**2 * m3
        + 2 * c3 * l2 * m3
        - c4**2 * m4 * s3**2 * s4**2
        + c4**2 * m4
        - 2 * c4 * l2 * m4 * co4
        + ix2
        + ix3
        + l2**2 * m3
        + l2**2 * m4
    )
    j3 = c4**2 * m4 * s4**2
    return j1, j2, j3


def paper_gravity(q, p, g=9.81):
    m2, m3, m4, c2, c3, c4, l2 = p["m2"], p["m3"], p["m4"], p["c2"], p["c3"], p["c4"], p["l24"]
    s2, s3, s4, co2, co3, co4 = (
        math.sin(q[1]),
        math.sin(q[2]),
        math.sin(q[3]),
        math.cos(q[1]),
        math.cos(q[2]),
        math.cos(q[3]),
    )
    g2 = g * (c2 * m2 * s2 + m3 * (c3 + l2) * s2 + m4 * (c4 * s4 * co2 * co3 + (-c4 * co4 + l2) * s2))
    g3 = -c4 * g * m4 * s2 * s3 * s4
    g4 = c4 * g * m4 * (s2 * co3 * co4 - s4 * co2)
    return g2, g3, g4


def test_paper_profile_reproduces_the_paper_formulas(config):
    model = NominalModel.from_profile(config, "paper")
    p = config.load_profile("paper")["model"]
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = rng.uniform(config.lower, config.upper)
        j = model.inertia(q)
        expected = np.maximum(paper_inertia(q, p), config.control.inertia_floor)
        np.testing.assert_allclose(j[:3], expected, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(j[3:], p["j_const"])
        gravity = model.gravity(q)
        np.testing.assert_allclose(gravity[1:4], paper_gravity(q, p), rtol=1e-12, atol=1e-12)
        assert np.all(gravity[[0, 4, 5, 6, 7]] == 0.0)


def test_inertia_is_floored_where_j3_vanishes(config):
    model = NominalModel.from_profile(config, "paper")
    j = model.inertia(np.zeros(config.n_joints))
    assert j[2] == config.control.inertia_floor
    assert np.all(j > 0)


def test_friction_is_viscous_in_the_paper_profile(config):
    model = NominalModel.from_profile(config, "paper")
    v = np.linspace(-1, 1, config.n_joints)
    np.testing.assert_allclose(model.friction(v), np.array(config.load_profile("paper")["model"]["d"]) * v)


def test_missing_profile_is_a_one_line_config_error(config):
    with pytest.raises(ConfigError, match="no_such_profile.toml: plant profile not found"):
        NominalModel.from_profile(config, "no_such_profile")


def test_malformed_profile_names_the_key(config):
    raw = {"profile": {"structure": "extended"}, "inertia": {"j1": [1, 2]}, "friction": {}, "gravity": {}}
    with pytest.raises(ConfigError, match="inertia.j1"):
        NominalModel.from_tables(config, raw)
    with pytest.raises(ConfigError, match="structure"):
        NominalModel.from_tables(config, {"profile": {"structure": "neural"}})
