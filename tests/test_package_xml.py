"""Each src/ package's package.xml declares what its code imports (rosdep keys), and nothing stale;
the same for its tests (src/<package>/test: <test_depend>, which `colcon test` reads).

An undeclared import works in the project venv (everything is installed there) and breaks a
rosdep install or a colcon workspace with only the declared dependencies: this test reads every
module's imports with ast. Imports guarded by `except ImportError` are optional and not required.
"""
import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

pytestmark = pytest.mark.fast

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
    'argcomplete': 'python3-argcomplete',   # clover's bash completion (ros2cli uses it too)
    # test-only: pytest, hypothesis and rosbags (a pip rule), the independent reader of our bags
    'pytest': 'python3-pytest',
    'hypothesis': 'python3-hypothesis',
    'rosbags': 'python3-rosbags-pip',
}
ROS_PACKAGES = {'rclpy', 'rcl_interfaces', 'ament_index_python', 'builtin_interfaces', 'std_msgs',
                'sensor_msgs', 'std_srvs', 'diagnostic_msgs', 'rosgraph_msgs', 'launch', 'launch_ros',
                'geometry_msgs', 'tf2_msgs'}   # tf2_msgs: from its sources here (scripts/build-tf2-msgs)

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


def _imports(paths, package: str, optional: bool, local: frozenset = frozenset()) -> dict[str, str]:
    """{top-level module: first file that imports it} of these files (required imports, or with
    `optional` the optional ones too), less the standard library, `package` and `local` modules."""
    found: dict[str, str] = {}
    for path in sorted(paths):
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
                if top not in sys.stdlib_module_names and top != package and top not in local:
                    found.setdefault(top, str(path.relative_to(SRC)))
    return found


def imports_of(package: str, optional: bool = False) -> dict[str, str]:
    """The imports of one package's code: its modules and its launch files (share/<package>/launch:
    imported by ros2 launch)."""
    return _imports([*(SRC / package / package).rglob('*.py'), *(SRC / package / 'launch').glob('*.py')],
                    package, optional)


def imports_of_tests(package: str) -> dict[str, str]:
    """The imports of one package's own tests (src/<package>/test), less their helper modules there."""
    files = sorted((SRC / package / 'test').glob('*.py'))
    return _imports(files, package, optional=True, local=frozenset(f.stem for f in files))


def run_depends(package: str) -> set[str]:
    return _depends(package, 'depend', 'exec_depend')


def declared_test_depends(package: str) -> set[str]:
    return _depends(package, 'test_depend')


def _depends(package: str, *tags: str) -> set[str]:
    root = ET.parse(SRC / package / 'package.xml').getroot()
    return {e.text.strip() for tag in tags for e in root.iter(tag)}


def _key(module: str, where: str) -> str:
    if module in ROSDEP_KEYS:
        return ROSDEP_KEYS[module]
    if module in ROS_PACKAGES or module in PACKAGES:
        return module
    pytest.fail(f'{where} imports {module!r}: add its rosdep key to ROSDEP_KEYS in this test')


@pytest.mark.parametrize('package', PACKAGES)
def test_every_import_is_declared(package):
    declared = run_depends(package)
    missing = []
    for module, where in imports_of(package).items():
        key = _key(module, where)
        if key not in declared:
            missing.append(f'{key} (imported as {module} by {where})')
    assert not missing, f'{package}/package.xml lacks <exec_depend> for: ' + '; '.join(missing)


@pytest.mark.parametrize('package', PACKAGES)
def test_no_stale_dependency(package):
    used = {ROSDEP_KEYS.get(m, m) for m in imports_of(package, optional=True)}
    stale = sorted(d for d in run_depends(package) - used if (package, d) not in NOT_IMPORTED)
    assert not stale, f'{package}/package.xml declares {stale} but nothing imports them'


@pytest.mark.parametrize('package', PACKAGES)
def test_every_test_import_is_declared(package):
    """What the package's tests import beyond its run dependencies is a <test_depend> (a lower
    package used as a test peer, e.g. the virtual robot for the driver's link tests)."""
    declared = run_depends(package) | declared_test_depends(package)
    missing = sorted(f'{_key(m, where)} (imported as {m} by {where})'
                     for m, where in imports_of_tests(package).items() if _key(m, where) not in declared)
    assert not missing, f'{package}/package.xml lacks <test_depend> for: ' + '; '.join(missing)


@pytest.mark.parametrize('package', PACKAGES)
def test_no_stale_test_dependency(package):
    """Every <test_depend> is imported by the tests, except python3-pytest, which colcon test needs
    to run them at all; and no test_depend repeats a run dependency."""
    used = {ROSDEP_KEYS.get(m, m) for m in imports_of_tests(package)}
    stale = sorted(declared_test_depends(package) - used - {'python3-pytest'})
    assert not stale, f'{package}/package.xml declares <test_depend> {stale} but no test imports them'
    assert 'python3-pytest' in declared_test_depends(package)
    assert not declared_test_depends(package) & run_depends(package)


def test_package_test_modules_have_unique_names():
    """src/<package>/test has no __init__.py (colcon test imports its files by name, like ROS
    packages' tests): two packages' test modules of the same name would collide in one pytest run."""
    seen: dict[str, str] = {}
    for path in sorted(SRC.glob('*/test/*.py')):
        if path.name == 'conftest.py':
            continue
        where = str(path.relative_to(SRC))
        assert path.stem not in seen, f'{where} and {seen[path.stem]} share a module name'
        seen[path.stem] = where
    assert not list(SRC.glob('*/test/__init__.py'))


def test_the_package_graph_has_no_cycle():
    """Nor with the test dependencies: colcon test orders the packages by those too."""
    deps = {p: (run_depends(p) | declared_test_depends(p)) & set(PACKAGES) for p in PACKAGES}
    done: set[str] = set()

    def visit(p: str, path: tuple[str, ...]) -> None:
        assert p not in path, 'dependency cycle: ' + ' -> '.join(path + (p,))
        if p not in done:
            for d in deps[p]:
                visit(d, path + (p,))
            done.add(p)
    for p in PACKAGES:
        visit(p, ())
