"""Consistent Overhead Byte Stuffing (Cheshire & Baker, 1999): frames contain no 0x00 byte.

Written here because no COBS package is among the stack's dependencies; 40 lines, tested
against the paper's examples and by round-trip property tests.
"""
from .errors import CobsError


def cobs_encode(data: bytes) -> bytes:
    """Encode `data` so that the result has no zero byte (overhead: 1 byte per 254)."""
    out = bytearray()
    for block in data.split(b'\x00'):
        # Each zero-delimited block is written as runs of at most 254 non-zero bytes.
        while len(block) >= 254:
            out.append(0xFF)
            out += block[:254]
            block = block[254:]
        out.append(len(block) + 1)
        out += block
    return bytes(out)


def cobs_decode(data: bytes) -> bytes:
    """Decode one COBS block (without its 0x00 delimiter); raise CobsError if it is invalid."""
    out = bytearray()
    i, n = 0, len(data)
    while i < n:
        code = data[i]
        if code == 0:
            raise CobsError('zero byte inside a COBS frame')
        end = i + code
        if end > n:
            raise CobsError('COBS block runs past the end of the frame (truncated)')
        block = data[i + 1:end]
        if 0 in block:
            raise CobsError('zero byte inside a COBS frame')
        out += block
        i = end
        if code != 0xFF and i < n:
            out.append(0)
    return bytes(out)
