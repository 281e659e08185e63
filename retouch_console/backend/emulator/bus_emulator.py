"""A Protocol 2.0 bus of emulated servos: instructions in, status packets out, with faults.

It answers ping, read, write, reboot, sync read, sync write and fast sync read exactly as
servos on a real bus would (byte stuffing, CRC, per-servo control tables, return delay), and
a sync write of Goal Current is the host's tick: the coupled MuJoCo arm
(:class:`~retouch_console.backend.emulator.physics.ArmPhysics`) advances one control period,
so the emulated arm runs exactly as fast as the host drives it. :meth:`BusEmulator.advance`
moves time on without a tick (an idle host, or the real-time server).

Fault injection (:class:`Faults`): dropped replies, corrupted CRCs (of a whole reply, or of one
servo's part of a Fast Sync Read reply), silent servos (deaf and mute: a cut cable), hardware
error bits, slow replies. Every instruction received is counted in ``counts`` by name.
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from dataclasses import dataclass, field

from retouch_console.backend.dynamixel import protocol as p
from retouch_console.backend.dynamixel.settings import BusSettings, bus_settings
from retouch_console.backend.emulator.control_table import EmulatedServo
from retouch_console.backend.emulator.physics import ArmPhysics
from retouch_console.robot.config import RobotConfig

RETURN_DELAY_UNIT = 2e-6  # s per Return Delay Time unit
MAX_LOG = 100_000  # instructions kept in the log


@dataclass
class Faults:
    """Faults to inject. Counts are of the next replies affected (-1 = every one until reset).

    drop_replies: replies not sent; corrupt_replies: replies sent with a wrong CRC;
    corrupt_slot: with corrupt_replies, which servo's CRC of a Fast Sync Read reply to spoil
    (None = the packet's last CRC); silent: IDs that neither hear nor answer; slow_delay [s]:
    extra delay of the next ``slow_replies`` replies.
    """

    drop_replies: int = 0
    corrupt_replies: int = 0
    corrupt_slot: int | None = None
    silent: set[int] = field(default_factory=set)
    slow_delay: float = 0.0
    slow_replies: int = 0

    @staticmethod
    def take(count: int) -> tuple[bool, int]:
        """(applies now, remaining count) for a fault counter."""
        if count == 0:
            return False, 0
        return True, count - 1 if count > 0 else -1


@dataclass
class Reply:
    """What the bus sends back for one instruction: packets and the delay [s] before them."""

    packets: list[bytes]
    delay: float = 0.0
    slot_size: int = 0  # bytes per servo of a Fast Sync Read reply


class BusEmulator:
    """The servos of one arm on one bus. Thread-safe: handle(), advance() and faults share a lock.

    config: the robot; physics: the arm to couple (None = a fresh MuJoCo arm, False = no
    physics: registers only).
    """

    def __init__(
        self,
        config: RobotConfig,
        physics: ArmPhysics | None | bool = None,
        bus: BusSettings | None = None,
    ) -> None:
        self.config = config
        self.bus = bus if bus is not None else bus_settings(config)
        self.servos = {s.id: EmulatedServo(s, self.bus) for s in self.bus.servos}
        self.ordered = [self.servos[i] for i in self.bus.ids]
        if physics is None:
            physics = ArmPhysics(config, self.bus)
        self.physics: ArmPhysics | None = physics or None
        self.faults = Faults()
        self.counts: Counter[str] = Counter()
        # (instruction name, target ID, start address or None) of every instruction, in order
        self.log: list[tuple[str, int, int | None]] = []
        self.lock = threading.RLock()
        self.time = 0.0  # emulated time [s], advanced by ticks
        if self.physics is not None:
            self.physics.publish(self.ordered)

    # ------------------------------------------------------------------ test and user controls

    def reset_counts(self) -> None:
        with self.lock:
            self.counts.clear()
            self.log.clear()

    def inject(self, **faults) -> None:
        """Set fault fields (see :class:`Faults`), e.g. ``inject(drop_replies=1)``."""
        with self.lock:
            for key, value in faults.items():
                if not hasattr(self.faults, key):
                    raise AttributeError(f"unknown fault '{key}'")
                setattr(self.faults, key, value)

    def clear_faults(self) -> None:
        with self.lock:
            self.faults = Faults()

    def hardware_error(self, servo_id: int, bits: int) -> None:
        """Raise Hardware Error Status bits on a servo (bits in Shutdown switch its torque off)."""
        with self.lock:
            self.servos[servo_id].raise_hardware_error(bits)

    def advance(self, seconds: float) -> None:
        """Let ``seconds`` of emulated time pass without a host tick (whole control periods)."""
        with self.lock:
            for _ in range(int(round(seconds / self.bus.period))):
                self._step()

    def _step(self) -> None:
        now = time.monotonic()
        for s in self.ordered:
            s.check_watchdog(now)
        if self.physics is not None:
            self.physics.step(self.ordered)
        self.time += self.bus.period

    def _refresh(self) -> None:
        if self.physics is not None:
            self.physics.refresh(self.ordered)

    # ------------------------------------------------------------------ instructions

    def handle(self, packet: p.Packet, now: float | None = None) -> Reply:
        """Carry out one instruction packet; return the status packets to send (faults applied)."""
        now = time.monotonic() if now is None else now
        with self.lock:
            name = p.INSTRUCTION_NAMES.get(packet.instruction, f"0x{packet.instruction:02x}")
            self.counts[name] += 1
            if len(self.log) < MAX_LOG:
                address = (
                    _u16(packet.params, 0)
                    if len(packet.params) >= 2 and packet.instruction != p.PING
                    else None
                )
                self.log.append((name, packet.id, address))
            reply = self._dispatch(packet, now)
            if reply.packets:
                reply = self._apply_faults(reply, packet.instruction)
            return reply

    def _hears(self, servo_id: int, now: float) -> EmulatedServo | None:
        servo = self.servos.get(servo_id)
        if servo is None or servo_id in self.faults.silent:
            return None
        servo.heard(now)
        return servo

    def _delay(self, servos: list[EmulatedServo]) -> float:
        return sum(s.get("return_delay_time") for s in servos) * RETURN_DELAY_UNIT

    def _dispatch(self, packet: p.Packet, now: float) -> Reply:
        inst, params, target = packet.instruction, packet.params, packet.id
        if target == p.BROADCAST_ID:
            heard = [s for s in (self._hears(i, now) for i in self.bus.ids) if s is not None]
        else:
            single = self._hears(target, now)
            heard = [single] if single is not None else []
        if inst == p.PING:
            return Reply([self._ping(s) for s in heard], self._delay(heard))
        if inst in (p.SYNC_READ, p.FAST_SYNC_READ, p.SYNC_WRITE):
            return self._sync(inst, params, now)
        if not heard:
            return Reply([])
        if inst == p.READ and len(params) == 4:
            address, length = _u16(params, 0), _u16(params, 2)
            # Status Return Level 0: only pings are answered
            out = [
                p.status_packet(s.spec.id, *s.read(address, length))
                for s in heard
                if s.get("status_return_level")
            ]
            return Reply(out if target != p.BROADCAST_ID else [], self._delay(heard))
        if inst == p.WRITE and len(params) >= 3:
            address = _u16(params, 0)
            errors = [(s, s.write(address, params[2:])) for s in heard]
            self._refresh()
            if target == p.BROADCAST_ID:
                return Reply([])
            return Reply(
                [p.status_packet(s.spec.id, e) for s, e in errors if s.get("status_return_level") >= 2],
                self._delay(heard),
            )
        if inst == p.REBOOT:
            for s in heard:
                s.clear_hardware_error()
                s.set_present("torque_enable", 0)
            return Reply([] if target == p.BROADCAST_ID else [p.status_packet(target, 0)])
        if target == p.BROADCAST_ID:
            return Reply([])
        return Reply([p.status_packet(target, p.ERR_INSTRUCTION | heard[0].error_byte)])

    def _ping(self, s: EmulatedServo) -> bytes:
        data = s.get("model_number").to_bytes(2, "little") + bytes((s.get("firmware_version"),))
        return p.status_packet(s.spec.id, s.error_byte, data)

    def _sync(self, inst: int, params: bytes, now: float) -> Reply:
        if len(params) < 4:
            return Reply([])
        address, length = _u16(params, 0), _u16(params, 2)
        if inst == p.SYNC_WRITE:
            body = params[4:]
            ticked = address == self.bus.reg("goal_current").address
            for k in range(0, len(body) - length, length + 1):
                servo = self._hears(body[k], now)
                if servo is not None:
                    servo.write(address, body[k + 1 : k + 1 + length])
            if ticked:
                self._step()
            else:
                self._refresh()
            return Reply([])
        ids = list(params[4:])
        if inst == p.SYNC_READ:
            out, answered = [], []
            for servo_id in ids:
                servo = self._hears(servo_id, now)
                if servo is not None:
                    out.append(p.status_packet(servo_id, *servo.read(address, length)))
                    answered.append(servo)
            return Reply(out, self._delay(answered))
        # Fast Sync Read: the servos fill one packet in turn; a silent one ends it there.
        entries, answered = [], []
        for servo_id in ids:
            servo = self._hears(servo_id, now)
            if servo is None:
                break
            error, data = servo.read(address, length)
            entries.append((error, servo_id, data))
            answered.append(servo)
        if not entries:
            return Reply([])
        # The header promises every servo's part; a silent one ends the packet there.
        packet = p.fast_sync_reply(entries, size=1 + (length + 4) * len(ids))
        return Reply([packet], self._delay(answered), slot_size=length + 4)

    def _apply_faults(self, reply: Reply, instruction: int) -> Reply:
        f = self.faults
        hit, f.drop_replies = Faults.take(f.drop_replies)
        if hit:
            return Reply([])
        hit, f.slow_replies = Faults.take(f.slow_replies)
        delay = reply.delay + (f.slow_delay if hit else 0.0)
        packets = list(reply.packets)
        hit, f.corrupt_replies = Faults.take(f.corrupt_replies)
        if hit:
            if instruction == p.FAST_SYNC_READ and f.corrupt_slot is not None:
                packets[0] = _spoil_fast_slot(packets[0], f.corrupt_slot, reply.slot_size)
            else:
                last = bytearray(packets[-1])
                last[-1] ^= 0x5A
                packets[-1] = bytes(last)
        return Reply(packets, delay, reply.slot_size)


def _u16(data: bytes, offset: int) -> int:
    return data[offset] | (data[offset + 1] << 8)


def _spoil_fast_slot(packet: bytes, slot: int, slot_size: int) -> bytes:
    """Flip a CRC byte of servo ``slot``'s part ``[ERR ID data CRC]`` of a Fast Sync Read reply."""
    at = 8 + slot_size * slot + slot_size - 2
    out = bytearray(packet)
    if at < len(out):
        out[at] ^= 0x5A
    return bytes(out)
