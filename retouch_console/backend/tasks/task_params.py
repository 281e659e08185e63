"""The description's own nominal model: the paper's inertia and friction with the rigid-body
gravity of robot.toml's inertials (:class:`ChainGravity` with first mass moments computed from
the links) — the model an identification of this plant converges to, and a cross-check of the
identified ``profiles/sim.toml`` (docs/control.md). Task runs use the configured profile.
"""

from __future__ import annotations

import numpy as np

from retouch_console.backend.control import NominalModel
from retouch_console.backend.control.nominal import paper_inertia_tables
from retouch_console.robot.config import RobotConfig


def chain_moments(config: RobotConfig) -> np.ndarray:
    """First mass moments w_j [kg·m] (7, 3) of the frames after the arm's joints 1..7.

    w_j = Σ m·c of the links fixed in frame j (the gripper's fingers at their zero angle) plus the
    next joint's origin times all mass beyond it.
    """
    links = {link.name: link for link in config.links}
    arm = config.joints[:-1]  # the gripper finger is not part of the serial chain

    def subtree(name: str) -> tuple[float, np.ndarray]:
        """Mass [kg] and first moment [kg·m] of a link and everything hanging off it, in its frame."""
        link = links[name]
        mass, moment = link.mass, link.mass * np.asarray(link.com)
        for joint in config.all_joints:
            if joint.parent == name:
                m, w = subtree(joint.child)
                mass += m
                moment = moment + w + m * np.asarray(joint.origin)
        return mass, moment

    rows = []
    for i, joint in enumerate(arm):
        link = links[joint.child]
        if i + 1 < len(arm):
            nxt = arm[i + 1]
            beyond, _ = subtree(nxt.child)
            rows.append(link.mass * np.asarray(link.com) + beyond * np.asarray(nxt.origin))
        else:
            rows.append(subtree(joint.child)[1])
    return np.array(rows)


def description_model(config: RobotConfig) -> NominalModel:
    """Paper inertia and friction, gravity of the description's rigid chain (see module doc)."""
    tables = paper_inertia_tables(config, "description", {"chain": chain_moments(config).tolist()})
    return NominalModel.from_tables(config, tables, "description")
