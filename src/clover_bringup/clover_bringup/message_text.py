"""A ROS message as plain JSON-ready data (no rosidl_runtime_py here): for `clover echo`."""
from __future__ import annotations

import math


def message_to_dict(msg):
    """Nested dict of a message's fields; arrays as lists, bytes as ints, NaN as None."""
    if hasattr(msg, 'get_fields_and_field_types'):
        return {name: message_to_dict(getattr(msg, name)) for name in msg.get_fields_and_field_types()}
    if isinstance(msg, (bytes, bytearray)):
        return list(msg)
    if isinstance(msg, (list, tuple)) or type(msg).__name__ == 'ndarray' or hasattr(msg, 'typecode'):
        return [message_to_dict(x) for x in msg]
    if isinstance(msg, float) and math.isnan(msg):
        return None
    if hasattr(msg, 'item'):           # numpy scalar
        return msg.item()
    return msg
