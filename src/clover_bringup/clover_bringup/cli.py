"""The `clover` operator CLI: one argparse program whose subcommands come from every package.

Each package registers its subcommands through the `clover.commands` entry-point group: the
entry point names a function `register(subparsers)` that adds one or more parsers, each with
`set_defaults(func=handler)`. A handler returns the exit status (0 ok, 1 failed, 3 partial: a
damaged recording read as far as it is readable, clover_msgs_py.bag.EXIT_PARTIAL); raising
`InputError` exits 2 and any other `CloverError` exits 1, each with a one-line message.
"""
from __future__ import annotations

import argparse
import os
import sys
from importlib.metadata import entry_points
from typing import Sequence

from clover_msgs_py.errors import CloverError, InputError

ENTRY_POINT_GROUP = 'clover.commands'


def build_parser() -> argparse.ArgumentParser:
    """Assemble the top-level parser from every installed package's registered subcommands."""
    parser = argparse.ArgumentParser(
        prog='clover',
        description='CLOVER jumping-robot stack: model, virtual robot, driver, analysis, operator commands.',
        epilog='exit status: 0 done, 1 failed, 2 bad input, 3 partial (a damaged recording was '
               'read as far as it is readable; what was lost is on stderr)')
    subparsers = parser.add_subparsers(dest='command', metavar='COMMAND', required=True)
    for ep in sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
        try:
            register = ep.load()
        except Exception as exc:   # noqa: BLE001 - one broken package must not take the CLI down
            print(f'clover: the {ep.name!r} commands are unavailable: {type(exc).__name__}: {exc}',
                  file=sys.stderr)
            continue
        register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one `clover` subcommand; returns (and exits with) its status."""
    # DDS stays on loopback unless the user chose otherwise (a two-host lab sets SUBNET).
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        status = args.func(args)
    except InputError as exc:
        print(f'clover {args.command}: error: {exc}', file=sys.stderr)
        return 2
    except CloverError as exc:
        print(f'clover {args.command}: {exc}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f'clover {args.command}: interrupted', file=sys.stderr)
        return 130
    return int(status or 0)


if __name__ == '__main__':
    sys.exit(main())
