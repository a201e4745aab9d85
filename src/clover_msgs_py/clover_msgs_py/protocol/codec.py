"""Frame encoding and the streaming Deframer.

On the wire a frame is COBS(type | seq | payload | crc16_le) followed by one 0x00 delimiter.
The CRC is CRC-16/CCITT-FALSE (binascii.crc_hqx with init 0xFFFF) over type+seq+payload.
"""
from __future__ import annotations

import struct
from binascii import crc_hqx
from dataclasses import dataclass

from .cobs import cobs_decode, cobs_encode
from .errors import CobsError, CrcError, EncodeError, FrameError, LengthError, UnknownTypeError
from .messages import MESSAGE_TYPES, Message

DELIMITER = b'\x00'
HEADER_LEN = 2          # type, seq
CRC_LEN = 2
MAX_BODY_LEN = HEADER_LEN + max(cls.LAYOUT.size for cls in MESSAGE_TYPES.values()) + CRC_LEN
MAX_ENCODED_LEN = MAX_BODY_LEN + 1 + MAX_BODY_LEN // 254  # COBS adds 1 byte per 254


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF); check value 0x29B1 for b'123456789'."""
    return crc_hqx(data, 0xFFFF)


@dataclass(frozen=True)
class Frame:
    """A received message and the link-layer sequence number it came with."""
    seq: int
    message: Message


def encode(msg: Message, seq: int = 0) -> bytes:
    """The wire bytes of `msg` with sequence number `seq` (0-255), delimiter included."""
    if not 0 <= seq <= 0xFF:
        raise EncodeError(f'sequence number {seq} is not in 0..255')
    cls = type(msg)
    try:
        payload = cls.LAYOUT.pack(*[getattr(msg, name) for name in cls.FIELDS])
    except (struct.error, AttributeError) as exc:
        raise EncodeError(f'{cls.__name__}: {exc}') from None
    body = bytes((cls.TYPE, seq)) + payload
    return cobs_encode(body + crc16(body).to_bytes(2, 'little')) + DELIMITER


def decode_frame(block: bytes) -> Frame:
    """Decode one COBS block (no delimiter) into a Frame; raise a FrameError subclass if bad."""
    body = cobs_decode(block)
    if len(body) < HEADER_LEN + CRC_LEN:
        raise LengthError(f'runt frame of {len(body)} bytes')
    if crc16(body[:-CRC_LEN]) != int.from_bytes(body[-CRC_LEN:], 'little'):
        raise CrcError('CRC mismatch')
    cls = MESSAGE_TYPES.get(body[0])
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
