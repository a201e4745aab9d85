"""The pure cores (protocol, model, virtual-robot firmware, detector, link) import no rclpy."""
import subprocess
import sys

import pytest

pytestmark = pytest.mark.fast

PURE = ['clover_msgs_py.protocol', 'clover_msgs_py.contract.names', 'clover_msgs_py.contract.report',
        'clover_model', 'clover_sim.firmware', 'clover_sim.imu_synth', 'clover_sim.faults',
        'clover_sim.server', 'clover_analysis.detector', 'clover_driver.clock',
        'clover_driver.robot_link', 'clover_driver.health', 'clover_driver.session',
        'clover_driver.link_process', 'clover_sim.serve_process', 'clover_sim.synth_recording',
        'clover_msgs_py.cli']

PROBE = '''
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name == "rclpy" or name.startswith("rclpy."):
            raise ImportError("rclpy imported by a pure core")
sys.meta_path.insert(0, Block())
import importlib
for name in sys.argv[1:]:
    importlib.import_module(name)
print("ok")
'''


def test_pure_cores_import_without_rclpy():
    r = subprocess.run([sys.executable, '-c', PROBE, *PURE], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == 'ok', r.stderr[-2000:]


def test_the_probe_catches_an_rclpy_import():
    r = subprocess.run([sys.executable, '-c', PROBE, 'clover_driver.node'], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode != 0 and 'rclpy imported by a pure core' in r.stderr


def test_the_running_stacks_modules_do_not_load_scipy_signal():
    """The virtual robot's serving path and the detector run without scipy.signal (~1.4 s, ~75 MiB:
    clover_model.biquad replaces it there). Here, not in clover_model's own tests: it imports the
    packages above clover_model, which `colcon test --packages-select clover_model` does not build."""
    code = ('import sys; import clover_sim.sim_cli, clover_analysis.detector.edges; '
            'print("scipy.signal" in sys.modules)')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == 'False'
