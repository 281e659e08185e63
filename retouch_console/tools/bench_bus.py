"""``retouch-console bench bus``: the driver's cost per tick beyond the wire, over the emulator.

Two measurements of the same driver code (:meth:`ServoArm.read_tick` + :meth:`ServoArm.write_tick`):

- driver: the SDK and the driver talk to a port that answers at once with the emulator's
  recorded reply (no wire, no emulator work in the loop): what the host spends per tick;
- pty: the full path to the emulator on a pseudo-terminal, physics included (on a loaded
  machine this mostly measures the scheduler).

Wire time is computed from the packet sizes at the configured baud rate; on a real bus a tick
costs about driver + wire + the adapter's latency timer per read.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import dynamixel_sdk as sdk
import numpy as np

from retouch_console.backend.dynamixel import protocol as p
from retouch_console.backend.dynamixel.driver import ServoArm
from retouch_console.backend.dynamixel.settings import BusSettings, bus_settings
from retouch_console.backend.emulator.bus_emulator import BusEmulator
from retouch_console.backend.emulator.pty_bus import PtyBus
from retouch_console.robot import load_robot


class ReplayPort(sdk.PortHandler):
    """A port that hands each instruction to an emulator and returns its reply at once.

    With ``replay`` on, a reply already seen for the same instruction bytes is returned from a
    cache and Sync Writes are dropped, so the emulator costs nothing inside the timed loop.
    """

    def __init__(self, emulator: BusEmulator) -> None:
        super().__init__("replay")
        self.emulator = emulator
        self.parser = p.PacketParser()
        self.pending = bytearray()
        self.cache: dict[bytes, bytes] = {}
        self.replay = False

    def setupPort(self, cflag_baud: int) -> bool:  # noqa: N802 - the SDK's name
        self.is_open = True
        self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
        return True

    def closePort(self) -> None:  # noqa: N802
        self.is_open = False

    def clearPort(self) -> None:  # noqa: N802
        self.pending.clear()

    def getBytesAvailable(self) -> int:  # noqa: N802
        return len(self.pending)

    def readPort(self, length: int) -> bytes:  # noqa: N802
        out = bytes(self.pending[:length])
        del self.pending[:length]
        return out

    def writePort(self, packet) -> int:  # noqa: N802
        data = bytes(packet)
        if self.replay:
            if data[7] == p.SYNC_WRITE:
                return len(data)
            if data in self.cache:
                self.pending += self.cache[data]
                return len(data)
        reply = b"".join(b"".join(self.emulator.handle(k).packets) for k in self.parser.feed(data))
        self.cache[data] = reply
        self.pending += reply
        return len(data)


def _ticks(arm: ServoArm, torque: np.ndarray, cycles: int) -> np.ndarray:
    times = np.empty(cycles)
    for k in range(cycles):
        start = time.perf_counter()
        arm.read_tick()
        arm.write_tick(torque)
        times[k] = time.perf_counter() - start
    return times


def run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="retouch-console bench bus", description=__doc__)
    parser.add_argument("--cycles", type=int, default=2000, help="timed ticks per measurement")
    parser.add_argument("--pty-cycles", type=int, default=500, help="timed ticks over the pty")
    parser.add_argument("--firmware", type=int, default=None, help="emulated firmware (44 = plain Sync Read)")
    parser.add_argument(
        "--watchdog-ms",
        type=float,
        default=2000.0,
        help="bus watchdog during the benchmark [ms]: a busy "
        "machine's scheduler pauses must not stop the emulated servos (robot.toml's value is for robots)",
    )
    args = parser.parse_args(argv)
    config = load_robot()
    bus_settings(config)  # without a [dynamixel] table: its one-line error, before the next line
    config = dataclasses.replace(
        config, dynamixel=dataclasses.replace(config.dynamixel, bus_watchdog_ms=args.watchdog_ms)
    )

    def emulator() -> BusEmulator:
        emu = BusEmulator(config)
        if args.firmware is not None:
            for servo in emu.ordered:
                servo.set_present("firmware_version", args.firmware)
        return emu

    # Driver alone: replayed replies, the status poll off so every tick is the same.
    emu = emulator()
    arm = ServoArm(config, "replay", name="bench")
    arm.link.port = ReplayPort(emu)
    arm.bus = arm.link.bus = _no_poll(arm.bus)
    arm.start()
    arm.read_tick()
    torque = np.zeros(arm.bus.n)
    arm.write_tick(torque)  # engages current mode
    arm.link.port.replay = True
    _ticks(arm, torque, 200)  # warm-up
    driver = _ticks(arm, torque, args.cycles)
    arm.close()

    # Full path over a pseudo-terminal to the emulator (physics included).
    emu = emulator()
    with PtyBus(emu) as bus:
        arm = ServoArm(config, bus.port, name="bench", latency_timer_ms=100.0)
        arm.bus = arm.link.bus = _no_poll(arm.bus)
        arm.start()
        arm.read_tick()
        arm.write_tick(torque)
        pty = _ticks(arm, torque, args.pty_cycles)
        arm.close()

    wire = arm.wire_time()
    method = "Fast Sync Read" if arm.fast else "Sync Read"
    print(f"per tick: one {method} of {arm.read_length} bytes from {arm.bus.n} servos + one Sync Write")
    print(f"{'measurement':<34} {'median':>8} {'p90':>8} {'p99':>8}  [ms]")
    for name, times in (
        (f"driver (replayed replies), n={len(driver)}", driver),
        (f"pty + emulator + MuJoCo, n={len(pty)}", pty),
    ):
        ms = times * 1e3
        print(f"{name:<34} {np.median(ms):>8.3f} {np.percentile(ms, 90):>8.3f} {np.percentile(ms, 99):>8.3f}")
    read_bytes, write_bytes = arm.tick_bytes()
    print(
        f"wire: read {read_bytes} B + write {write_bytes} B = {wire * 1e3:.3f} ms at "
        f"{arm.bus.baudrate / 1e6:g} Mbps; goal: driver <= 0.3 ms; period {arm.bus.period * 1e3:g} ms"
    )
    print("reproduce: retouch-console bench bus " + " ".join(argv))
    print(
        f"bus: driver {np.median(driver) * 1e3:.2f} ms per cycle over {wire * 1e3:.2f} ms wire time "
        f"at {arm.bus.baudrate / 1e6:g} Mbps"
    )
    return 0


def _no_poll(bus: BusSettings) -> BusSettings:
    return dataclasses.replace(bus, status_poll_ticks=0)
