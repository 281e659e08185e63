"""The emulated servo's access rules: EEPROM, read-only, indirect address, watchdog, shutdown."""

from retouch_console.backend.dynamixel import protocol as p
from retouch_console.backend.emulator.control_table import WATCHDOG_UNIT, EmulatedServo


def servo(bus, k=0):
    return EmulatedServo(bus.servos[k], bus)


def test_fresh_servo_reports_its_model_and_config(bus):
    s = servo(bus, 1)
    assert s.get("model_number") == bus.servos[1].model_number
    assert s.get("id") == bus.servos[1].id
    assert s.get("operating_mode") == bus.operating_mode["position"]
    assert not s.torque_on


def test_eeprom_only_with_torque_off(bus):
    s = servo(bus)
    mode = bus.reg("operating_mode").address
    assert s.write(mode, bytes([bus.operating_mode["current"]])) == 0
    s.write(bus.reg("torque_enable").address, b"\x01")
    assert s.write(mode, bytes([bus.operating_mode["position"]])) == p.ERR_ACCESS
    assert s.mode == bus.operating_mode["current"]


def test_read_only_registers_refuse_writes(bus):
    s = servo(bus)
    assert s.write(bus.reg("present_position").address, b"\x00\x00\x00\x00") == p.ERR_ACCESS
    assert s.write(bus.reg("model_number").address, b"\x00") == p.ERR_ACCESS


def test_indirect_data_reads_the_mapped_register(bus):
    s = servo(bus)
    s.set_present("present_temperature", 47)
    base = bus.reg("indirect_address").address
    temperature = bus.reg("present_temperature").address
    assert s.write(base, temperature.to_bytes(2, "little")) == 0
    assert s.read(bus.reg("indirect_data").address, 1) == (0, bytes([47]))


def test_watchdog_trips_when_the_host_falls_silent(bus):
    s = servo(bus)
    s.heard(0.0)
    s.write(bus.reg("bus_watchdog").address, b"\x02")
    s.write(bus.reg("torque_enable").address, b"\x01")
    s.check_watchdog(2 * WATCHDOG_UNIT * 0.9)
    assert not s.watchdog_tripped
    s.check_watchdog(2 * WATCHDOG_UNIT * 1.1)
    assert s.watchdog_tripped
    goal = bus.reg("goal_current").address
    assert s.write(goal, b"\x10\x00") == p.ERR_ACCESS  # goals are read-only after the trip
    assert s.write(bus.reg("bus_watchdog").address, b"\x00") == 0
    assert s.write(goal, b"\x10\x00") == 0


def test_shutdown_error_switches_torque_off_and_sets_the_alert_bit(bus):
    s = servo(bus)
    s.write(bus.reg("torque_enable").address, b"\x01")
    s.raise_hardware_error(0x20)  # overload: in Shutdown by default
    assert not s.torque_on
    assert s.read(bus.reg("present_position").address, 4)[0] == p.ERR_ALERT
    assert s.write(bus.reg("torque_enable").address, b"\x01") & 0x7F == p.ERR_RESULT_FAIL


def test_goal_current_beyond_the_limit_is_refused(bus):
    s = servo(bus)
    limit = s.get("current_limit")
    assert s.write(bus.reg("goal_current").address, (limit + 1).to_bytes(2, "little")) == p.ERR_DATA_LIMIT
