"""ROS parameters from a config dataclass's settings (clover_msgs_py.settings): declared once each.

`declare` gives every setting a ParameterDescriptor (description, FloatingPointRange /
IntegerRange, read_only unless runtime), refuses an old name given as an override (YAML or
`-p`) with the new one, and builds the validated dataclass from the values. rclpy then enforces
the ranges and read_only on every later set; `clover param describe` shows them.
"""
from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException, ParameterException

from ..errors import CloverError
from ..settings import Setting, from_ros, renamed, renamed_reason, settings, to_ros


def descriptor(name: str, s: Setting) -> ParameterDescriptor:
    """The ParameterDescriptor of one setting."""
    d = ParameterDescriptor(name=name, description=s.text(), read_only=not s.runtime)
    bounds = s.ros_range()
    if bounds is not None:
        if s.kind is int:
            d.integer_range = [IntegerRange(from_value=int(bounds[0]), to_value=int(bounds[1]), step=1)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(bounds[0]),
                                                         to_value=float(bounds[1]), step=0.0)]
    return d


def declare(node, cls, error: type[CloverError]):
    """Declare every setting of `cls` on `node` and return `cls(**values)`; raises `error`."""
    given = set(getattr(node, '_parameter_overrides', {}))    # rclpy keeps no public list of them
    for old, new in renamed(cls).items():
        if old in given:
            raise error(renamed_reason(old, new))
    values = {}
    for name, (s, default) in settings(cls).items():
        try:
            p = node.declare_parameter(name, to_ros(s, default), descriptor(name, s))
        except (ParameterException, InvalidParameterTypeException, InvalidParameterValueException) as exc:
            raise error(f'parameter {name!r}: {exc}') from None
        values[name] = from_ros(s, p.value)
    return cls(**values)
