"""The root of the CLOVER stack's typed exception hierarchy.

Every package derives its errors from these two, so the `clover` CLI can tell a user's bad
input (exit status 2, one line, no traceback) from an operation that failed (exit status 1).
"""


class CloverError(Exception):
    """Any error the CLOVER stack raises on purpose; its message is meant for the user."""


class InputError(CloverError):
    """The caller's input is wrong (bad parameter, unphysical value, unreadable file...)."""


class OperationError(CloverError):
    """A well-formed request that could not be carried out (link down, timeout, robot faulted...)."""
