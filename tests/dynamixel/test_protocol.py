"""Protocol 2.0 codec: the spec's test vectors, CRC and stuffing against the SDK, Fast Sync Read."""

import dynamixel_sdk as sdk
import pytest
from hypothesis import given
from hypothesis import strategies as st

from retouch_console.backend.dynamixel import protocol as p

SDK = sdk.PacketHandler(2.0)


def test_spec_vectors():
    assert p.instruction_packet(1, p.PING) == bytes.fromhex("FF FF FD 00 01 03 00 01 19 4E")
    sync_read = p.instruction_packet(p.BROADCAST_ID, p.SYNC_READ, bytes.fromhex("84 00 04 00 01 02"))
    assert sync_read == bytes.fromhex("FF FF FD 00 FE 09 00 82 84 00 04 00 01 02 CE FA")
    reply = p.status_packet(1, 0, bytes.fromhex("A6 00 00 00"))
    assert reply == bytes.fromhex("FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0")


@given(st.binary(max_size=200))
def test_crc_matches_the_sdk(data):
    assert p.crc16(data) == SDK.updateCRC(0, list(data), len(data))


@given(st.binary(max_size=60), st.binary(max_size=60))
def test_crc_continues(a, b):
    assert p.crc16(b, p.crc16(a)) == p.crc16(a + b)


@given(st.lists(st.sampled_from([0xFF, 0xFD, 0x00, 0x01]), max_size=40).map(bytes))
def test_stuffing_round_trip_and_matches_the_sdk(params):
    packet = p.instruction_packet(3, p.WRITE, params)
    body = packet[7:-2]
    assert b"\xff\xff\xfd" not in p.unstuff(body) or p.stuff(p.unstuff(body)) == body
    assert p.unstuff(body) == bytes((p.WRITE,)) + params
    # the SDK builds the same bytes for the same packet
    raw = [
        0xFF,
        0xFF,
        0xFD,
        0x00,
        3,
        (len(params) + 3) & 0xFF,
        (len(params) + 3) >> 8,
        p.WRITE,
        *params,
        0,
        0,
    ]
    assert bytes(SDK.addStuffing(raw))[:-2] == packet[:-2]


def test_stuffing_inserts_fd_after_the_header_pattern():
    assert p.stuff(b"\x03\xff\xff\xfd\x01") == b"\x03\xff\xff\xfd\xfd\x01"
    assert p.unstuff(b"\x03\xff\xff\xfd\xfd\x01") == b"\x03\xff\xff\xfd\x01"


def test_parser_finds_packets_in_noise_and_drops_bad_crc():
    good = p.instruction_packet(2, p.READ, bytes((132, 0, 4, 0)))
    bad = bytearray(p.instruction_packet(3, p.PING))
    bad[-1] ^= 1
    parser = p.PacketParser()
    stream = b"\x00\xff\x12" + bytes(bad) + good
    packets = parser.feed(stream[:9]) + parser.feed(stream[9:])
    assert [(k.id, k.instruction, k.params) for k in packets] == [(2, p.READ, bytes((132, 0, 4, 0)))]
    assert parser.crc_errors == 1


def test_fast_sync_reply_round_trip_and_running_crc():
    entries = [(0, 2, b"\x01\x02\x03"), (p.ERR_ALERT, 3, b"\xff\xff\xfd"), (0, 4, b"\x00\x00\x00")]
    raw = p.fast_sync_reply(entries)
    assert len(raw) == sum(p.fast_sync_read_bytes(3, 3)) - (14 + 3)
    assert p.parse_fast_sync_reply(raw, [2, 3, 4], 3) == [(e, d) for e, _, d in entries]
    # the last servo's CRC is the packet's CRC, as the SDK checks it
    assert SDK.updateCRC(0, list(raw[:-2]), len(raw) - 2) == raw[-2] | raw[-1] << 8


@pytest.mark.parametrize("slot", [0, 1, 2])
def test_fast_sync_reply_names_the_bad_part(slot):
    raw = bytearray(p.fast_sync_reply([(0, i, b"\x10\x20") for i in (2, 3, 4)]))
    raw[8 + 6 * slot + 4] ^= 0x40  # a CRC byte of that servo's part
    with pytest.raises(p.CorruptReply) as caught:
        p.parse_fast_sync_reply(bytes(raw), [2, 3, 4], 2)
    assert caught.value.slot == slot


def test_truncated_fast_reply_counts_the_good_parts():
    raw = p.fast_sync_reply([(0, i, b"\x10\x20") for i in (2, 3, 4)])
    assert p.good_fast_slots(raw[: 8 + 6 * 2 - 1], [2, 3, 4], 2) == 1
    assert p.good_fast_slots(raw, [2, 3, 4], 2) == 3


def test_wire_time_of_a_tick_at_3_mbps():
    read = sum(p.fast_sync_read_bytes(8, 10))
    write = p.sync_write_bytes(8, 2)
    assert (read, write) == (142, 38)
    assert p.wire_time(read + write, 3_000_000) == pytest.approx(0.6e-3)
    assert sum(p.sync_read_bytes(8, 10)) == 190


def test_hardware_error_text():
    assert p.hardware_error_text(0x24) == "overheating, overload"
    assert p.hardware_error_text(0) == "none"
