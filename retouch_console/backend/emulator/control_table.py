"""One emulated servo's control table: bytes, access rules, indirect addressing, bus watchdog.

The rules a torque-mode driver runs into are kept: EEPROM (below ``eeprom_end``) is writable
only with torque off; read-only ranges refuse writes; a tripped Bus Watchdog (host silent for
longer than its value × 20 ms) stops the motor and makes Goal registers read-only until the
watchdog is written 0; a hardware error whose bit is in Shutdown switches torque off and keeps
it off. Indirect Data n reads and writes the address stored in Indirect Address n.
"""

from __future__ import annotations

import time

from retouch_console.backend.dynamixel import protocol as p
from retouch_console.backend.dynamixel.settings import BusSettings, ServoSpec

WATCHDOG_UNIT = 0.020  # s per Bus Watchdog unit (X-series)
WATCHDOG_TRIPPED = 0xFF  # Bus Watchdog reads -1 after it fired


class EmulatedServo:
    """The registers and state of one servo. Times are ``time.monotonic()`` seconds."""

    def __init__(self, spec: ServoSpec, bus: BusSettings) -> None:
        self.spec, self.bus = spec, bus
        e = bus.emulator
        self.table = bytearray(e.table_size)
        self.last_heard = time.monotonic()
        self._set("model_number", spec.model_number)
        self._set("firmware_version", e.firmware_version)
        self._set("id", spec.id)
        self._set("return_delay_time", bus.return_delay_time)
        self._set("operating_mode", bus.operating_mode["position"])
        self._set(
            "current_limit", int(round(min(spec.current_limit / bus.current_unit, spec.current_limit_max)))
        )
        self._set("status_return_level", bus.status_return_level)
        self._set("present_input_voltage", int(round(e.input_voltage / bus.voltage_unit)))
        self._set("present_temperature", e.temperature)
        self.table[self._shutdown_address()] = e.shutdown

    def _shutdown_address(self) -> int:
        # Shutdown sits just below Torque Enable on X-series servos.
        return self.bus.reg("torque_enable").address - 1

    # ------------------------------------------------------------------ raw register access

    def _set(self, name: str, value: int) -> None:
        reg = self.bus.reg(name)
        self.table[reg.address : reg.address + reg.size] = int(value).to_bytes(
            reg.size, "little", signed=value < 0
        )

    def get(self, name: str, signed: bool = False) -> int:
        reg = self.bus.reg(name)
        return int.from_bytes(self.table[reg.address : reg.address + reg.size], "little", signed=signed)

    def set_present(self, name: str, value: int) -> None:
        """Physics writes a present value (bypassing the host's access rules)."""
        self._set(name, int(value))

    def _resolve(self, address: int) -> int:
        """Indirect Data n -> the address held in Indirect Address n; others unchanged."""
        data = self.bus.reg("indirect_data").address
        if data <= address < data + self.bus.indirect_count:
            k = address - data
            base = self.bus.reg("indirect_address").address + 2 * k
            return self.table[base] | (self.table[base + 1] << 8)
        return address

    # ------------------------------------------------------------------ state

    @property
    def torque_on(self) -> bool:
        return self.get("torque_enable") == 1

    @property
    def mode(self) -> int:
        return self.get("operating_mode")

    @property
    def hardware_error(self) -> int:
        return self.get("hardware_error_status")

    @property
    def watchdog_tripped(self) -> bool:
        return self.get("bus_watchdog") == WATCHDOG_TRIPPED

    @property
    def error_byte(self) -> int:
        """Status packets carry the alert bit while Hardware Error Status is non-zero."""
        return p.ERR_ALERT if self.hardware_error else 0

    def heard(self, now: float) -> None:
        """An instruction reached this servo at ``now`` [s] (resets the watchdog's clock)."""
        self.check_watchdog(now)
        self.last_heard = now

    def check_watchdog(self, now: float) -> None:
        value = self.get("bus_watchdog")
        if value in (0, WATCHDOG_TRIPPED) or not self.torque_on:
            return
        if now - self.last_heard > value * WATCHDOG_UNIT:
            self.table[self.bus.reg("bus_watchdog").address] = WATCHDOG_TRIPPED

    @property
    def shut_down(self) -> bool:
        """A hardware error whose bit is in Shutdown is set: torque is off and stays off."""
        return bool(self.hardware_error & self.table[self._shutdown_address()])

    def raise_hardware_error(self, bits: int) -> None:
        """Set Hardware Error Status bits; bits in Shutdown switch torque off and keep it off."""
        self._set("hardware_error_status", self.hardware_error | bits)
        if bits & self.table[self._shutdown_address()]:
            self._set("torque_enable", 0)

    def clear_hardware_error(self) -> None:
        """What a reboot does: clear the error (torque stays off)."""
        self._set("hardware_error_status", 0)

    # ------------------------------------------------------------------ host access

    def read(self, address: int, length: int) -> tuple[int, bytes]:
        """(error byte, data) for a read of ``length`` bytes from ``address``."""
        if address < 0 or length < 1 or address + length > len(self.table):
            return p.ERR_DATA_LENGTH | self.error_byte, b""
        data = bytes(self.table[self._resolve(a)] for a in range(address, address + length))
        return self.error_byte, data

    def write(self, address: int, data: bytes) -> int:
        """Write ``data`` at ``address``; returns the status error byte (0 = done)."""
        if address < 0 or not data or address + len(data) > len(self.table):
            return p.ERR_DATA_LENGTH | self.error_byte
        targets = [self._resolve(a) for a in range(address, address + len(data))]
        torque = self.bus.reg("torque_enable").address
        watchdog = self.bus.reg("bus_watchdog").address
        goals = {
            a
            for name in ("goal_current", "goal_position")
            for a in range(self.bus.reg(name).address, self.bus.reg(name).address + self.bus.reg(name).size)
        }
        for a in targets:
            if any(lo <= a < hi for lo, hi in self.bus.emulator.read_only):
                return p.ERR_ACCESS | self.error_byte
            if a < self.bus.emulator.eeprom_end and self.torque_on:
                return p.ERR_ACCESS | self.error_byte
            if a in goals and self.watchdog_tripped:
                return p.ERR_ACCESS | self.error_byte
        if torque in targets and data[targets.index(torque)] == 1:
            if self.shut_down:
                return p.ERR_RESULT_FAIL | self.error_byte
        if watchdog in targets and data[targets.index(watchdog)] not in (0,) and self.watchdog_tripped:
            return p.ERR_ACCESS | self.error_byte  # clear it with 0 first
        goal_reg = self.bus.reg("goal_current")
        if targets[0] == goal_reg.address and len(data) >= goal_reg.size:
            goal = int.from_bytes(data[: goal_reg.size], "little", signed=True)
            if abs(goal) > self.get("current_limit"):
                return p.ERR_DATA_LIMIT | self.error_byte
        for a, b in zip(targets, data):
            self.table[a] = b
        return self.error_byte
