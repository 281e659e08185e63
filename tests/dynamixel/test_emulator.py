"""The bus emulator through the unchanged dynamixel-sdk on a pseudo-terminal."""

import dynamixel_sdk as sdk
import numpy as np
import pytest
from conftest import LATENCY_MS, POSE
from dynamixel_sdk import port_handler

from retouch_console.backend.dynamixel import conversions as cv


@pytest.fixture
def port(pty):
    port_handler.LATENCY_TIMER = LATENCY_MS
    port = sdk.PortHandler(pty.port)
    assert port.openPort() and port.setBaudRate(3_000_000)
    yield port
    port.closePort()


PH = sdk.PacketHandler(2.0)


def test_ping_answers_every_configured_servo_with_its_model(port, bus):
    for s in bus.servos:
        assert PH.ping(port, s.id)[:2] == (s.model_number, sdk.COMM_SUCCESS)
    assert PH.ping(port, 42)[1] == sdk.COMM_RX_TIMEOUT


def test_read_write_with_byte_stuffing(port, bus, emulator):
    servo = bus.servos[2].id
    goal = bus.reg("goal_position").address
    value = 0x00FDFFFF  # little-endian FF FF FD 00: stuffed in both directions
    assert PH.write4ByteTxRx(port, servo, goal, value) == (sdk.COMM_SUCCESS, 0)
    assert emulator.servos[servo].get("goal_position") == value
    assert PH.read4ByteTxRx(port, servo, goal) == (value, sdk.COMM_SUCCESS, 0)
    assert emulator.counts["write"] == 1 and emulator.counts["read"] == 1


def test_sync_read_and_fast_sync_read_return_the_present_state(port, bus, emulator):
    group = sdk.GroupSyncRead(port, PH, bus.reg("present_current").address, 10)
    for i in bus.ids:
        group.addParam(i)
    expected = cv.angle_to_ticks(emulator.physics.arm.angle, bus)
    for read in (group.txRxPacket, group.fastSyncRead):
        assert read() == sdk.COMM_SUCCESS
        got = [group.getData(i, bus.reg("present_position").address, 4) for i in bus.ids]
        assert np.array_equal(got, expected)
    assert emulator.counts["sync_read"] == 1 and emulator.counts["fast_sync_read"] == 1


def test_goal_current_drives_the_mujoco_arm(port, bus, emulator):
    """Torque on in current mode: goal current × K_t is the joint torque; the arm moves its way."""
    reg = bus.reg
    for i in bus.ids:
        PH.write1ByteTxRx(port, i, reg("operating_mode").address, bus.operating_mode["current"])
        PH.write1ByteTxRx(port, i, reg("torque_enable").address, 1)
    start = emulator.physics.arm.angle
    units = np.zeros(bus.n, dtype=int)
    units[0] = 300  # shoulder pan: a vertical axis, gravity-free
    writer = sdk.GroupSyncWrite(port, PH, reg("goal_current").address, 2)
    for i, u in zip(bus.ids, units):
        writer.addParam(i, list(int(u).to_bytes(2, "little", signed=True)))
    for _ in range(10):
        assert writer.txPacket() == sdk.COMM_SUCCESS
    PH.ping(port, bus.ids[0])  # writes have no reply: a round trip makes sure they were served
    assert emulator.physics.steps == 10  # each Goal Current sync write is one host tick
    np.testing.assert_allclose(emulator.physics.torque[0], 300 * bus.current_unit * bus.torque_constants[0])
    assert emulator.physics.arm.angle[0] > start[0] + 1e-3
    current = PH.read2ByteTxRx(port, bus.ids[0], reg("present_current").address)[0]
    assert current == 300


def test_position_mode_holds_the_arm_against_gravity(port, bus, emulator):
    reg = bus.reg
    for i, ticks in zip(bus.ids, cv.angle_to_ticks(POSE, bus)):
        PH.write4ByteTxRx(port, i, reg("goal_position").address, int(ticks))
        PH.write1ByteTxRx(port, i, reg("torque_enable").address, 1)
    emulator.advance(0.5)
    np.testing.assert_allclose(emulator.physics.arm.angle, POSE, atol=0.01)
    # the holding current carries the arm's weight at the shoulder tilt
    assert abs(emulator.ordered[1].get("present_current", signed=True)) > 10


def test_faults_dropped_corrupt_silent_slow(port, bus, emulator):
    servo = bus.ids[0]
    emulator.inject(drop_replies=1)
    assert PH.ping(port, servo)[1] == sdk.COMM_RX_TIMEOUT
    assert PH.ping(port, servo)[1] == sdk.COMM_SUCCESS
    emulator.inject(corrupt_replies=1)
    assert PH.ping(port, servo)[1] == sdk.COMM_RX_CORRUPT
    emulator.inject(silent={servo})
    assert PH.ping(port, servo)[1] == sdk.COMM_RX_TIMEOUT
    assert PH.ping(port, bus.ids[1])[1] == sdk.COMM_SUCCESS
    emulator.clear_faults()
    emulator.inject(slow_delay=0.01, slow_replies=1)
    assert PH.ping(port, servo)[1] == sdk.COMM_SUCCESS  # late, but within the allowance


def test_hardware_error_sets_the_alert_bit_in_replies(port, bus, emulator):
    emulator.hardware_error(bus.ids[3], 0x04)
    model, result, error = PH.ping(port, bus.ids[3])
    assert result == sdk.COMM_SUCCESS and error & 0x80
    assert PH.read1ByteTxRx(port, bus.ids[3], bus.reg("hardware_error_status").address)[0] == 0x04
