"""One serial bus (one U2D2 per arm) on the ``dynamixel-sdk``: open, tune, and the transactions.

The SDK's own packet handler builds, sends and receives every packet; this layer adds what a
500 Hz torque loop needs and the SDK leaves out:

- the SDK's reply timeout follows the USB adapter's real latency timer (the SDK hard-codes
  ``LATENCY_TIMER = 16`` ms, which makes a missing servo cost ≈ 34 ms);
- sync reads keep each servo's status error byte (bit 7 = hardware alert), which the SDK's
  ``GroupSyncRead`` drops, and say which servo failed;
- Fast Sync Read replies are split here, checking every servo's running CRC (the SDK checks only
  the last) and that the IDs come in the order asked;
- the SDK busy-polls the port while it waits for a reply; reads here sleep in ``select()``
  until bytes arrive instead, so a core is not spun for nothing;
- a transaction cut short (Ctrl-C inside the SDK) leaves the port marked busy; the safe-stop
  path clears that first;
- a port that fails (the adapter pulled out of its USB socket: pyserial and termios raise their
  own errors from inside the SDK) is closed and raises :class:`HardwareError` saying so, as any
  other bus fault; nothing more is sent on it.

Every transaction is counted (``reads``, ``writes``, ``bytes_sent``) so a tick's cost can be checked.
"""

from __future__ import annotations

import select
import struct
import termios
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import dynamixel_sdk as sdk
from dynamixel_sdk import port_handler as sdk_port

from retouch_console.backend.dynamixel import protocol as p
from retouch_console.backend.dynamixel.settings import BusSettings, Register
from retouch_console.errors import HardwareError

READ_WAIT_S = 0.0005  # s: longest sleep while waiting for reply bytes (the SDK re-checks its timeout)
#: What the SDK's port calls raise when the port itself fails (pyserial's SerialException is an
#: OSError; flushing a vanished terminal raises termios.error).
PORT_ERRORS = (OSError, termios.error)

RESULT_NAMES = {
    sdk.COMM_SUCCESS: "success",
    sdk.COMM_PORT_BUSY: "port busy",
    sdk.COMM_TX_FAIL: "send failed",
    sdk.COMM_RX_FAIL: "receive failed",
    sdk.COMM_TX_ERROR: "bad instruction",
    sdk.COMM_RX_WAITING: "reply incomplete",
    sdk.COMM_RX_TIMEOUT: "no reply",
    sdk.COMM_RX_CORRUPT: "corrupt reply",
    sdk.COMM_NOT_AVAILABLE: "not available",
}


@dataclass
class SyncReadResult:
    """A (fast) sync read. data/errors per ID that answered well; failed = first bad ID or None."""

    data: dict[int, bytes] = field(default_factory=dict)
    errors: dict[int, int] = field(default_factory=dict)
    failed: int | None = None
    reason: str = ""

    @property
    def ok(self) -> bool:
        return self.failed is None and not self.reason


class DynamixelBus:
    """The port of one arm. latency_timer_ms: the SDK's per-reply latency allowance [ms]; owner:
    the arm's name, for messages ('follower')."""

    def __init__(
        self, port_name: str, bus: BusSettings, latency_timer_ms: float | None = None, owner: str = ""
    ) -> None:
        self.port_name = port_name
        self.owner = owner
        self.bus = bus
        self.latency_timer_ms = float(bus.latency_timer_ms if latency_timer_ms is None else latency_timer_ms)
        self.port = sdk.PortHandler(port_name)
        self.packet = sdk.PacketHandler(bus.protocol)
        self.reads = 0
        self.writes = 0
        self.bytes_sent = 0
        self.low_latency = False
        self.is_open = False

    # ------------------------------------------------------------------ port

    def open(self) -> None:
        """Open the port at the configured baud rate and set the SDK's latency allowance."""
        # The SDK reads this module value for every reply timeout it computes.
        sdk_port.LATENCY_TIMER = self.latency_timer_ms
        self._write_port, self._read_port = self.port.writePort, self.port.readPort
        self._clear_port = self.port.clearPort
        self.port.writePort, self.port.readPort = self._counted_write, self._waiting_read
        self.port.clearPort = self._guarded_clear
        try:
            opened = self.port.openPort()
        except Exception as exc:  # pyserial raises its own SerialException (an OSError subclass or not)
            raise HardwareError(f"cannot open {self.port_name}: {_serial_message(exc)}") from None
        if not opened or not self.port.setBaudRate(self.bus.baudrate):
            raise HardwareError(f"cannot set {self.port_name} to {self.bus.baudrate} bit/s")
        try:
            self.port.ser.set_low_latency_mode(True)
            self.low_latency = True
        except (ValueError, OSError, AttributeError, NotImplementedError):
            # A pseudo-terminal (the emulator) and some adapters refuse; the latency timer check
            # says whether the adapter is fast enough.
            self.low_latency = False
        self.is_open = True

    def close(self) -> None:
        if self.is_open:
            try:
                self.port.closePort()
            finally:
                self.is_open = False

    def _lost(self, exc: Exception) -> HardwareError:
        """The port failed under a transaction: close it (nothing more can be sent) and say so."""
        self.is_open = False
        try:
            self.port.ser.close()
        except Exception:  # closing a vanished device may fail too; it is gone either way
            pass
        # termios.error carries (errno, text), an OSError its strerror: say the text
        text = exc.args[1] if isinstance(exc, termios.error) and len(exc.args) == 2 else None
        text = text or getattr(exc, "strerror", None) or _serial_message(exc)
        who = f"{self.owner}: " if self.owner else ""
        return HardwareError(
            f"{who}the port {self.port_name} failed ({text}): the adapter was unplugged "
            "or lost power; the servos stop themselves by their bus watchdog"
        )

    def _counted_write(self, packet) -> int:
        try:
            written = self._write_port(packet)
        except PORT_ERRORS as exc:
            raise self._lost(exc) from None
        self.bytes_sent += written or 0
        return written

    def _guarded_clear(self) -> None:
        try:
            self._clear_port()
        except PORT_ERRORS as exc:
            raise self._lost(exc) from None

    def _waiting_read(self, length: int) -> bytes:
        # The SDK polls without waiting, spinning a core while a reply is on its way; sleeping
        # in select() until bytes arrive (or briefly) costs no latency and frees the CPU.
        try:
            data = self._read_port(length)
            if not data:
                try:
                    select.select([self.port.ser.fd], [], [], READ_WAIT_S)
                except (AttributeError, OSError, ValueError, TypeError):
                    return data
                data = self._read_port(length)
        except PORT_ERRORS as exc:
            raise self._lost(exc) from None
        return data

    def release(self) -> None:
        """Forget a transaction cut short (the SDK then refuses every packet as 'port busy')."""
        self.port.is_using = False

    def reply_timeout_ms(self, reply_bytes: int) -> float:
        """Wait for ``reply_bytes`` [ms]: their wire time, the adapter latency, a margin."""
        wire = p.wire_time(reply_bytes, self.bus.baudrate) * 1e3
        return wire + self.latency_timer_ms + self.bus.reply_timeout_ms

    # ------------------------------------------------------------------ single servo

    def ping(self, servo_id: int) -> tuple[int | None, str]:
        """(model number, '') or (None, why)."""
        self.reads += 1
        model, result, error = self.packet.ping(self.port, servo_id)
        if result != sdk.COMM_SUCCESS:
            return None, RESULT_NAMES.get(result, str(result))
        return model, ""

    def read(self, servo_id: int, reg: Register, signed: bool = False) -> int:
        """Read one register of one servo, or raise HardwareError naming it."""
        self.reads += 1
        data, result, error = self.packet.readTxRx(self.port, servo_id, reg.address, reg.size)
        if result != sdk.COMM_SUCCESS:
            raise HardwareError(
                f"{self.bus.name(servo_id)} on {self.port_name}: reading address {reg.address} failed "
                f"({RESULT_NAMES.get(result, result)})"
            )
        if error & ~p.ERR_ALERT:
            raise HardwareError(
                f"{self.bus.name(servo_id)}: reading address {reg.address} refused "
                f"({self.packet.getRxPacketError(error)})"
            )
        return int.from_bytes(bytes(data[: reg.size]), "little", signed=signed)

    def write(self, servo_id: int, reg: Register, value: int) -> None:
        """Write one register of one servo and wait for its status, or raise HardwareError."""
        self.writes += 1
        data = int(value).to_bytes(reg.size, "little", signed=value < 0)
        result, error = self.packet.writeTxRx(self.port, servo_id, reg.address, reg.size, list(data))
        if result != sdk.COMM_SUCCESS:
            raise HardwareError(
                f"{self.bus.name(servo_id)} on {self.port_name}: writing address {reg.address} failed "
                f"({RESULT_NAMES.get(result, result)})"
            )
        if error & ~p.ERR_ALERT:
            raise HardwareError(
                f"{self.bus.name(servo_id)}: writing {value} to address {reg.address} refused "
                f"({self.packet.getRxPacketError(error)})"
            )

    # ------------------------------------------------------------------ group transactions

    def sync_write(self, reg: Register, values: Mapping[int, int]) -> bool:
        """One Sync Write of ``reg`` to every ID in ``values`` (no reply). False if not sent."""
        self.writes += 1
        params: list[int] = []
        for servo_id, value in values.items():
            params.append(servo_id)
            params.extend(int(value).to_bytes(reg.size, "little", signed=value < 0))
        result = self.packet.syncWriteTxOnly(self.port, reg.address, reg.size, params, len(params))
        return result == sdk.COMM_SUCCESS

    def sync_read(self, address: int, length: int, ids: Sequence[int], fast: bool) -> SyncReadResult:
        """One (Fast) Sync Read of ``length`` bytes at ``address`` from ``ids``, error bytes kept."""
        self.reads += 1
        ids = list(ids)
        out = SyncReadResult()
        result = self.packet.syncReadTx(self.port, address, length, ids, len(ids), fast)
        if result != sdk.COMM_SUCCESS:
            self.release()
            out.failed, out.reason = ids[0], RESULT_NAMES.get(result, str(result))
            return out
        if fast:
            reply_bytes = p.fast_sync_read_bytes(len(ids), length)[1]
            self.port.setPacketTimeoutMillis(self.reply_timeout_ms(reply_bytes))
            raw, result = self.packet.rxPacket(self.port, True)
            if result == sdk.COMM_SUCCESS:
                try:
                    for servo_id, (error, data) in zip(ids, p.parse_fast_sync_reply(raw, ids, length)):
                        out.data[servo_id], out.errors[servo_id] = data, error
                    return out
                except p.CorruptReply as exc:
                    out.reason = exc.reason
                    out.failed = ids[exc.slot] if exc.slot is not None and exc.slot < len(ids) else None
                    return out
            if not raw:
                out.reason = RESULT_NAMES.get(result, str(result))  # nobody answered
                return out
            good = p.good_fast_slots(raw, ids, length)
            out.failed = ids[min(good, len(ids) - 1)]
            # intact up to a missing part: that servo is silent; else the bytes were spoilt
            cut = len(raw) == 8 + (length + 4) * good
            out.reason = RESULT_NAMES[sdk.COMM_RX_TIMEOUT] if cut else RESULT_NAMES.get(result, str(result))
            return out
        reply_bytes = p.sync_read_bytes(len(ids), length)[1]
        self.port.setPacketTimeoutMillis(self.reply_timeout_ms(reply_bytes))
        for servo_id in ids:
            data, result, error = self.packet.readRx(self.port, servo_id, length)
            if result != sdk.COMM_SUCCESS:
                out.failed, out.reason = servo_id, RESULT_NAMES.get(result, str(result))
                return out
            out.data[servo_id], out.errors[servo_id] = bytes(data), error
        return out


PRESENT = struct.Struct("<hii")  # Present Current (2, signed), Velocity (4), Position (4)


def _serial_message(exc: Exception) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]
