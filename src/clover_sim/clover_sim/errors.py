"""Typed errors of the virtual robot; InputError ones make `clover sim` exit 2 with one line."""
from clover_msgs_py.errors import CloverError, InputError, OperationError


class SimError(CloverError):
    """Any error the virtual robot raises on purpose."""


class SimInputError(SimError, InputError):
    """A bad option or configuration value of the virtual robot."""


class TransportError(SimError, OperationError):
    """The pty, symlink or socket the robot serves on could not be set up."""


class SimProcessError(SimError, OperationError):
    """A `clover sim` subprocess (clover_sim.testing.SimProcess) failed to start or died."""
