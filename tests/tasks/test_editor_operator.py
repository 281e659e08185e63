"""The scripted editor operator: what it sees, how late, how hard it pushes."""

import numpy as np
import pytest

from retouch_console.backend.tasks.detector import TubePose
from retouch_console.backend.tasks.editor_operator import EditorOperator, OperatorConfig
from retouch_console.errors import ConfigError


class FakeArm:
    """Records the hooks and the wrenches an operator applies."""

    def __init__(self, velocity=(0.0, 0.0, 0.0)):
        self.hooks, self.forces, self.torques = [], [], []
        self.velocity = np.array(velocity, dtype=float)

    def add_hook(self, hook):
        self.hooks.append(hook)

    def add_hand_wrench(self, force, torque):
        self.forces.append(np.array(force))
        self.torques.append(np.array(torque))

    def hand_velocity(self):
        return self.velocity.copy(), np.zeros(3)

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


def leaning_sight(task, lean_deg, bottom, miss=(0.0, 0.0)):
    """A sight of a tube whose upper end leans towards +x by ``lean_deg``."""
    from retouch_console.backend.tasks.editor_operator import Sight

    a = np.radians(lean_deg)
    up = np.array([np.sin(a), 0.0, np.cos(a)])
    return Sight(0.0, np.array(miss, dtype=float), bottom, 0.0, np.cross(up, [0.0, 0.0, 1.0]))


def test_turns_a_leaning_tube_upright_and_holds_the_turn_in_the_hole(task):
    op, _, _ = operator_at(task, task.target_xy())
    clear = task.rack_height + 2 * op.config.hold_height
    first = op.upright(leaning_sight(task, 4.0, clear), 0.002)
    # The upper end leans to +x: turning about -y brings it back (right-hand rule).
    assert first[1] < 0.0 and abs(first[0]) < 1e-12 and first[2] == 0.0
    for _ in range(200):  # the lean persists: the turn grows (below its bound)
        later = op.upright(leaning_sight(task, 4.0, clear), 0.002)
    assert abs(later[1]) > abs(first[1])
    # Near the mouth and in the hole the turn is held as it was, not adjusted any more.
    inside = task.rack_height / 2
    held = op.upright(leaning_sight(task, 0.0, inside), 0.002)
    proportional = op.config.upright_gain * leaning_sight(task, 4.0, clear).lean[1]
    assert held[1] == pytest.approx(later[1] - proportional)
    assert op.upright(leaning_sight(task, 4.0, inside), 0.002) == pytest.approx(held)
    # Seated: let go.
    assert not op.upright(leaning_sight(task, 2.0, 0.0), 0.002).any()


def test_the_turn_is_bounded(task):
    op, _, _ = operator_at(task, task.target_xy())
    clear = task.rack_height + 2 * op.config.hold_height
    for _ in range(20000):
        torque = op.upright(leaning_sight(task, 30.0, clear), 0.002)
    assert np.linalg.norm(torque) == pytest.approx(op.config.max_torque)


def test_presses_a_tube_in_the_hole_home_without_pushing_sideways(task):
    op, _, _ = operator_at(task, task.target_xy())
    in_hole = leaning_sight(task, 0.0, task.rack_height / 2, miss=(0.003, 0.0))
    assert op.decide(in_hole, 0.002) == pytest.approx([0.0, 0.0, -op.config.seat_force])
    seated = leaning_sight(task, 0.0, task.seat_height / 2, miss=(0.003, 0.0))
    assert not op.decide(seated, 0.002).any()


def test_the_holding_hand_resists_sideways_swing_only_and_within_its_bound(task):
    arm = FakeArm(velocity=(0.05, 0.0, -0.2))
    op = EditorOperator(task, arm, lambda: (held_tube(task, task.target_xy()), np.zeros(8)), lambda: 0.0)
    near = leaning_sight(task, 0.0, task.rack_height + 0.05, miss=(0.01, 0.0))
    resist = op.steadying(arm, near)
    assert resist == pytest.approx([-op.config.hand_damping * 0.05, 0.0, 0.0])
    arm.velocity = np.array([5.0, 5.0, 0.0])
    assert np.linalg.norm(op.steadying(arm, near)) == pytest.approx(op.config.hand_max_force)
    far = leaning_sight(task, 0.0, task.rack_height + 0.05, miss=(0.5, 0.0))
    assert not op.steadying(arm, far).any()
