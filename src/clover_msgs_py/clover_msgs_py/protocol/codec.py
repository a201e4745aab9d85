"""Frame encoding and the streaming Deframer (protocol v2, docs/protocol.md).

On the wire a frame is COBS(type | seq | payload | crc32_le) followed by one 0x00 delimiter.
The CRC is CRC-32/ISO-HDLC (binascii.crc32) over type+seq+payload, 4 bytes little-endian.
Only HELLO and HELLO_REPLY are also accepted in the protocol-1 framing (CRC-16/CCITT-FALSE,
2-byte trailer), so that peers of the two versions can refuse each other at the handshake; the
body length tells the framings apart (payloads are fixed) and every Frame says which it came in.
"""
from __future__ import annotations

import struct
from binascii import crc32, crc_hqx
from dataclasses import dataclass

from .cobs import cobs_decode, cobs_encode
from .errors import CobsError, CrcError, EncodeError, FrameError, LengthError, UnknownTypeError
from .messages import MESSAGE_TYPES, PROTOCOL_VERSION, Message, MsgType

DELIMITER = b'\x00'
HEADER_LEN = 2          # type, seq
FRAMING_V1 = 1          # CRC-16 trailer: protocol 1, only HELLO / HELLO_REPLY are understood
FRAMING_V2 = PROTOCOL_VERSION
CRC_LEN = 4
CRC_LEN_V1 = 2
HANDSHAKE_TYPES = frozenset((int(MsgType.HELLO), int(MsgType.HELLO_REPLY)))
MAX_BODY_LEN = HEADER_LEN + max(cls.LAYOUT.size for cls in MESSAGE_TYPES.values()) + CRC_LEN
MAX_ENCODED_LEN = MAX_BODY_LEN + 1 + MAX_BODY_LEN // 254  # COBS adds 1 byte per 254


def crc32_iso_hdlc(data: bytes) -> int:
    """CRC-32/ISO-HDLC (the zlib / Ethernet CRC); check value 0xCBF43926 for b'123456789'."""
    return crc32(data)


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) of protocol 1; check value 0x29B1."""
    return crc_hqx(data, 0xFFFF)


@dataclass(frozen=True)
class Frame:
    """A received message, the link-layer sequence number and the framing it came in."""
    seq: int
    message: Message
    framing: int = FRAMING_V2


def encode(msg: Message, seq: int = 0, framing: int = FRAMING_V2) -> bytes:
    """The wire bytes of `msg` with sequence number `seq` (0-255), delimiter included.

    `framing` FRAMING_V1 (CRC-16) exists only for HELLO / HELLO_REPLY: the cross-version
    handshake; every other message is v2-framed.
    """
    if not 0 <= seq <= 0xFF:
        raise EncodeError(f'sequence number {seq} is not in 0..255')
    cls = type(msg)
    if framing not in (FRAMING_V1, FRAMING_V2):
        raise EncodeError(f'unknown framing {framing}')
    if framing == FRAMING_V1 and int(cls.TYPE) not in HANDSHAKE_TYPES:
        raise EncodeError(f'{cls.__name__} has no protocol-1 framing (only HELLO, HELLO_REPLY)')
    try:
        payload = cls.LAYOUT.pack(*[getattr(msg, name) for name in cls.FIELDS])
    except (struct.error, AttributeError) as exc:
        raise EncodeError(f'{cls.__name__}: {exc}') from None
    body = bytes((cls.TYPE, seq)) + payload
    if framing == FRAMING_V1:
        return cobs_encode(body + crc16(body).to_bytes(CRC_LEN_V1, 'little')) + DELIMITER
    return cobs_encode(body + crc32(body).to_bytes(CRC_LEN, 'little')) + DELIMITER


def decode_frame(block: bytes) -> Frame:
    """Decode one COBS block (no delimiter) into a Frame; raise a FrameError subclass if bad."""
    body = cobs_decode(block)
    if len(body) < HEADER_LEN + CRC_LEN_V1:
        raise LengthError(f'runt frame of {len(body)} bytes')
    cls = MESSAGE_TYPES.get(body[0])
    if (cls is not None and body[0] in HANDSHAKE_TYPES
            and len(body) == HEADER_LEN + cls.LAYOUT.size + CRC_LEN_V1):
        if crc16(body[:-CRC_LEN_V1]) != int.from_bytes(body[-CRC_LEN_V1:], 'little'):
            raise CrcError('CRC mismatch (protocol-1 framing)')
        return Frame(body[1], cls(*cls.LAYOUT.unpack(body[HEADER_LEN:-CRC_LEN_V1])), FRAMING_V1)
    if len(body) < HEADER_LEN + CRC_LEN:
        raise LengthError(f'runt frame of {len(body)} bytes')
    if crc32(body[:-CRC_LEN]) != int.from_bytes(body[-CRC_LEN:], 'little'):
        raise CrcError('CRC mismatch')
    if cls is None:
        raise UnknownTypeError(f'unknown message type 0x{body[0]:02X}')
    payload = body[HEADER_LEN:-CRC_LEN]
    if len(payload) != cls.LAYOUT.size:
        raise LengthError(f'{cls.__name__} payload of {len(payload)} bytes, expected {cls.LAYOUT.size}')
    return Frame(body[1], cls(*cls.LAYOUT.unpack(payload)))


@dataclass
class DeframerStats:
    """What a Deframer saw; every discarded block is counted under exactly one reason."""
    bytes_in: int = 0
    frames_ok: int = 0
    crc_errors: int = 0
    bad_lengths: int = 0
    unknown_types: int = 0
    cobs_errors: int = 0
    overflows: int = 0          # more than MAX_ENCODED_LEN bytes without a delimiter
    resyncs: int = 0            # times bytes were thrown away up to the next delimiter
    bytes_discarded: int = 0
    lost_frames: int = 0        # gaps in the sender's sequence numbers

    @property
    def frames_rejected(self) -> int:
        """Blocks that ended in a delimiter but were not a valid frame."""
        return self.crc_errors + self.bad_lengths + self.unknown_types + self.cobs_errors


class Deframer:
    """Turns arbitrary byte chunks into Frames; never raises on garbage, counts what it drops."""

    def __init__(self) -> None:
        self._pending = bytearray()
        self._overflowed = False     # dropping bytes until the next delimiter
        self._last_seq: int | None = None
        self.stats = DeframerStats()

    def feed(self, chunk: bytes) -> list[Frame]:
        """Consume `chunk`; return the frames it completed, in order."""
        stats = self.stats
        stats.bytes_in += len(chunk)
        if 0 not in chunk:
            self._hold(chunk)
            return []
        blocks = chunk.split(DELIMITER)
        tail = blocks.pop()
        frames: list[Frame] = []
        for i, block in enumerate(blocks):
            if i == 0 and (self._pending or self._overflowed):
                if self._overflowed:
                    stats.bytes_discarded += len(block) + 1
                    self._overflowed = False
                    continue
                block = bytes(self._pending) + block
                self._pending.clear()
            if not block:
                continue   # back-to-back delimiters are idle fill, not errors
            if len(block) > MAX_ENCODED_LEN:
                self._count_overflow(len(block) + 1)
                continue
            try:
                frame = decode_frame(block)
            except FrameError as exc:
                self._count_reject(exc, len(block) + 1)
                continue
            self._track_seq(frame.seq)
            stats.frames_ok += 1
            frames.append(frame)
        self._pending.clear()
        self._hold(tail)
        return frames

    def reset(self) -> None:
        """Forget partial input and sequence state (after a reconnect); keep the counters."""
        self._pending.clear()
        self._overflowed = False
        self._last_seq = None

    def _hold(self, data: bytes) -> None:
        """Keep an unterminated tail, switching to overflow mode if it is longer than any frame."""
        if self._overflowed:
            self.stats.bytes_discarded += len(data)
            return
        self._pending += data
        if len(self._pending) > MAX_ENCODED_LEN:
            self._count_overflow(len(self._pending))
            self._pending.clear()
            self._overflowed = True

    def _count_overflow(self, n_bytes: int) -> None:
        self.stats.overflows += 1
        self.stats.resyncs += 1
        self.stats.bytes_discarded += n_bytes

    def _count_reject(self, exc: FrameError, n_bytes: int) -> None:
        stats = self.stats
        if isinstance(exc, CrcError):
            stats.crc_errors += 1
        elif isinstance(exc, UnknownTypeError):
            stats.unknown_types += 1
        elif isinstance(exc, CobsError):
            stats.cobs_errors += 1
        else:
            stats.bad_lengths += 1
        stats.resyncs += 1
        stats.bytes_discarded += n_bytes

    def _track_seq(self, seq: int) -> None:
        if self._last_seq is not None:
            gap = (seq - self._last_seq - 1) & 0xFF
            if gap != 0xFF:              # 0xFF is a repeat of the same seq, not a gap
                self.stats.lost_frames += gap
        self._last_seq = seq
