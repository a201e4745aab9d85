"""Where the bringup configuration files are: installed share/ first, then the source tree."""
from __future__ import annotations

import sys
from pathlib import Path

from clover_msgs_py.errors import InputError


def config_path(name: str) -> Path:
    """Path of config/<name> of clover_bringup (installed with the package, or in src/)."""
    for base in (Path(sys.prefix) / 'share' / 'clover_bringup' / 'config',
                 Path(__file__).resolve().parents[1] / 'config'):
        path = base / name
        if path.is_file():
            return path
    raise InputError(f'bringup config {name} not found (is clover_bringup installed?)')
