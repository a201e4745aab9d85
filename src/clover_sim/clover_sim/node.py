"""ROS node `clover_sim`: the virtual robot's server plus sim/truth and the sim/redock service.

The server itself runs in a child process (clover_sim.serve_process): its timing never waits for
this process's rclpy threads and interpreter lock."""
from __future__ import annotations

import sys

import rclpy
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from std_srvs.srv import Trigger

from clover_msgs_py.contract import names, qos
from clover_msgs_py.contract.convert import report_status
from clover_msgs_py.contract.parameters import declare
from clover_msgs_py.contract.readiness import ReadinessReporter
from clover_msgs_py.contract.stopping import spin_until, stop_on_signals
from clover_msgs_py.errors import CloverError

from .config import SimConfig, namespace
from .errors import SimInputError
from .serve_process import ServeProcess
from .truth import EXTRA_KEYS, JumpTruth


class SimNode(Node):
    """Runs SimServer in its serving process; publishes each jump's truth, offers the manual re-dock."""

    def __init__(self) -> None:
        super().__init__(names.SIM_NODE, namespace=names.NAMESPACE)
        # one parameter per SimConfig setting, with its descriptor (the `clover sim` options' names)
        self.config = declare(self, SimConfig, SimInputError)
        args = namespace(self.config)
        self.truth_pub = self.create_publisher(DiagnosticStatus, names.SIM_TRUTH, qos.EVENTS)
        self.server = ServeProcess(args, on_truth=self._publish_truth,
                                   log=lambda text: self.get_logger().info(text))
        path = self.server.start()
        self.create_service(Trigger, names.SRV_SIM_REDOCK, self._redock)
        self.get_logger().info(f'virtual robot on {path} (serving process: {self.server.priority})')
        print(path, flush=True)
        self.readiness = ReadinessReporter(self, lambda: {'serving the link': self.server.serving})

    def _publish_truth(self, truth: JumpTruth) -> None:
        status = report_status(truth.report(), name=f'{names.SIM_NODE}: truth', hardware_id='clover_sim')
        status.values += [KeyValue(key=k, value=repr(getattr(truth, k))) for k in EXTRA_KEYS]
        self.truth_pub.publish(status)

    def _redock(self, request, response):
        response.success, response.message = self.server.redock()
        return response

    def shutdown(self) -> None:
        """Stop the serving process (it removes its link) and say what heartbeats it saw."""
        self.server.stop()
        hb = self.server.heartbeat
        if hb['n']:
            self.get_logger().info(f"heartbeat intervals seen by the robot: n {hb['n']}, p50 {hb['p50_ms']:.1f} ms, "
                                   f"p99 {hb['p99_ms']:.1f} ms, max {hb['max_ms']:.1f} ms "
                                   f"(watchdog {hb['watchdog_ms']:g} ms); as sent: p99 {hb['sent_p99_ms']:.1f} ms, "
                                   f"max {hb['sent_max_ms']:.1f} ms")


def main(argv=None) -> int:
    """Console script `clover_sim_node` (honours --ros-args); SIGINT/SIGTERM: clean stop, exit 0."""
    stop = stop_on_signals()
    rclpy.init(args=sys.argv if argv is None else argv, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        node = SimNode()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        spin_until(executor, stop, node.context)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except CloverError as exc:
        print(f'clover_sim_node: {exc}', file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.shutdown()    # the serving process ends before the context does
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
