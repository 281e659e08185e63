"""Dynamixel Protocol 2.0 codec: CRC-16, byte stuffing, instruction and status packets, the
Fast Sync Read reply, a streaming packet parser, and wire times from packet sizes.

Packet: ``FF FF FD 00 | ID | LEN_L LEN_H | INST | params | CRC_L CRC_H`` with LEN = bytes
after LEN (instruction, parameters, CRC) after stuffing. Status packets have INST 0x55 and an
error byte first in their parameters. Byte stuffing: inside INST..params, after every
``FF FF FD`` an extra ``FD`` is sent. CRC-16: polynomial 0x8005, initial 0, no reflection, no
final XOR, over everything before the CRC as sent.

Fast Sync Read (0x8A) answers with one packet of ID 0xFE laid out ``[ERR ID data CRC]`` per
servo, each CRC the running CRC of every byte before it (earlier CRCs included), so the last
one is the packet's own CRC. Those replies are not byte-stuffed (the SDK reads them raw).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

HEADER = bytes((0xFF, 0xFF, 0xFD, 0x00))
BROADCAST_ID = 0xFE
STATUS = 0x55

PING, READ, WRITE, REG_WRITE, ACTION, FACTORY_RESET, REBOOT, CLEAR = (
    0x01,
    0x02,
    0x03,
    0x04,
    0x05,
    0x06,
    0x08,
    0x10,
)
SYNC_READ, SYNC_WRITE, FAST_SYNC_READ = 0x82, 0x83, 0x8A
BULK_READ, BULK_WRITE, FAST_BULK_READ = 0x92, 0x93, 0x9A

INSTRUCTION_NAMES = {
    PING: "ping",
    READ: "read",
    WRITE: "write",
    REG_WRITE: "reg_write",
    ACTION: "action",
    FACTORY_RESET: "factory_reset",
    REBOOT: "reboot",
    CLEAR: "clear",
    SYNC_READ: "sync_read",
    SYNC_WRITE: "sync_write",
    FAST_SYNC_READ: "fast_sync_read",
    BULK_READ: "bulk_read",
    BULK_WRITE: "bulk_write",
    FAST_BULK_READ: "fast_bulk_read",
}

# Status error byte: bit 7 = hardware alert; low bits = the instruction's error number.
ERR_ALERT = 0x80
ERR_RESULT_FAIL, ERR_INSTRUCTION, ERR_CRC, ERR_DATA_RANGE, ERR_DATA_LENGTH, ERR_DATA_LIMIT, ERR_ACCESS = (
    1,
    2,
    3,
    4,
    5,
    6,
    7,
)


def _crc_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


CRC_TABLE = _crc_table()


def crc16(data: bytes | Sequence[int], crc: int = 0) -> int:
    """CRC-16 (poly 0x8005, MSB first, init ``crc``) of ``data``; pass a previous CRC to continue."""
    table = CRC_TABLE
    for b in data:
        crc = ((crc << 8) ^ table[((crc >> 8) ^ b) & 0xFF]) & 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    """Insert an ``FD`` after every ``FF FF FD`` in ``body`` (the INST..params part)."""
    if b"\xff\xff\xfd" not in body:
        return body
    out = bytearray()
    for b in body:
        out.append(b)
        if b == 0xFD and len(out) >= 3 and out[-3] == 0xFF and out[-2] == 0xFF:
            out.append(0xFD)
    return bytes(out)


def unstuff(body: bytes) -> bytes:
    """Remove the ``FD`` that follows every ``FF FF FD`` in ``body`` (inverse of :func:`stuff`)."""
    if b"\xff\xff\xfd\xfd" not in body:
        return body
    out = bytearray()
    i = 0
    while i < len(body):
        out.append(body[i])
        if body[i] == 0xFD and len(out) >= 3 and out[-3] == 0xFF and out[-2] == 0xFF:
            if i + 1 < len(body) and body[i + 1] == 0xFD:
                i += 1
        i += 1
    return bytes(out)


def _packet(servo_id: int, body: bytes) -> bytes:
    body = stuff(body)
    length = len(body) + 2
    head = HEADER + bytes((servo_id & 0xFF, length & 0xFF, length >> 8))
    crc = crc16(body, crc16(head))
    return head + body + bytes((crc & 0xFF, crc >> 8))


def instruction_packet(servo_id: int, instruction: int, params: bytes = b"") -> bytes:
    """An instruction packet (stuffed, with CRC)."""
    return _packet(servo_id, bytes((instruction,)) + bytes(params))


def status_packet(servo_id: int, error: int, params: bytes = b"") -> bytes:
    """A status packet: INST 0x55, error byte, then parameters (stuffed, with CRC)."""
    return _packet(servo_id, bytes((STATUS, error & 0xFF)) + bytes(params))


def fast_sync_reply(entries: Sequence[tuple[int, int, bytes]], size: int | None = None) -> bytes:
    """The Fast Sync Read reply for ``entries`` = [(error, id, data)] in the requested order.

    size: the LEN the header declares (None = these entries'); a reply cut short by a silent
    servo declares every requested servo's part and ends early.
    """
    if size is None:
        size = 1 + sum(4 + len(data) for _, _, data in entries)
    out = bytearray(HEADER + bytes((BROADCAST_ID, size & 0xFF, size >> 8, STATUS)))
    crc = crc16(out)
    for error, servo_id, data in entries:
        segment = bytes((error & 0xFF, servo_id & 0xFF)) + bytes(data)
        crc = crc16(segment, crc)
        out += segment + bytes((crc & 0xFF, crc >> 8))
        crc = crc16(out[-2:], crc)
    return bytes(out)


class CorruptReply(Exception):
    """A reply that does not parse; ``slot`` is the index of the first bad servo (or None)."""

    def __init__(self, reason: str, slot: int | None = None) -> None:
        super().__init__(reason)
        self.reason, self.slot = reason, slot


def parse_fast_sync_reply(raw: Sequence[int], ids: Sequence[int], length: int) -> list[tuple[int, bytes]]:
    """Split a Fast Sync Read reply into [(error, data)] per ID, checking every running CRC.

    raw: the whole packet as received; ids: the requested IDs in order; length: data bytes per
    servo. Raises :class:`CorruptReply` naming the first servo slot that is missing or bad.
    """
    raw = bytes(raw)
    if len(raw) < 8 or raw[:4] != HEADER or raw[4] != BROADCAST_ID or raw[7] != STATUS:
        raise CorruptReply("no Fast Sync Read status header", 0)
    out: list[tuple[int, bytes]] = []
    crc = crc16(raw[:8])
    offset = 8
    step = length + 4
    for slot, servo_id in enumerate(ids):
        segment = raw[offset : offset + step]
        if len(segment) < step:
            raise CorruptReply(f"reply ends before ID {servo_id}", slot)
        if segment[1] != servo_id:
            raise CorruptReply(f"ID {segment[1]} where ID {servo_id} was expected", slot)
        crc = crc16(segment[: 2 + length], crc)
        if segment[2 + length] | (segment[3 + length] << 8) != crc:
            raise CorruptReply(f"CRC mismatch in ID {servo_id}'s part", slot)
        crc = crc16(segment[2 + length :], crc)
        out.append((segment[0], bytes(segment[2 : 2 + length])))
        offset += step
    declared = raw[5] | (raw[6] << 8)
    if declared != 1 + step * len(ids) or len(raw) != offset:
        raise CorruptReply(f"reply length {declared} does not match {len(ids)} servos", None)
    return out


def good_fast_slots(raw: Sequence[int], ids: Sequence[int], length: int) -> int:
    """How many leading servo parts of a (possibly truncated) Fast Sync Read reply are intact."""
    try:
        parse_fast_sync_reply(raw, ids, length)
    except CorruptReply as exc:
        return exc.slot if exc.slot is not None else len(ids)
    return len(ids)


@dataclass(frozen=True)
class Packet:
    """A parsed packet. For a status packet ``error`` is its error byte and ``params`` follow it."""

    id: int
    instruction: int
    params: bytes
    error: int | None = None


class PacketParser:
    """Reassembles packets from a byte stream (instructions on the emulator's side).

    :meth:`feed` returns the complete packets found so far; bytes before a header are skipped,
    and a packet whose CRC fails is dropped and counted in ``crc_errors``.
    """

    def __init__(self, max_length: int = 1024) -> None:
        self.buffer = bytearray()
        self.max_length = max_length
        self.crc_errors = 0
        self.skipped = 0

    def feed(self, data: bytes) -> list[Packet]:
        self.buffer += data
        packets: list[Packet] = []
        while True:
            start = self.buffer.find(HEADER[:3])
            if start < 0:
                keep = 2 if self.buffer.endswith(b"\xff\xff") else 1 if self.buffer.endswith(b"\xff") else 0
                self.skipped += len(self.buffer) - keep
                del self.buffer[: len(self.buffer) - keep]
                return packets
            if start:
                self.skipped += start
                del self.buffer[:start]
            if len(self.buffer) < 7:
                return packets
            length = self.buffer[5] | (self.buffer[6] << 8)
            if self.buffer[3] != 0x00 or length < 3 or length > self.max_length:
                self.skipped += 1
                del self.buffer[:1]
                continue
            total = 7 + length
            if len(self.buffer) < total:
                return packets
            raw = bytes(self.buffer[:total])
            del self.buffer[:total]
            if crc16(raw[:-2]) != raw[-2] | (raw[-1] << 8):
                self.crc_errors += 1
                continue
            body = unstuff(raw[7:-2])
            if body[0] == STATUS:
                packets.append(Packet(raw[4], STATUS, body[2:], body[1] if len(body) > 1 else 0))
            else:
                packets.append(Packet(raw[4], body[0], body[1:]))


# ------------------------------------------------------------------------------------- sizes


def sync_read_bytes(n_servos: int, length: int) -> tuple[int, int]:
    """(instruction bytes, reply bytes) of a Sync Read of ``length`` bytes from n servos."""
    return 14 + n_servos, n_servos * (11 + length)


def fast_sync_read_bytes(n_servos: int, length: int) -> tuple[int, int]:
    """(instruction bytes, reply bytes) of a Fast Sync Read of ``length`` bytes from n servos."""
    return 14 + n_servos, 8 + n_servos * (4 + length)


def sync_write_bytes(n_servos: int, length: int) -> int:
    """Bytes of a Sync Write of ``length`` bytes to n servos (no reply)."""
    return 14 + n_servos * (1 + length)


def wire_time(n_bytes: int, baudrate: int) -> float:
    """Time [s] to send n bytes at ``baudrate`` [bit/s] with 8N1 framing (10 bits per byte)."""
    return n_bytes * 10.0 / baudrate


# Hardware Error Status (address 70) bits of X-series servos.
HARDWARE_ERROR_BITS = {
    0x01: "input voltage",
    0x04: "overheating",
    0x08: "motor encoder",
    0x10: "electrical shock",
    0x20: "overload",
}


def hardware_error_text(bits: int) -> str:
    """'overload, overheating' for Hardware Error Status ``bits`` (unknown bits in hex)."""
    names = [name for bit, name in HARDWARE_ERROR_BITS.items() if bits & bit]
    rest = bits & ~sum(HARDWARE_ERROR_BITS)
    if rest:
        names.append(f"0x{rest:02x}")
    return ", ".join(names) or "none"
