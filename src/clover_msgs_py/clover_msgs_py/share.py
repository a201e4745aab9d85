"""Where a package's installed share/ files are (configs, robot parameters, .msg definitions).

A sourced ROS workspace (colcon, or a full ROS install) names its prefixes in AMENT_PREFIX_PATH:
the ament index is asked first. The project venv sets no AMENT_PREFIX_PATH, and a sourced
workspace lists only its own packages, not the venv's message packages: then `<sys.prefix>/share`
is the fallback, where pip installs the data files.
"""
from __future__ import annotations

import sys
from pathlib import Path


def share_dirs(package: str) -> list[Path]:
    """The existing share/<package> directories, ament index first, then sys.prefix/share."""
    found: list[Path] = []
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
        try:
            found.append(Path(get_package_share_directory(package, print_warning=False)))
        except (PackageNotFoundError, ValueError, OSError):   # not indexed / no AMENT_PREFIX_PATH
            pass
    except ImportError:                                       # no ament_index_python: venv only
        pass
    found.append(Path(sys.prefix) / 'share' / package)
    unique: list[Path] = []
    for d in found:
        if d.is_dir() and d not in unique:
            unique.append(d)
    return unique


def share_file(package: str, *parts: str) -> Path | None:
    """The first existing share/<package>/<parts...> file, or None."""
    for d in share_dirs(package):
        path = d.joinpath(*parts)
        if path.is_file():
            return path
    return None


__all__ = ['share_dirs', 'share_file']
