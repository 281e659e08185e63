"""The observers of a controller's driven units: their state, and the one tick that steps it.

One :class:`ObserverBank` holds the state of every driven unit of a controller as
(STATE_BLOCKS, m, n) (:mod:`.tick`) and runs :func:`.tick.tick` on it: compiled when
:func:`.jit.enabled` at construction, else the kernel's uncompiled twin (the reference path).
:attr:`angle`, :attr:`velocity`, :attr:`reaction`, … are views (m, n) of the state, valid until
the next tick; what a tick hands out (``out``) is a new array every tick.
"""

from __future__ import annotations

import numpy as np

from retouch_console.backend.control import tick as kernels
from retouch_console.backend.control.jit import enabled, uncompiled
from retouch_console.backend.control.params import ControlParams


class ObserverBank:
    """Observer state of ``count`` driven units with the packed constants; ``extra_rows`` input
    rows after the driven units' angles (:mod:`.tick`), and the law ``kind`` (tick.BILATERAL …)."""

    def __init__(self, params: ControlParams, count: int, extra_rows: int, kind: int) -> None:
        #: True when the compiled kernels run (decided here, once: see :func:`.jit.enabled`)
        self.compiled = enabled()
        if self.compiled:
            kernels.warm_up()
            self._tick, self._reset = kernels.tick, kernels.reset_state
        else:
            self._tick, self._reset = uncompiled(kernels.tick), uncompiled(kernels.reset_state)
        self.kind, self.count, self.n = kind, count, params.n_joints
        self.const = kernels.pack_const(params)
        self.model, self.chain = params.model.vector, params.model.chain_table
        self.state = np.zeros((kernels.STATE_BLOCKS, count, self.n))
        self.state[kernels.INERTIA] = 1.0
        #: the tick's inputs, filled by the controller: the driven angles, then the extra rows
        self.inputs = np.zeros((count + extra_rows, self.n))
        #: the rows of a tick's ``out`` by name
        self.rows = kernels.output_rows(count)
        self.ready = False

    @property
    def angle(self) -> np.ndarray:
        return self.state[kernels.ANGLE]

    @property
    def velocity(self) -> np.ndarray:
        return self.state[kernels.VELOCITY]

    @property
    def reaction(self) -> np.ndarray:
        return self.state[kernels.REACTION]

    @property
    def disturbance(self) -> np.ndarray:
        return self.state[kernels.DISTURBANCE]

    @property
    def inertia(self) -> np.ndarray:
        return self.state[kernels.INERTIA]

    @property
    def gravity(self) -> np.ndarray:
        return self.state[kernels.GRAVITY]

    def reset(self, angle: np.ndarray, velocity: np.ndarray | None = None) -> None:
        """Start at ``angle`` (count, n) [rad] with ``velocity`` [rad/s] (or at rest)."""
        angle = np.ascontiguousarray(angle, dtype=float).reshape(self.count, self.n)
        velocity = np.zeros_like(angle) if velocity is None else np.ascontiguousarray(velocity, dtype=float)
        self._reset(
            angle, velocity.reshape(self.count, self.n), self.state, self.const, self.model, self.chain
        )
        self.ready = True

    def record_applied(self, torque: np.ndarray) -> None:
        """The torque (count, n) [N·m] applied over the coming period (the DOB's next input)."""
        self.state[kernels.APPLIED] = torque

    def tick(self, alpha: float, out: np.ndarray) -> int:
        """One tick on :attr:`inputs` into ``out`` (rows.count, n): tick.OK, BAD_INPUT or BAD_TORQUE."""
        return self._tick(self.kind, alpha, self.inputs, self.state, self.const, self.model, self.chain, out)
