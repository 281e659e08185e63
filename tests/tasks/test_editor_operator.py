"""The scripted editor operator: what it sees, how late, how hard it pushes."""

import numpy as np
import pytest

from retouch_console.backend.tasks.detector import TubePose
from retouch_console.backend.tasks.editor_operator import EditorOperator, OperatorConfig
from retouch_console.errors import ConfigError


class FakeArm:
    """Records the hooks and the wrenches an operator applies."""

    def __init__(self):
        self.hooks, self.forces = [], []

    def add_hook(self, hook):
        self.hooks.append(hook)

    def add_hand_wrench(self, force, torque):
        self.forces.append(np.array(force))

    def hand_velocity(self):
        return np.zeros(3), np.zeros(3)

    def tick(self):
        for hook in self.hooks:
            hook(self)


def held_tube(task, xy, height=0.2):
    return TubePose(np.array([xy[0], xy[1], height]), np.array([0.0, 0.0, 1.0]))


def operator_at(task, xy, reaction=None):
    arm, clock = FakeArm(), [0.0]
    reaction = np.zeros(8) if reaction is None else reaction
    op = EditorOperator(task, arm, lambda: (held_tube(task, xy), reaction), lambda: clock[0])
    return op, arm, clock


def run(op, arm, clock, seconds, dt=0.002):
    for _ in range(int(seconds / dt)):
        arm.tick()
        clock[0] += dt


def test_no_push_before_the_reaction_delay(task):
    op, arm, clock = operator_at(task, task.target_xy() + [0.01, 0.0])
    run(op, arm, clock, op.config.reaction_delay * 0.9)
    assert not arm.forces
    run(op, arm, clock, 0.3)
    assert arm.forces and arm.forces[-1][0] < 0.0  # towards the hole (-x)


def test_push_is_bounded(task):
    op, arm, clock = operator_at(task, task.target_xy() + [0.02, 0.01])
    run(op, arm, clock, 3.0)
    assert max(np.linalg.norm(f) for f in arm.forces) <= op.config.max_force + 1e-9


def test_far_from_the_target_it_does_not_touch(task):
    op, arm, clock = operator_at(task, task.start_xy())
    run(op, arm, clock, 1.0)
    assert not arm.forces


def test_lifts_when_the_bars_show_the_tube_pressing(task):
    op, _, _ = operator_at(task, task.target_xy())
    from retouch_console.backend.tasks.editor_operator import Sight

    high = task.rack_height + 2 * op.config.hold_height
    press = Sight(0.0, np.array([0.004, 0.0]), high, op.config.press_torque * 2)
    assert op.decide(press, 0.002)[2] == pytest.approx(op.config.lift_force)
    calm = Sight(0.0, np.array([0.004, 0.0]), high, 0.0)
    assert op.decide(calm, 0.002)[2] == 0.0
    # Nearing the mouth unaligned: held up; aligned: let down.
    nearing = Sight(0.0, np.array([0.004, 0.0]), task.rack_height + op.config.hold_height / 2, 0.0)
    assert op.decide(nearing, 0.002)[2] == pytest.approx(op.config.lift_force)
    aligned = Sight(0.0, np.array([0.0005, 0.0]), task.rack_height + op.config.hold_height / 2, 0.0)
    assert op.decide(aligned, 0.002)[2] == 0.0


def test_a_superhuman_reaction_is_refused():
    from retouch_console.backend.tasks.task_config import TASK_FILE
    from retouch_console.robot.config import read_toml

    raw = read_toml(TASK_FILE)
    raw["editor_operator"]["reaction_delay"] = 0.05
    with pytest.raises(ConfigError, match="reaction_delay"):
        OperatorConfig.load(raw)
