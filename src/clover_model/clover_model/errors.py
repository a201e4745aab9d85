"""Typed errors of the dynamical model; the `clover` CLI maps InputError to exit 2, others to 1."""
from clover_msgs_py.errors import CloverError, InputError


class ModelError(CloverError):
    """Any error raised on purpose by the dynamical model."""


class ParameterError(ModelError, InputError):
    """A parameter set is wrong: missing, unknown, non-finite or out-of-range value, bad file."""


class NoDecompressionError(ModelError, InputError):
    """The linkage cannot start decompressing from theta0 (slack band, or torque below friction)."""


class NoTakeoffError(ModelError, InputError):
    """The linkage decompressed but the ground reaction never reached zero (it stalled or locked)."""


class FitError(ModelError, InputError):
    """No friction coefficient reproduces the requested time of flight."""


class IntegrationError(ModelError):
    """The ODE solver failed on a well-formed problem."""


class OutputError(ModelError, InputError):
    """An output file (e.g. a --plot path) cannot be written."""
