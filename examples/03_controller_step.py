"""One step of the four-channel bilateral controller, on explicit sensor readings.

The control core (``retouch_console.backend.control``) is pure arithmetic: no clock, no threads,
no simulation. You hand a controller each unit's readings for a tick (joint angles [rad], here
without measured velocity or torque, so its pseudo-differentiator and reaction force observer
estimate them) and it returns the torque reference [N·m] for every unit it drives, plus the
follower's command values (what a recording stores).

Here the leader is moved away from the follower on the shoulder joint by 0.02 rad for a few
ticks (2 ms each): the position channel pulls the follower towards the leader and the leader
back towards the follower, with equal and opposite torques (differential mode θ_l − θ_f → 0).

Run from the repository: ``python examples/03_controller_step.py`` (a second or two; writes nothing).
"""

from __future__ import annotations

from retouch_console.backend.control import BilateralController, ControlParams
from retouch_console.backend.plants import UnitReading
from retouch_console.robot import load_robot

#: How far the leader is moved from the follower on the shoulder joint [rad].
OFFSET = 0.02
#: How many control ticks to run (one tick is [control].period, 2 ms).
TICKS = 5


def main() -> None:
    config = load_robot()  # robots/crane_x7/robot.toml: joints, gains, limits, the nominal model
    params = ControlParams.from_config(config)  # gains K_p, K_d, K_f, cutoffs, torque limits, T
    controller = BilateralController(params)

    home = config.runtime.home.copy()  # the rest pose [rad], (n_joints,)
    shoulder = 1  # joint index (robot.toml's order): the shoulder's tilt
    # Both arms start at rest in the same pose: the observers are initialised there.
    controller.reset({"leader": UnitReading(home.copy()), "follower": UnitReading(home.copy())})

    moved = home.copy()
    moved[shoulder] += OFFSET  # an operator's hand has moved the leader's shoulder
    for _ in range(TICKS):
        result = controller.step({"leader": UnitReading(moved), "follower": UnitReading(home)})
        assert result.fault is None, result.fault

    joint = config.joint_names[shoulder]
    tau_l = result.torque_ref["leader"][shoulder]
    tau_f = result.torque_ref["follower"][shoulder]
    print(f"bilateral controller: {params.n_joints} joints, T = {params.period * 1e3:g} ms, "
          f"compiled kernels: {controller.compiled}")
    print(f"after {controller.ticks} ticks with the leader {OFFSET} rad ahead on '{joint}':")
    print(f"  torque reference leader {tau_l:+.3f} N·m, follower {tau_f:+.3f} N·m "
          "(the follower is pulled towards the leader, the leader back)")
    print(f"  command to the follower: angle {result.command.angle[shoulder]:.4f} rad, "
          f"velocity {result.command.velocity[shoulder]:+.3f} rad/s (the leader's responses)")
    # The two references are not exactly opposite: each also holds its unit's disturbance
    # observer estimate (gravity, friction, and here the leader's sudden step); the position
    # and force channels' share shows in their difference.
    assert tau_f - tau_l > 0, "the follower should be pushed towards the leader"
    print(f"controller step done: follower - leader torque {tau_f - tau_l:+.3f} N·m on '{joint}'")


if __name__ == "__main__":
    main()
