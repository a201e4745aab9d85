"""Each src/ package's package.xml declares what its code imports (rosdep keys), and nothing stale.

An undeclared import works in the project venv (everything is installed there) and breaks a
rosdep install or a colcon workspace with only the declared dependencies: this test reads every
module's imports with ast. Imports guarded by `except ImportError` are optional and not required.
"""
import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / 'src'
PACKAGES = sorted(p.name for p in SRC.iterdir() if (p / 'package.xml').is_file())

# Declared although only imported optionally (a fallback covers its absence): ament_index_python
# is always there in a ROS install; the fallback serves the venv without ROS's setup scripts.
# Python module -> the rosdep key that provides it (rosdistro's rosdep/python.yaml and base.yaml).
# There is no key for `mcap` itself: `mcap-ros2-support` (a pip rule) is the one that brings mcap,
# and mcap brings lz4 and zstandard.
ROSDEP_KEYS = {
    'numpy': 'python3-numpy',
    'scipy': 'python3-scipy',
    'yaml': 'python3-yaml',
    'serial': 'python3-serial',
    'matplotlib': 'python3-matplotlib',
    'mcap': 'mcap-ros2-support',
    'lz4': 'mcap-ros2-support',
}
ROS_PACKAGES = {'rclpy', 'rcl_interfaces', 'ament_index_python', 'builtin_interfaces', 'std_msgs',
                'sensor_msgs', 'std_srvs', 'diagnostic_msgs', 'launch', 'launch_ros'}

# Declared run dependencies that no module imports, and why they are needed.
NOT_IMPORTED = {
    ('clover_bringup', 'clover_sim'): '`clover up --sim` starts python -m clover_sim.node',
    ('clover_bringup', 'clover_driver'): '`clover up` starts python -m clover_driver.node',
    ('clover_bringup', 'clover_analysis'): '`clover up` starts python -m clover_analysis.node',
    ('clover_msgs_py', 'std_msgs'): 'message definitions (std_msgs/Header) written into recordings',
}


def _optional(node: ast.AST, parents: dict) -> bool:
    """Inside a `try` whose handlers catch ImportError (or ModuleNotFoundError), or in such a
    handler: an optional import or its fallback."""
    while node in parents:
        child, node = node, parents[node]
        if isinstance(node, ast.ExceptHandler):
            child, node = node, parents[node]
        if isinstance(node, ast.Try) and (child in node.body or child in node.handlers):
            for h in node.handlers:
                names = [h.type] if not isinstance(h.type, ast.Tuple) else list(h.type.elts)
                if any(isinstance(n, ast.Name) and n.id in ('ImportError', 'ModuleNotFoundError')
                       for n in names):
                    return True
    return False


def imports_of(package: str, optional: bool = False) -> dict[str, str]:
    """{top-level module: first file that imports it} of one package's code: the required
    imports, or with `optional` the optional ones too."""
    found: dict[str, str] = {}
    # the package's modules and its launch files (share/<package>/launch: imported by ros2 launch)
    for path in sorted([*(SRC / package / package).rglob('*.py'), *(SRC / package / 'launch').glob('*.py')]):
        tree = ast.parse(path.read_text(), str(path))
        parents = {c: p for p in ast.walk(tree) for c in ast.iter_child_nodes(p)}
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                mods = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                mods = [node.module]
            else:
                continue
            if not optional and _optional(node, parents):
                continue
            for m in mods:
                top = m.split('.')[0]
                if top not in sys.stdlib_module_names and top != package:
                    found.setdefault(top, str(path.relative_to(SRC)))
    return found


def run_depends(package: str) -> set[str]:
    root = ET.parse(SRC / package / 'package.xml').getroot()
    return {e.text.strip() for tag in ('depend', 'exec_depend') for e in root.iter(tag)}


@pytest.mark.parametrize('package', PACKAGES)
def test_every_import_is_declared(package):
    declared = run_depends(package)
    missing = []
    for module, where in imports_of(package).items():
        if module in ROSDEP_KEYS:
            key = ROSDEP_KEYS[module]
        elif module in ROS_PACKAGES or module in PACKAGES:
            key = module
        else:
            pytest.fail(f'{where} imports {module!r}: add its rosdep key to ROSDEP_KEYS in this test')
        if key not in declared:
            missing.append(f'{key} (imported as {module} by {where})')
    assert not missing, f'{package}/package.xml lacks <exec_depend> for: ' + '; '.join(missing)


@pytest.mark.parametrize('package', PACKAGES)
def test_no_stale_dependency(package):
    used = {ROSDEP_KEYS.get(m, m) for m in imports_of(package, optional=True)}
    stale = sorted(d for d in run_depends(package) - used if (package, d) not in NOT_IMPORTED)
    assert not stale, f'{package}/package.xml declares {stale} but nothing imports them'


def test_the_package_graph_has_no_cycle():
    deps = {p: run_depends(p) & set(PACKAGES) for p in PACKAGES}
    done: set[str] = set()

    def visit(p: str, path: tuple[str, ...]) -> None:
        assert p not in path, 'dependency cycle: ' + ' -> '.join(path + (p,))
        if p not in done:
            for d in deps[p]:
                visit(d, path + (p,))
            done.add(p)
    for p in PACKAGES:
        visit(p, ())
