"""Hypothesis strategies for valid CLOVER wire messages, derived from each type's struct layout."""
import struct

from hypothesis import strategies as st

from clover_msgs_py.protocol import MESSAGE_TYPES

_INT_RANGES = {
    'B': (0, 0xFF), 'b': (-0x80, 0x7F), 'H': (0, 0xFFFF), 'h': (-0x8000, 0x7FFF),
    'I': (0, 0xFFFFFFFF), 'i': (-0x80000000, 0x7FFFFFFF), 'Q': (0, 2**64 - 1),
}


def _f32(x: float) -> float:
    return struct.unpack('<f', struct.pack('<f', x))[0]


def _codes(layout: struct.Struct) -> list[str]:
    codes, count = [], ''
    for ch in layout.format.lstrip('<'):
        if ch.isdigit():
            count += ch
        else:
            codes += [ch] * int(count or 1)
            count = ''
    return codes


def _field(code: str):
    if code == 'f':
        return st.floats(width=32, allow_nan=False, allow_infinity=False).map(_f32)
    lo, hi = _INT_RANGES[code]
    return st.integers(lo, hi)


def message_of(cls):
    """A strategy for messages of class `cls` with every field in its wire range."""
    return st.builds(cls, *[_field(c) for c in _codes(cls.LAYOUT)])


any_message = st.one_of([message_of(cls) for cls in MESSAGE_TYPES.values()])
