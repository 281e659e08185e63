"""Controller parameters, read from the robot's configuration and a plant profile."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from retouch_console.backend.control.nominal import NominalModel
from retouch_console.errors import ConfigError
from retouch_console.robot.config import RobotConfig


@dataclass(frozen=True)
class ControlParams:
    """Everything a controller needs. Arrays are per joint, shape (n,).

    period T [s]; kp [1/s²], kd [1/s]: position PD gains; kf [-]: force P gain; cutoff [rad/s]:
    cutoff of the DOB and RFOB (the paper's f_C); velocity_cutoff [rad/s]: cutoff of the
    pseudo-differentiator ([control].velocity_cutoff; the paper shares f_C, which leaves the
    position loop of joints with f_C = 10–15 rad/s unstable in ReTouch: see docs/control.md);
    torque_limit [N·m]: clamp of every torque reference; alpha: default ReTouch ratio; model: the
    nominal model.
    """

    period: float
    kp: np.ndarray
    kd: np.ndarray
    kf: np.ndarray
    cutoff: np.ndarray
    velocity_cutoff: np.ndarray
    torque_limit: np.ndarray
    alpha: float
    model: NominalModel

    @property
    def n_joints(self) -> int:
        return len(self.cutoff)

    @classmethod
    def from_config(
        cls,
        config: RobotConfig,
        profile: str | NominalModel | None = None,
        *,
        period: float | None = None,
    ) -> ControlParams:
        """Gains from [control], torque limits from the joints, the model from ``profile``.

        profile: a profile name, an already built :class:`NominalModel`, or None for
        [control].profile. period: override of [control].period [s] (tests, faster sims).
        """
        n = config.n_joints
        c = config.control
        model = profile if isinstance(profile, NominalModel) else NominalModel.from_profile(config, profile)
        params = cls(
            period=float(c.period if period is None else period),
            kp=np.full(n, c.kp),
            kd=np.full(n, c.kd),
            kf=np.full(n, c.kf),
            cutoff=np.asarray(c.cutoff, dtype=float).copy(),
            velocity_cutoff=c.velocity_cutoff.copy(),
            torque_limit=np.asarray(config.torque_limit, dtype=float).copy(),
            alpha=float(c.alpha),
            model=model,
        )
        params.check()
        return params

    def with_period(self, period: float) -> ControlParams:
        """The same parameters at another control period [s]."""
        out = replace(self, period=float(period))
        out.check()
        return out

    def check(self) -> None:
        """Refuse parameters no controller can run with (one-line ConfigError)."""
        if not (self.period > 0 and np.isfinite(self.period)):
            raise ConfigError(f"control period must be a positive number of seconds, not {self.period}")
        for key in ("kp", "kd", "kf", "cutoff", "velocity_cutoff", "torque_limit"):
            value = getattr(self, key)
            if value.shape != (self.n_joints,) or not np.all(np.isfinite(value)):
                raise ConfigError(f"control parameter '{key}' must be {self.n_joints} finite numbers")
        if np.any(self.cutoff <= 0) or np.any(self.velocity_cutoff <= 0) or np.any(self.torque_limit <= 0):
            raise ConfigError("control cutoffs and torque limits must be positive")
        if self.model.n_joints != self.n_joints:
            raise ConfigError(
                f"nominal model '{self.model.name}' has {self.model.n_joints} joints, not {self.n_joints}"
            )
