"""Typed errors of the analysis package, rooted in clover_msgs_py.errors (exit 2 / exit 1).

A recording without a jump is not an error (issue 11): `clover analyze` reports no jumps, exit 0.
"""
from clover_msgs_py.errors import CloverError, InputError


class AnalysisError(CloverError):
    """Any error the jump analysis raises on purpose."""


class AnalysisInputError(AnalysisError, InputError):
    """Samples, parameters or a recording the analysis cannot use (exit status 2)."""


class NoImuTopicError(AnalysisInputError):
    """A recording without a sensor_msgs/Imu topic (or without the one asked for)."""

