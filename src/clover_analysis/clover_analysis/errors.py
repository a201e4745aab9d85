"""Typed errors of the analysis package, rooted in clover_msgs_py.errors (exit 2 / exit 1)."""
from clover_msgs_py.errors import CloverError, InputError, OperationError


class AnalysisError(CloverError):
    """Any error the jump analysis raises on purpose."""


class AnalysisInputError(AnalysisError, InputError):
    """Samples, parameters or a recording the analysis cannot use (exit status 2)."""


class NoImuTopicError(AnalysisInputError):
    """A recording without a sensor_msgs/Imu topic (or without the one asked for)."""


class NoJumpError(AnalysisError, OperationError):
    """A well-formed recording in which no jump was found (exit status 1)."""
