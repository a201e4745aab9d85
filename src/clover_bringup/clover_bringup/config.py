"""Where the bringup configuration files are: installed share/ first, then the source tree."""
from __future__ import annotations

from pathlib import Path

from clover_msgs_py.errors import InputError
from clover_msgs_py.share import share_file


def config_path(name: str) -> Path:
    """Path of config/<name> of clover_bringup (installed with the package, or in src/)."""
    path = share_file('clover_bringup', 'config', name)
    if path is not None:
        return path
    path = Path(__file__).resolve().parents[1] / 'config' / name
    if path.is_file():
        return path
    raise InputError(f'bringup config {name} not found (is clover_bringup installed?)')
