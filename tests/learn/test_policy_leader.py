"""The policy as the leader unit: numpy inference, interpolation, late predictions, faults, and
the engine's safe stop (no torch: the policies here are written by ``synthetic_policy``)."""

import threading
import types

import numpy as np
import pytest

from retouch_console.backend.learn.policy_folder import load_runner
from retouch_console.backend.learn.policy_leader import LeadingPolicy, PolicyLeader, open_policy
from retouch_console.backend.runtime import commands as c
from retouch_console.backend.runtime.commands import Mode
from retouch_console.backend.runtime.headless import make_engine
from retouch_console.errors import RefusedError
from retouch_console.robot import load_robot
from retouch_console.tools.synthetic import synthetic_policy


@pytest.fixture(scope="module")
def config():
    return load_robot()


class FixedRunner:
    """A network that answers every step with ``answer(step)``; ``gate`` (an Event) holds it."""

    def __init__(self, n, answer, gate=None):
        self.shape = types.SimpleNamespace(outputs=3 * n)
        self.answer, self.gate, self.steps = answer, gate, 0

    def fresh(self):
        return self

    def reset(self):
        self.steps = 0

    def step(self, follower):
        if self.gate is not None:
            self.gate.wait()
        self.steps += 1
        return self.answer(self.steps)


def still_follower(n):
    values = types.SimpleNamespace(angle=np.zeros(n), velocity=np.zeros(n), reaction_torque=np.zeros(n))
    return lambda: values


def leader_of(config, runner, wait, duration=1.0, budget=5):
    n = config.n_joints
    return PolicyLeader(
        runner,
        start=np.zeros(3 * n),
        duration=duration,
        decimation=10,
        budget=budget,
        period=config.control.period,
        follower=still_follower(n),
        lower=config.lower,
        upper=config.upper,
        velocity_limit=np.full(n, 5.0),
        wait=wait,
    )


def test_the_leader_meets_each_prediction_at_its_step_with_a_velocity_that_is_its_angles_slope(config):
    n = config.n_joints
    # step k's prediction: angle 0.01 k rad on every joint moving at 0.5 rad/s, torque 0.1 k
    ramp = lambda k: np.concatenate([np.full(n, 0.01 * k), np.full(n, 0.5), np.full(n, 0.1 * k)])  # noqa: E731
    leader = leader_of(config, FixedRunner(n, ramp), wait=True)
    angles, velocities, torques = [leader.read().angle.copy()], [leader.read().velocity.copy()], []
    for _ in range(60):
        leader.apply(np.zeros(n))
        r = leader.read()
        angles.append(r.angle.copy())
        velocities.append(r.velocity.copy())
        torques.append(r.reaction_torque.copy())
    angles, velocities = np.array(angles), np.array(velocities)
    # the prediction of step k (posted at tick 10 (k - 1), due at 10 (k - 1) + 5) is reached at
    # its own step, tick 10 k, as the recordings it learnt from have it
    for k in (1, 2, 3, 4):
        assert np.allclose(angles[10 * k], 0.01 * k)
        assert np.allclose(velocities[10 * k], 0.5)
    # the velocity is the angle's derivative (central differences of the cubic, 2 ms ticks)
    slope = (angles[2:] - angles[:-2]) / (2 * config.control.period)
    assert np.max(np.abs(slope[20:50] - velocities[21:51])) < 0.02
    assert leader.late == 0 and leader.steps == 6 and leader.fault is None
    leader.close()


def test_a_prediction_not_in_when_due_is_held_counted_late_and_the_tick_goes_on(config):
    n = config.n_joints
    gate = threading.Event()  # the network answers nothing until the test lets it
    leader = leader_of(config, FixedRunner(n, lambda k: np.full(3 * n, 0.05), gate), wait=False)
    done = threading.Event()

    def ticks():
        for _ in range(40):
            leader.apply(np.zeros(n))
        done.set()

    worker = threading.Thread(target=ticks, daemon=True)
    worker.start()
    assert done.wait(30), "the leader's tick waited for the network"
    assert leader.late == 4 and leader.steps == 0
    assert np.allclose(leader.read().angle, 0.0) and np.allclose(leader.read().velocity, 0.0)  # held
    gate.set()
    leader.close()


@pytest.mark.parametrize(
    ("bad", "reason"),
    [
        (lambda n: np.full(3 * n, np.nan), "non-finite prediction at step 1"),
        (lambda n: np.concatenate([np.full(n, 9.0), np.zeros(2 * n)]), "diverging at step 1 (joint 1"),
        (lambda n: np.concatenate([np.zeros(n), np.full(n, 50.0), np.zeros(n)]), "rad/s, over"),
    ],
)
def test_a_prediction_the_follower_cannot_follow_is_a_fault(config, bad, reason):
    n = config.n_joints
    leader = leader_of(config, FixedRunner(n, lambda k: bad(n)), wait=True)
    for _ in range(5):
        leader.apply(np.zeros(n))
    assert leader.fault is not None and reason in leader.fault
    assert np.all(np.isfinite(leader.read().angle))  # the leader holds where it was
    leader.close()


def test_a_nan_policy_ends_the_run_in_a_safe_stop(config):
    n = config.n_joints
    spec = {
        "duration": 2.0,
        "start": np.concatenate([config.runtime.home, np.zeros(2 * n)]),
        "decimation": 10,
    }
    runner = FixedRunner(n, lambda k: np.full(3 * n, np.nan))
    engine = make_engine(config, None, ("follower",))
    engine.use_policy(LeadingPolicy("nan-policy", runner, spec, config))
    engine.handle(c.SetMode(Mode.PLAY))
    for _ in range(int(4.0 / engine.period)):
        engine.tick()
        if engine.mode == Mode.IDLE:
            break
    assert engine.mode == Mode.IDLE and "policy: a non-finite prediction" in (engine.safety.reason or "")


def test_a_synthetic_policy_leads_play_for_its_duration(config, tmp_path):
    folder = synthetic_policy(tmp_path / "p", config, duration=0.5)
    policy = open_policy(folder, config)
    engine = make_engine(config, None, ("follower",))
    assert engine.use_policy(policy) == "selected policy 'p' (leads 0.50 s)"
    engine.handle(c.SetMode(Mode.PLAY))
    leader, run_ticks = None, 0
    for _ in range(int(3.0 / engine.period)):
        engine.tick()
        if engine.leader is not None and engine.phase == "run":
            leader, run_ticks = engine.leader, run_ticks + 1
        if engine.mode == Mode.IDLE:
            break
    assert engine.mode == Mode.IDLE and engine.safety.reason is None
    assert run_ticks == 250 and leader.steps == 25 and leader.late == 0
    leader.inference._thread.join(30)
    assert not leader.inference._thread.is_alive()  # the engine closed the leader's thread


def test_the_numpy_runner_refuses_what_is_not_a_policy_of_this_robot(config, tmp_path):
    import json

    folder = synthetic_policy(tmp_path / "p", config)
    runner, spec = load_runner(folder, config)
    assert runner.step(np.zeros(3 * config.n_joints)).shape == (3 * config.n_joints,)
    (folder / "config.json").write_text(json.dumps({**spec, "robot": "another_arm"}))
    with pytest.raises(RefusedError, match="robot 'another_arm'"):
        load_runner(folder, config)
    (folder / "config.json").write_text(json.dumps(spec))
    with open(folder / "weights.npz", "wb") as file:  # an array of pickled objects: refused unread
        np.savez(file, **{"head.bias": np.array([object()], dtype=object)})
    with pytest.raises(RefusedError, match="weights.npz: cannot be read"):
        load_runner(folder, config)
    (folder / "config.json").write_text(json.dumps({k: v for k, v in spec.items() if k != "start"}))
    with pytest.raises(RefusedError, match="older version"):
        load_runner(folder, config)
