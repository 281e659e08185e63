"""One CRANE-X7 arm on one Dynamixel bus: start-up checks, a safe entry into current mode, the
per-tick transactions and the fault reactions.

Life of an arm::

    arm = ServoArm(config, "/dev/ttyUSB0", name="follower")
    arm.start()                  # checks (raise HardwareError with the fix), then hold position
    state = arm.read_tick()      # one (fast) sync read of 126..135; None = this tick failed
    arm.write_tick(torque)       # first call: current mode; then one sync write of Goal Current
    arm.close()                  # torque off, port closed

Start-up: ping the IDs and compare models with robot.toml; read firmware (Fast Sync Read from
the configured version on), Return Delay Time, Status Return Level, the adapter's latency timer.
Holding: servos that are not already holding go torque off -> Position mode -> Goal Position =
present -> torque on, so the arm stays where it is until the controller takes over. Taking
over (the first :meth:`ServoArm.write_tick`): Goal Current = the holding current (written while
the servo still holds) -> torque off -> Current mode -> Bus Watchdog -> torque on, all by Sync
Write, so the motors are off for well under a millisecond and restart on the current that was
holding the arm up.

Faults: a failed or corrupt read is retried once in the tick; a tick that still fails returns
None (the caller must not compute a torque from old state, and :meth:`write_tick` then sends
zero current). ``failed_ticks_trip`` such ticks in a row, an alert bit in any reply, a non-zero
Hardware Error Status or a joint beyond its tick limits stop the arm: torque off by Sync Write
(the bus watchdog stops a servo that cannot hear it), then :class:`HardwareError` naming the
servo and the reason.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from retouch_console.backend.dynamixel import conversions as cv
from retouch_console.backend.dynamixel import protocol as p
from retouch_console.backend.dynamixel.bus import PRESENT, DynamixelBus, SyncReadResult
from retouch_console.backend.dynamixel.latency import SYSFS, fix_message, read_latency_timer
from retouch_console.backend.dynamixel.settings import BusSettings, bus_settings
from retouch_console.errors import HardwareError
from retouch_console.robot.config import RobotConfig

WATCHDOG_UNIT_S = 0.020  # s per Bus Watchdog unit


@dataclass(frozen=True)
class ServoStatus:
    """What start-up read from one servo. voltage [V], temperature [°C]; None = no answer."""

    id: int
    joint: str
    model: str
    model_number: int | None
    firmware: int | None = None
    return_delay_time: int | None = None
    status_return_level: int | None = None
    operating_mode: int | None = None
    torque_enable: int | None = None
    current_limit: int | None = None
    hardware_error: int | None = None
    voltage: float | None = None
    temperature: int | None = None


@dataclass
class StartupReport:
    """The start-up checks of one bus: per-servo status, adapter latency, problems and notes."""

    port: str
    servos: list[ServoStatus] = field(default_factory=list)
    latency_timer_ms: int | None = None
    sdk_latency_ms: float = 0.0
    fast_sync_read: bool = False
    problems: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems


@dataclass(frozen=True)
class TickState:
    """One good tick read, joint order. angle [rad], velocity [rad/s], current [A], torque [N·m]."""

    ticks: np.ndarray
    angle: np.ndarray
    velocity: np.ndarray
    current: np.ndarray
    torque: np.ndarray
    current_units: np.ndarray


class ServoArm:
    """The driver of one arm. name: the unit's name in messages ('follower'); latency_timer_ms:
    override of the SDK's latency allowance [ms] (None = the adapter's measured value, else
    robot.toml's); sysfs_root: where adapters' latency timers live (tests point elsewhere).
    """

    #: closed -> holding (start) -> current (first write) -> off (torque_off) / stopped (fault)
    STATES = ("closed", "holding", "current", "off", "stopped")

    def __init__(
        self,
        config: RobotConfig,
        port: str,
        *,
        name: str = "arm",
        bus: BusSettings | None = None,
        latency_timer_ms: float | None = None,
        sysfs_root=SYSFS,
    ) -> None:
        self.config = config
        self.bus = bus if bus is not None else bus_settings(config)
        self.port_name = port
        self.name = name
        self.sysfs_root = sysfs_root
        self._latency_override = latency_timer_ms
        self.link = DynamixelBus(port, self.bus, latency_timer_ms, owner=name)
        self.ids = self.bus.ids
        self.fast = False
        self.state = "closed"
        self.stop_reason: str | None = None
        self.failed_ticks = 0
        self.ticks = 0
        self.retries_used = 0
        self.last: TickState | None = None
        self._last_write = 0.0  # time.monotonic() of the last Goal Current write [s]
        self.report: StartupReport | None = None
        a = self.bus.reg("present_current").address
        b = self.bus.reg("present_position")
        # the tick's read: present current .. present position, one span [address, bytes]
        self.read_address, self.read_length = a, b.address + b.size - a
        margin = int(math.ceil(self.bus.joint_limit_margin / self.bus.tick_position_unit))
        self._tick_low = np.array([s.tick_min for s in self.bus.servos]) - margin
        self._tick_high = np.array([s.tick_max for s in self.bus.servos]) + margin

    # ------------------------------------------------------------------ start-up

    def _open(self) -> None:
        if self.link.is_open:
            return
        found = read_latency_timer(self.port_name, self.sysfs_root)
        if self._latency_override is None and found is not None:
            self.link.latency_timer_ms = float(found)
        self.link.open()

    def check(self) -> StartupReport:
        """Read everything start-up needs without changing a register; problems carry a fix."""
        self._open()
        bus, link = self.bus, self.link
        report = StartupReport(port=self.port_name, sdk_latency_ms=link.latency_timer_ms)
        report.latency_timer_ms = read_latency_timer(self.port_name, self.sysfs_root)
        if report.latency_timer_ms is None:
            report.notes.append(
                f"{self.port_name} has no USB latency timer (not a USB serial adapter): "
                f"reply timeouts assume {link.latency_timer_ms:g} ms"
            )
        elif report.latency_timer_ms > bus.latency_timer_ms:
            report.problems.append(fix_message(self.port_name, report.latency_timer_ms, bus.latency_timer_ms))
        if not link.low_latency:
            report.notes.append("the serial driver refused low-latency mode (normal on a pseudo-terminal)")
        for spec in bus.servos:
            model, why = link.ping(spec.id)
            if model is None:
                report.servos.append(ServoStatus(spec.id, spec.joint, spec.model, None))
                report.problems.append(
                    f"{self.name}: {bus.name(spec.id)} does not answer on {self.port_name} at "
                    f"{bus.baudrate} bit/s ({why}): check 12 V power, the cable, its ID and baud rate"
                )
                continue
            if model != spec.model_number:
                report.problems.append(
                    f"{self.name}: {bus.name(spec.id)} is model number {model}, robot.toml says "
                    f"{spec.model} ({spec.model_number}): is this the right arm, are the IDs right?"
                )

            def read(name: str, signed: bool = False, servo_id: int = spec.id) -> int:
                return link.read(servo_id, bus.reg(name), signed)

            status = ServoStatus(
                id=spec.id,
                joint=spec.joint,
                model=spec.model,
                model_number=model,
                firmware=read("firmware_version"),
                return_delay_time=read("return_delay_time"),
                status_return_level=read("status_return_level"),
                operating_mode=read("operating_mode"),
                torque_enable=read("torque_enable"),
                current_limit=read("current_limit"),
                hardware_error=read("hardware_error_status"),
                voltage=read("present_input_voltage") * bus.voltage_unit,
                temperature=read("present_temperature"),
            )
            report.servos.append(status)
            reg = bus.reg("return_delay_time")
            if status.return_delay_time != bus.return_delay_time:
                report.problems.append(
                    f"{self.name}: {bus.name(spec.id)} has Return Delay Time {status.return_delay_time} "
                    f"({2 * status.return_delay_time} µs per reply), the loop needs "
                    f"{bus.return_delay_time}: run 'retouch-console hw check --port {self.port_name} --fix' "
                    f"(writes register {reg.address} with torque off)"
                )
            reg = bus.reg("status_return_level")
            if status.status_return_level != bus.status_return_level:
                report.problems.append(
                    f"{self.name}: {bus.name(spec.id)} has Status Return Level {status.status_return_level}, "
                    f"the driver needs {bus.status_return_level}: run 'retouch-console hw check --port "
                    f"{self.port_name} --fix' (writes register {reg.address})"
                )
            if status.hardware_error:
                report.problems.append(
                    f"{self.name}: {bus.name(spec.id)} reports a hardware error "
                    f"({p.hardware_error_text(status.hardware_error)}): remove the cause, power-cycle the arm"
                )
            limit = int(round(min(spec.current_limit / bus.current_unit, spec.current_limit_max)))
            if status.current_limit is not None and status.current_limit < limit:
                report.notes.append(
                    f"{bus.name(spec.id)}: Current Limit register {status.current_limit} is below "
                    f"robot.toml's {spec.current_limit} A ({limit}): the servo clamps goal currents lower"
                )
        answered = [s for s in report.servos if s.firmware is not None]
        report.fast_sync_read = bool(answered) and all(
            s.firmware >= bus.fast_sync_read_firmware for s in answered
        )
        if answered and not report.fast_sync_read:
            oldest = min(s.firmware for s in answered)
            report.notes.append(
                f"firmware {oldest} < {bus.fast_sync_read_firmware}: plain Sync Read per tick "
                "(update the firmware with ROBOTIS' Dynamixel Wizard for Fast Sync Read)"
            )
        self.fast = report.fast_sync_read
        self.report = report
        return report

    def fix_registers(self) -> list[str]:
        """Write the required Return Delay Time and Status Return Level where they differ."""
        self._open()
        done = []
        for spec in self.bus.servos:
            for name, wanted in (
                ("return_delay_time", self.bus.return_delay_time),
                ("status_return_level", self.bus.status_return_level),
            ):
                reg = self.bus.reg(name)
                value = self.link.read(spec.id, reg)
                if value != wanted:
                    self.link.write(spec.id, self.bus.reg("torque_enable"), 0)
                    self.link.write(spec.id, reg, wanted)
                    done.append(f"{self.bus.name(spec.id)}: {name.replace('_', ' ')} {value} -> {wanted}")
        return done

    def start(self) -> StartupReport:
        """Check the bus (raise :class:`HardwareError` with the fix) and hold the arm in place."""
        try:
            report = self.check()
            if report.problems:
                more = f" (and {len(report.problems) - 1} more problems)" if len(report.problems) > 1 else ""
                raise HardwareError(report.problems[0] + more)
            self.hold()
        except BaseException:
            self.close()
            raise
        return report

    def hold(self) -> None:
        """Hold every servo at its present position (Position mode) until the controller takes over."""
        bus, link = self.bus, self.link
        position_mode = bus.operating_mode["position"]
        statuses = {s.id: s for s in (self.report.servos if self.report else [])}
        for spec in bus.servos:
            present = link.read(spec.id, bus.reg("present_position"), signed=True)
            link.write(spec.id, bus.reg("bus_watchdog"), 0)  # clears a tripped watchdog
            status = statuses.get(spec.id)
            holding = (
                status is not None and status.torque_enable == 1 and status.operating_mode == position_mode
            )
            if not holding:
                link.write(spec.id, bus.reg("torque_enable"), 0)
                link.write(spec.id, bus.reg("operating_mode"), position_mode)
            link.write(spec.id, bus.reg("goal_position"), present)
            if not holding:
                link.write(spec.id, bus.reg("torque_enable"), 1)
        self.state = "holding"

    def engage(self, holding_units: np.ndarray) -> None:
        """Switch from holding to current mode, restarting on ``holding_units`` (Goal Current units)."""
        bus, link, ids = self.bus, self.link, self.ids
        units = np.clip(holding_units, -cv.current_limit_units(bus), cv.current_limit_units(bus))
        link.sync_write(bus.reg("goal_current"), dict(zip(ids, (int(u) for u in units))))
        link.sync_write(bus.reg("torque_enable"), dict.fromkeys(ids, 0))
        link.sync_write(bus.reg("operating_mode"), dict.fromkeys(ids, bus.operating_mode["current"]))
        link.sync_write(bus.reg("bus_watchdog"), dict.fromkeys(ids, bus.bus_watchdog_units))
        link.sync_write(bus.reg("torque_enable"), dict.fromkeys(ids, 1))
        for name, wanted in (
            ("operating_mode", bus.operating_mode["current"]),
            ("torque_enable", 1),
            ("bus_watchdog", bus.bus_watchdog_units),
        ):
            reg = bus.reg(name)
            result = link.sync_read(reg.address, reg.size, ids, self.fast)
            if not result.ok:
                raise self.safe_stop(
                    f"{bus.name(result.failed)} did not confirm current mode ({result.reason})"
                )
            for servo_id in ids:
                if result.data[servo_id][0] != wanted:
                    raise self.safe_stop(
                        f"{bus.name(servo_id)} refused current mode ({name.replace('_', ' ')} "
                        f"is {result.data[servo_id][0]}, not {wanted})"
                    )
        self.state = "current"

    # ------------------------------------------------------------------ each tick

    def read_tick(self) -> TickState | None:
        """One (fast) sync read of present current/velocity/position, retried once if it fails.

        Returns the state, or None when this tick failed (then :meth:`write_tick` sends zero
        current). Raises :class:`HardwareError` after a safe stop.
        """
        self._require_running()
        result = None
        for attempt in range(1 + self.bus.retries):
            result = self.link.sync_read(self.read_address, self.read_length, self.ids, self.fast)
            if result.ok:
                break
            self.retries_used += attempt == 0
        self.ticks += 1
        if not result.ok:
            self.failed_ticks += 1
            self.last = None
            if self.failed_ticks >= self.bus.failed_ticks_trip:
                raise self.safe_stop(self._silence_reason(result))
            return None
        self.failed_ticks = 0
        alerts = [i for i in self.ids if result.errors.get(i, 0) & p.ERR_ALERT]
        if alerts:
            raise self.safe_stop(self._hardware_reason(alerts))
        state = self._decode(result)
        beyond = np.flatnonzero((state.ticks < self._tick_low) | (state.ticks > self._tick_high))
        if beyond.size and self.state == "current":
            k = int(beyond[0])
            spec = self.bus.servos[k]
            raise self.safe_stop(
                f"{self.bus.name(spec.id)} at tick {state.ticks[k]}, beyond its limits "
                f"{spec.tick_min}..{spec.tick_max} (current mode does not enforce them)"
            )
        self.last = state
        return state

    def write_tick(self, torque: np.ndarray | None) -> None:
        """Send joint torques [N·m] as Goal Currents (one Sync Write); None = zero current.

        The first call while holding switches to current mode. Non-finite torques stop the arm.
        """
        self._require_running()
        if torque is not None and not np.all(np.isfinite(torque)):
            raise self.safe_stop("the controller asked for a non-finite torque")
        if self.state == "off":
            self.hold()  # limp after torque_off(): catch the arm where it is, engage next tick
            return
        if self.state == "holding":
            if self.last is None:
                return  # never leave the hold on an unread or failed tick
            self.engage(self.last.current_units)
            self._last_write = time.monotonic()
        now = time.monotonic()
        watchdog = self.bus.bus_watchdog_units * WATCHDOG_UNIT_S
        if now - self._last_write > watchdog:
            raise self.safe_stop(
                f"the host sent nothing for {(now - self._last_write) * 1e3:.0f} ms, longer than the "
                f"{watchdog * 1e3:.0f} ms bus watchdog: the servos have stopped themselves"
            )
        self._last_write = now
        units = np.zeros(self.bus.n, dtype=np.int64)
        if torque is not None:
            units = cv.torque_to_goal_units(torque, self.bus)
        if not self.link.sync_write(self.bus.reg("goal_current"), dict(zip(self.ids, units.tolist()))):
            self.link.release()
        poll = self.bus.status_poll_ticks
        if poll > 0 and self.ticks % poll == 0:
            self.poll_status()

    def poll_status(self) -> None:
        """Read Hardware Error Status of every servo; a non-zero one stops the arm."""
        reg = self.bus.reg("hardware_error_status")
        result = self.link.sync_read(reg.address, reg.size, self.ids, self.fast)
        if not result.ok:
            return  # the next tick's read decides whether the bus has failed
        bad = [i for i in self.ids if result.data[i][0] or result.errors.get(i, 0) & p.ERR_ALERT]
        if bad:
            raise self.safe_stop(self._hardware_reason(bad, {i: result.data[i][0] for i in bad}))

    def _decode(self, result: SyncReadResult) -> TickState:
        rows = [PRESENT.unpack(result.data[i]) for i in self.ids]
        current_units = np.array([r[0] for r in rows], dtype=np.int64)
        velocity_units = np.array([r[1] for r in rows], dtype=np.int64)
        ticks = np.array([r[2] for r in rows], dtype=np.int64)
        current = cv.units_to_current(current_units, self.bus)
        return TickState(
            ticks=ticks,
            angle=cv.ticks_to_angle(ticks, self.bus),
            velocity=cv.units_to_velocity(velocity_units, self.bus),
            current=current,
            torque=cv.current_to_torque(current, self.bus),
            current_units=current_units,
        )

    def tick_bytes(self) -> tuple[int, int]:
        """(read bytes, write bytes) of one tick on the wire: instruction + replies, Sync Write."""
        n, length = self.bus.n, self.read_length
        read = p.fast_sync_read_bytes(n, length) if self.fast else p.sync_read_bytes(n, length)
        return sum(read), p.sync_write_bytes(n, self.bus.reg("goal_current").size)

    def wire_time(self) -> float:
        """Wire time [s] of one tick at the configured baud rate."""
        return p.wire_time(sum(self.tick_bytes()), self.bus.baudrate)

    # ------------------------------------------------------------------ faults and exit

    def _silence_reason(self, result: SyncReadResult) -> str:
        ticks = f"for {self.failed_ticks} ticks in a row"
        if result.reason not in ("no reply", "reply incomplete"):
            who = self.bus.name(result.failed) if result.failed is not None else "the bus"
            return f"{who} sent bad replies ({result.reason}) {ticks}"
        silent = self._first_silent(result.failed)
        if silent is None:
            return f"no servo answered {ticks}: check the 12 V supply, the cable and the adapter"
        return f"{self.bus.name(silent)} stopped answering ({result.reason}) {ticks}"

    def _first_silent(self, suspect: int | None) -> int | None:
        """The servo that does not answer a ping: ``suspect`` if it is silent while the next one
        answers, else the first silent one after it; None when nobody answers (at most two
        pings time out)."""
        self.link.release()
        ids = self.ids
        start = ids.index(suspect) if suspect in ids else 0
        if self.link.ping(ids[start])[0] is None:
            if start + 1 < len(ids) and self.link.ping(ids[start + 1])[0] is None:
                return None if start == 0 else ids[start]
            return ids[start]
        for servo_id in ids[start + 1 :]:
            if self.link.ping(servo_id)[0] is None:
                return servo_id
        return suspect

    def _hardware_reason(self, ids: list[int], known: dict[int, int] | None = None) -> str:
        reg = self.bus.reg("hardware_error_status")
        parts = []
        for servo_id in ids:
            bits = (known or {}).get(servo_id)
            if bits is None:
                try:
                    self.link.release()
                    bits = self.link.read(servo_id, reg)
                except HardwareError:
                    bits = None
            text = p.hardware_error_text(bits) if bits is not None else "unreadable"
            parts.append(f"{self.bus.name(servo_id)} reports a hardware error ({text})")
        return "; ".join(parts)

    def _require_running(self) -> None:
        if self.state == "stopped":
            raise HardwareError(f"{self.name}: stopped: {self.stop_reason}")
        if self.state == "closed":
            raise HardwareError(f"{self.name}: the arm on {self.port_name} is not started")

    def safe_stop(self, reason: str) -> HardwareError:
        """Torque off, remember why, and return the error to raise (names the arm and servo)."""
        self.torque_off()
        self.state = "stopped"
        self.stop_reason = reason
        return HardwareError(f"{self.name}: safe stop, torque off: {reason}")

    def torque_off(self) -> None:
        """Torque off on every servo by Sync Write (twice: a lost broadcast has no reply)."""
        if not self.link.is_open:
            return
        self.link.release()
        for _ in range(2):
            self.link.sync_write(self.bus.reg("torque_enable"), dict.fromkeys(self.ids, 0))
        if self.state in ("holding", "current"):
            self.state = "off"

    def close(self) -> None:
        """Torque off and close the port (safe to call twice, and after a failure)."""
        try:
            self.torque_off()
        finally:
            self.link.close()
            if self.state != "stopped":
                self.state = "closed"
