"""``retouch-console bench control``: the cost of one full ReTouch tick (3 units, all joints).

Times :meth:`RetouchController.step` on readings that change every tick (a recorded leader, a
follower and an editor moving slowly, angles quantized like the encoders), without any plant:
the figure is the controller's own share of the 2 ms budget.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from retouch_console.backend.control.params import ControlParams
from retouch_console.backend.control.retouch import RetouchController
from retouch_console.backend.control.types import UnitReading
from retouch_console.robot import load_robot


def run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="retouch-console bench control", description=__doc__)
    parser.add_argument("--ticks", type=int, default=20000, help="timed ticks (default 20000)")
    parser.add_argument("--profile", default=None, help="plant profile (default: [control].profile)")
    parser.add_argument("--robot", default="crane_x7")
    args = parser.parse_args(argv)
    config = load_robot(args.robot)
    params = ControlParams.from_config(config, args.profile)
    n, period = config.n_joints, params.period
    step = 2 * math.pi / config.simulation.encoder_ticks
    mid = 0.5 * (config.lower + config.upper)
    span = 0.2 * (config.upper - config.lower)
    warmup = 1000
    total = args.ticks + warmup
    t = np.arange(total)[:, None] * period
    phase = np.arange(n)[None, :]
    leader_angle = mid + span * np.sin(0.5 * t + phase)
    leader_velocity = 0.5 * span * np.cos(0.5 * t + phase)
    leader_torque = 0.1 * np.sin(t + phase)
    follower = np.round((mid + span * np.sin(0.5 * t + phase + 0.01)) / step) * step
    editor = np.round((mid + span * np.sin(0.5 * t + phase - 0.01)) / step) * step
    rows = [
        {
            "leader": UnitReading(leader_angle[k], leader_velocity[k], reaction_torque=leader_torque[k]),
            "follower": UnitReading(follower[k]),
            "editor": UnitReading(editor[k]),
        }
        for k in range(total)
    ]
    controller = RetouchController(params, params.alpha)
    controller.reset(rows[0])
    costs = np.empty(args.ticks)
    clock = time.perf_counter_ns
    for k in range(total):
        begin = clock()
        result = controller.step(rows[k])
        end = clock()
        if k >= warmup:
            costs[k - warmup] = end - begin
        if result.fault is not None:
            print(f"fault at tick {k}: {result.fault}")
            return 1
    us = costs / 1000.0
    median, p99, p999 = np.percentile(us, [50, 99, 99.9])
    print(f"profile {params.model.name!r}, {n} joints, period {period * 1e3:.1f} ms, {args.ticks} ticks")
    print(f"{'statistic':<10} {'us':>8}")
    for name, value in (
        ("min", us.min()),
        ("median", median),
        ("p99", p99),
        ("p99.9", p999),
        ("max", us.max()),
    ):
        print(f"{name:<10} {value:>8.1f}")
    print(f"budget share: {median / (period * 1e6) * 100:.1f} % of the {period * 1e3:.1f} ms tick (median)")
    print(
        f"reproduce: retouch-console bench control --ticks {args.ticks}"
        + (f" --profile {args.profile}" if args.profile else "")
    )
    print(f"retouch tick: median {median:.1f} us, p99 {p99:.1f} us")
    return 0
