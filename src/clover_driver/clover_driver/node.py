"""ROS node `clover_driver`: wires the robot link (a Link: LinkProcess, RobotLink in its own process) to
REP 145 topics, std_srvs services, /diagnostics; with `auth_keys`, signed commands
(clover_msgs_py.signing) on the `command` service (rcl_interfaces/SetParameters: a standard
interface, string fields in, the outcome in results[0]) and the session nonce on `auth/session`.
With `auth` required, arm, disarm, wind, stream and parameter changes come only signed; stop and
estop stay open (fail-safe) and each use is logged; refusals are logged and counted in /diagnostics.

Run: `clover_driver_node --ros-args -p port:=/dev/rfcomm0` (or --params-file). Invalid
parameters: one-line reason, exit status 2.
"""
from __future__ import annotations

import sys
import threading
import time
from collections import deque
from dataclasses import replace

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterType, SetParametersResult
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.logging import LoggingSeverity
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import Imu, MagneticField, Temperature, TimeReference
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger
from tf2_msgs.msg import TFMessage

from clover_msgs_py.contract import names, qos
from clover_msgs_py.contract.parameters import declare
from clover_msgs_py.contract.readiness import ReadinessReporter, steady_timer
from clover_msgs_py.contract.stopping import spin_until, stop_on_signals
from clover_msgs_py.contract.imu_cdr import ImuCdr
from clover_msgs_py.contract.convert import (ImuNoise, mag_message, robot_event_message, static_transform_message,
                                             temperature_message, time_from_ns)
from clover_msgs_py.protocol import (AccelSample, ArmCmd, DisarmCmd, EstopCmd, Event, EventKind, ImuAux, ImuSample,
                                     ReelStop, ReelWind, ResetCause, Result, RobotState, Status,
                                     StreamConfig, StreamField, reset_cause_text)
from clover_msgs_py.signing import COMMAND_ARGS, AuthRefused, KeyFileError, Verified, Verifier, load_keys

from .config import RUNTIME_PARAMETERS, DriverConfig
from .errors import CommandTimeout, DriverConfigError, LinkDown
from .health import (CrcWindow, LinkDigest, battery_task, calibration_task, calibration_text, fault_names,
                     imu_task, link_health, link_task, summary_health)
from .link_process import Link, LinkProcess
from .session import LinkState

STREAMING_WINDOW = 0.5      # s: 'streaming' while an IMU sample was published this recently
RATE_WINDOW = 1.0           # s at least: the imu task's rate is over the diagnostics ticks of the last second
STATUS_WAIT = 0.5           # s: for the robot's first STATUS (10 Hz) when a refusal names its state

RESULT_TEXT = {
    Result.BAD_STATE: 'not allowed in the robot state {state}',
    Result.RANGE: 'argument out of range',
    Result.BUSY: 'robot busy with a command of that kind',
    Result.FAULT: 'robot faulted{faults}: disarm, then arm to clear (a fault whose cause is still '
                  'present stays)',
    Result.UNKNOWN: 'robot does not know this command',
    Result.VERSION: 'protocol version mismatch',
    Result.LOW_BATTERY: 'battery too low to wind: charge or change the pack',
    Result.MODE: "not available in the IMU's operating mode (BNO055 fusion: 100 Hz and 4 g fixed)",
}


class DriverNode(Node):
    """The driver: one robot link, its publishers, services and diagnostics."""

    def __init__(self) -> None:
        super().__init__(names.DRIVER_NODE, namespace=names.NAMESPACE)
        # every DriverConfig field one parameter with its descriptor (clover_msgs_py.settings)
        self.config = declare(self, DriverConfig, DriverConfigError)
        self.add_on_set_parameters_callback(self._check_parameters)
        c = self.config
        self.noise = ImuNoise(c.linear_acceleration_stddev, c.angular_velocity_stddev,
                              c.orientation_stddev, c.magnetic_field_stddev)
        self._imu_cdr = ImuCdr(self.config.frame_id, self.noise)     # serialized: no Imu objects
        self._pub_raw = self.create_publisher(Imu, names.IMU_DATA_RAW, qos.SENSOR_PUB)
        self._pub_data = self.create_publisher(Imu, names.IMU_DATA, qos.SENSOR_PUB)
        self._pub_mag = self.create_publisher(MagneticField, names.IMU_MAG, qos.SENSOR_PUB)
        self._pub_temp = self.create_publisher(Temperature, names.IMU_TEMPERATURE, qos.SENSOR_PUB)
        self._pub_events = self.create_publisher(TimeReference, names.ROBOT_EVENTS, qos.EVENTS)
        self._pub_diag = self.create_publisher(DiagnosticArray, names.DIAGNOSTICS, qos.DIAGNOSTICS)
        # base_link -> the IMU's frame, once, latched (as tf2_ros's StaticTransformBroadcaster): the
        # frame our messages name is then known to tf2 listeners that join at any time
        self._pub_tf_static = self.create_publisher(TFMessage, names.TF_STATIC, qos.TF_STATIC)
        self._pub_tf_static.publish(static_transform_message(
            names.BASE_FRAME, c.frame_id, self.get_clock().now().nanoseconds,
            names.IMU_MOUNT_XYZ, names.IMU_MOUNT_QUAT_XYZW))
        group = ReentrantCallbackGroup()
        for srv, handler in ((names.SRV_PING, self._ping), (names.SRV_ARM, self._arm),
                             (names.SRV_DISARM, self._disarm), (names.SRV_WIND, self._wind),
                             (names.SRV_STOP, self._stop), (names.SRV_ESTOP, self._estop)):
            self.create_service(Trigger, srv, handler, callback_group=group)
        self.create_service(SetBool, names.SRV_STREAM, self._stream, callback_group=group)
        self._auth_lock = threading.Lock()
        self._auth_refusals = 0
        self._auth_last_refusal = ''
        self._open_uses = 0                   # stop / estop requests (open services)
        self._signed = threading.local()      # .active: a signed set_param is being applied
        self._verifier = None
        if self.config.auth_keys:
            try:
                self._verifier = Verifier(load_keys(self.config.auth_keys))
            except KeyFileError as exc:
                raise DriverConfigError(f'auth_keys: {exc}') from None
            self.create_service(SetParameters, names.SRV_COMMAND, self._command, callback_group=group)
            self._pub_session = self.create_publisher(String, names.AUTH_SESSION, qos.SESSION)
            self._pub_session.publish(String(data=self._verifier.session))
        self._wind_lock = threading.Lock()
        # (time, IMU samples published, mode switches) at each diagnostics tick of the last RATE_WINDOW:
        # the rate is over >= 1 s of what this node published (samples come from the link process in
        # batches, its counters in snapshots every 0.25 s: a 0.1 s window at 10 Hz read 0 Hz)
        self._rate_ticks = deque([(time.monotonic(), 0, 0)])
        self._imu_published = 0
        self._last_imu = -1e9          # monotonic time of the last IMU sample published
        self._late_seen = 0
        self._calib: int | None = None     # the last CALIB_STAT heard (IMU_AUX)
        self._digest = LinkDigest()        # debug lines: what changed on the link since the last tick
        self._crc_window = CrcWindow()     # the link task's CRC error rate per diagnostics window
        self._link_state = LinkState.DISCONNECTED
        self.link: Link = LinkProcess(self.config, self)
        # steady clock: /diagnostics goes on with use_sim_time true and no /clock
        steady_timer(self, 1.0 / self.config.diagnostics_rate, self._publish_diagnostics)
        self.readiness = ReadinessReporter(self, self._readiness)
        self.link.start()
        self.get_logger().info(f'driver on {self.config.port} at {self.config.baud} baud')

    def _check_parameters(self, params) -> SetParametersResult:
        """Runtime updates: only the wind parameters change live, and only to valid values; with
        auth required only through a signed set_param (any name, use_sim_time too, is refused)."""
        if self.config.auth == 'required' and not getattr(self._signed, 'active', False):
            what = ', '.join(p.name for p in params)
            return SetParametersResult(successful=False, reason=self._refuse(
                f'set {what}', 'auth required: parameters change only through a signed set_param '
                '(clover param set --key FILE)'))
        changes = {}
        for p in params:
            if p.name not in RUNTIME_PARAMETERS:
                if p.name in DriverConfig.names():
                    return SetParametersResult(successful=False,
                                               reason=f'{p.name} is read at start only: restart the driver')
                continue
            changes[p.name] = p.value
        try:
            replace(self.config, **changes)
        except DriverConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    # ---- LinkListener (called on the link's receiver thread) ----------------------------

    def on_imu(self, sample: ImuSample | AccelSample, stamp_ns: int) -> None:
        # an AccelSample (jump capture, ACCONLY): the same topics, gyro and orientation marked
        # not provided (covariance[0] = -1, REP 145), the capture mode's accel covariance
        # the sample's saturation bits stop here (counted in /diagnostics): the MCU sets them from
        # the value itself against the range in force, which the message and robot/events carry
        raw, data = self._imu_cdr(sample, stamp_ns)
        self._pub_raw.publish(raw)
        self._pub_data.publish(data)
        self._imu_published += 1
        self._last_imu = time.monotonic()

    def _readiness(self) -> dict[str, bool]:
        return {'link up': self.link.state is LinkState.UP,
                'robot status heard': self.link.last_status is not None,
                'streaming': time.monotonic() - self._last_imu < STREAMING_WINDOW}

    def on_aux(self, aux: ImuAux, stamp_ns: int) -> None:
        self._pub_mag.publish(mag_message(aux, stamp_ns, self.config.frame_id, self.noise))
        self._pub_temp.publish(temperature_message(aux, stamp_ns, self.config.frame_id))
        if aux.calib != self._calib:            # CALIB_STAT changed: say so once (and in /diagnostics)
            self.get_logger().info(f'BNO055 calibration {calibration_text(aux.calib)} (3 = calibrated)')
            self._calib = aux.calib

    def on_status(self, status: Status) -> None:
        pass   # kept by the link as last_status; reported in /diagnostics

    def on_event(self, event: Event, stamp_ns: int) -> None:
        msg = robot_event_message(event, stamp_ns, self.config.frame_id)
        self._pub_events.publish(msg)
        self.get_logger().info(f'robot event {msg.source} (id {event.event_id})')
        if event.kind == EventKind.BOOT:
            cause = reset_cause_text(event.value)
            if event.value & ResetCause.WATCHDOG or event.value & ResetCause.BROWN_OUT:
                self.get_logger().warning(f'robot (re)started: {cause}')
            else:
                self.get_logger().info(f'robot (re)started: {cause}')

    def on_link(self, state: LinkState, reason: str) -> None:
        previous, self._link_state = self._link_state, state
        self.get_logger().debug(f'link state {previous.value} -> {state.value} ({reason})')
        # rclpy forbids one call site logging at two severities: two calls.
        if state is LinkState.UP:
            self.get_logger().info(f'link {state.value}: {reason}')
        else:
            self.get_logger().warning(f'link {state.value}: {reason}')

    # ---- services -----------------------------------------------------------------------

    def _run_command(self, build, what: str, response):
        """Send one command; fill a Trigger/SetBool response with the outcome."""
        try:
            result = self.link.command(build)
        except (LinkDown, CommandTimeout) as exc:
            response.success, response.message = False, f'{what}: {exc}'
            return response, None
        response.success = result is Result.OK
        response.message = f'{what}: ok' if response.success else f'{what}: {self._explain(result)}'
        return response, result

    def _explain(self, result: Result) -> str:
        # the robot's STATUS comes at 10 Hz: right after the handshake (ping answers from HELLO)
        # none may have arrived yet; wait for the first one rather than print the state as '?'
        deadline = time.monotonic() + STATUS_WAIT
        while self.link.last_status is None and time.monotonic() < deadline:
            time.sleep(0.01)
        status = self.link.last_status
        state = RobotState(status.state).name if status and status.state in RobotState._value2member_map_ else '?'
        # STATUS comes at 10 Hz: a fault latched a moment ago may not be in it yet
        faults = f' ({fault_names(status.faults)})' if status and status.faults else ''
        return RESULT_TEXT.get(result, result.name).format(state=state, faults=faults)

    def _ping(self, request, response):
        try:
            reply, rtt = self.link.ping()
        except (LinkDown, CommandTimeout) as exc:
            response.success, response.message = False, f'ping: {exc}'
            return response
        response.success = self.link.state is LinkState.UP
        response.message = (f'firmware {reply.fw_major}.{reply.fw_minor}.{reply.fw_patch}, protocol '
                            f'{reply.proto_version}, boot id {reply.boot_id:08x}, rtt {rtt * 1e3:.1f} ms')
        if not response.success:
            response.message += ' (protocol version mismatch: not commandable)'
        return response

    # ---- auth -----------------------------------------------------------------------------

    def _refuse(self, what: str, reason: str, operator: str = '') -> str:
        """Count and log a refused request; the message for the caller."""
        who = f' from operator {operator!r}' if operator else ''
        message = f'{what}: refused{who}: {reason}'
        with self._auth_lock:
            self._auth_refusals += 1
            self._auth_last_refusal = message
        self.get_logger().warning(message)
        return message

    def _unsigned(self, what: str, response):
        """With auth required, an unsigned command service refuses (True, response filled)."""
        if self.config.auth != 'required':
            return False
        response.success = False
        response.message = self._refuse(what, 'auth required: send it signed on the command service '
                                        '(clover --key FILE)')
        return True

    def _open(self, what: str, build, response):
        """stop / estop: open to anyone (fail-safe), every use logged with its outcome."""
        with self._auth_lock:
            self._open_uses += 1
        response = self._run_command(build, what, response)[0]
        self.get_logger().warning(f'{what} requested on the open service (unsigned): {response.message}')
        return response

    def _command(self, request, response):
        """The signed command service: string fields -> Verifier -> the command with its arguments."""
        fields: dict[str, str] = {}
        problem = ''
        for p in request.parameters:
            if p.value.type != ParameterType.PARAMETER_STRING:
                problem = f'field {p.name!r} is not a string'
            elif p.name in fields:
                problem = f'field {p.name!r} given twice'
            fields[p.name] = p.value.string_value
        what = fields.get('command', '?')
        try:
            if problem:
                raise AuthRefused(problem, fields.get('operator', ''))
            verified = self._verifier.verify(fields)
        except AuthRefused as exc:
            ok, message = False, self._refuse(what, exc.reason, exc.operator)
        else:
            self.get_logger().info(f'signed {verified.command} from operator {verified.operator!r} '
                                   f'(counter {verified.counter}) {verified.args or ""}')
            ok, message = self._signed_command(verified)
        response.results = [SetParametersResult(successful=ok, reason=message)]
        return response

    def _signed_command(self, v: Verified) -> tuple[bool, str]:
        """Run a verified command with the arguments that were signed."""
        r = Trigger.Response()
        if v.command not in COMMAND_ARGS:
            return False, f'{v.command}: unknown command (one of {", ".join(COMMAND_ARGS)})'
        if set(v.args) != COMMAND_ARGS[v.command]:
            return False, f'{v.command}: arguments {sorted(v.args)}, expected {sorted(COMMAND_ARGS[v.command])}'
        if v.command == 'arm':
            r = self._run_command(lambda cid: ArmCmd(cid), 'arm', r)[0]
        elif v.command == 'disarm':
            r = self._run_command(lambda cid: DisarmCmd(cid), 'disarm', r)[0]
        elif v.command == 'stream':
            if v.args['state'] not in ('on', 'off'):
                return False, f'stream: state {v.args["state"]!r} is not on or off'
            r = self._stream_to(v.args['state'] == 'on', r)
        elif v.command == 'wind':
            try:
                speed, duration = float(v.args['speed']), float(v.args['max_duration'])
            except ValueError:
                return False, f'wind: speed {v.args["speed"]!r} / max_duration {v.args["max_duration"]!r} not numbers'
            r = self._wind_with(speed, duration, r)
        else:
            return self._set_signed(v.args['name'], v.args['value'])
        return r.success, r.message

    def _set_signed(self, name: str, text: str) -> tuple[bool, str]:
        """A signed set_param: a runtime parameter only, its value parsed to the parameter's type."""
        if name not in RUNTIME_PARAMETERS:
            return False, f'set {name}: not a runtime parameter (one of {", ".join(RUNTIME_PARAMETERS)})'
        try:
            value = float(text)
        except ValueError:
            return False, f'set {name}: {text!r} is not a number'
        self._signed.active = True
        try:
            result = self.set_parameters([Parameter(name, Parameter.Type.DOUBLE, value)])[0]
        finally:
            self._signed.active = False
        return result.successful, (f'set {name}: {value:g}' if result.successful else f'set {name}: {result.reason}')

    # ---- command services -----------------------------------------------------------------

    def _arm(self, request, response):
        if self._unsigned('arm', response):
            return response
        return self._run_command(lambda cid: ArmCmd(cid), 'arm', response)[0]

    def _disarm(self, request, response):
        if self._unsigned('disarm', response):
            return response
        return self._run_command(lambda cid: DisarmCmd(cid), 'disarm', response)[0]

    def _stop(self, request, response):
        return self._open('stop', lambda cid: ReelStop(cid), response)

    def _estop(self, request, response):
        return self._open('estop', lambda cid: EstopCmd(cid), response)

    def _wind(self, request, response):
        if self._unsigned('wind', response):
            return response
        return self._wind_with(self.get_parameter('wind_speed').value,
                               self.get_parameter('wind_max_duration').value, response)

    def _wind_with(self, speed, duration, response):
        """Wind at `speed` for at most `duration` s (the parameters, or a signed request's own)."""
        if not (isinstance(speed, (int, float)) and 0 < speed <= 1):
            response.success, response.message = False, f'wind: wind_speed {speed!r} not in (0, 1]'
            return response
        if not (isinstance(duration, (int, float)) and 0.001 <= duration <= 65.535):
            response.success, response.message = False, f'wind: wind_max_duration {duration!r} not in 0.001..65.535 s'
            return response
        if not self._wind_lock.acquire(blocking=False):
            response.success, response.message = False, 'wind: another wind request is in progress'
            return response
        try:
            build = lambda cid: ReelWind(cid, max(1, round(speed * 1000)), max(1, round(duration * 1000)))  # noqa: E731
            response, result = self._run_command(build, 'wind', response)
            if result is None:
                # no ACK: the robot may be winding; stop it so nothing is left half-changed
                try:
                    self.link.command(lambda cid: ReelStop(cid), timeout=0.5)
                    response.message += ' (reel stop sent)'
                except (LinkDown, CommandTimeout):
                    response.message += ' (reel stop could not be confirmed: the robot watchdog stops it)'
            elif response.success:
                response.message = f'wind: winding at {speed:.2f} for at most {duration:.1f} s'
            return response
        finally:
            self._wind_lock.release()

    def _stream(self, request, response):
        if self._unsigned('stream on' if request.data else 'stream off', response):
            return response
        return self._stream_to(request.data, response)

    def _stream_to(self, on: bool, response):
        fields_ = int(StreamField.ALL) if on else int(StreamField.NONE)
        what = 'stream on' if on else 'stream off'
        return self._run_command(lambda cid: StreamConfig(cid, self.config.imu_rate, fields_), what, response)[0]

    # ---- diagnostics --------------------------------------------------------------------

    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        snap = self.link.snapshot()
        stats = snap.stats
        ticks = self._rate_ticks
        ticks.append((now, self._imu_published, stats.imu_mode_switches))
        while len(ticks) > 2 and now - ticks[1][0] >= RATE_WINDOW:
            ticks.popleft()
        t0, n0, switches0 = ticks[0]
        rate = (self._imu_published - n0) / (now - t0) if now > t0 else 0.0
        # a window with a mode switch or in the capture mode mixes rates by design (the imu task)
        capture = stats.imu_mode == 'capture' or stats.imu_mode_switches != switches0
        late = stats.late_heartbeats
        if late > self._late_seen:
            self.get_logger().warning(f'{late - self._late_seen} heartbeat(s) sent late; longest interval '
                                      f'{stats.heartbeat_gap_max * 1e3:.0f} ms '
                                      f'(link {snap.priority or "in-process"})')
        self._late_seen = late
        digest = self._digest.lines(snap)
        if digest and self.get_logger().is_enabled_for(LoggingSeverity.DEBUG):
            for line in digest:
                self.get_logger().debug(line)
        health = link_health(snap, self.config.port, rate, self._calib)
        with self._auth_lock:
            auth = [('auth', self.config.auth), ('auth_refusals', str(self._auth_refusals)),
                    ('auth_last_refusal', self._auth_last_refusal), ('open_stop_requests', str(self._open_uses))]
        ns = self.get_namespace()
        d, status = snap.deframer, snap.last_status
        frames, crc = self._crc_window.update(d.frames_ok, d.crc_errors)
        tasks = {'link': link_task(health, frames, crc),
                 'imu': imu_task(rate, self.config.imu_rate, snap.state is LinkState.UP, capture),
                 'battery': battery_task(status.battery_mv if status is not None else None),
                 'calibration': calibration_task(self._calib, capture)}
        # the summary (every counter; the worst level of the link and the tasks), then one per task
        top = summary_health(health, tasks)
        statuses = [self._status(names.status_name('driver', ns), top.level, top.message,
                                 [*top.values, *auth])]
        statuses += [self._status(names.task_name(self.get_name(), task, ns), h.level, h.message, h.values)
                     for task, h in tasks.items()]
        msg = DiagnosticArray(status=statuses)
        msg.header.stamp = time_from_ns(time.time_ns())
        self._pub_diag.publish(msg)

    def _status(self, name: str, level: int, message: str, values) -> DiagnosticStatus:
        return DiagnosticStatus(level=bytes([level]), name=name, message=message,
                                hardware_id=self.config.hardware_id,
                                values=[KeyValue(key=k, value=v) for k, v in values])

    def close(self) -> None:
        """Stop the reel and close the port (called at shutdown)."""
        self.link.stop(stop_reel=True)


def main(argv: list[str] | None = None) -> int:
    """Console entry point `clover_driver_node`; SIGINT/SIGTERM: reel stopped, link closed, exit 0."""
    stop = stop_on_signals()
    rclpy.init(args=sys.argv if argv is None else argv, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = DriverNode()
    except DriverConfigError as exc:
        print(f'clover_driver: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    executor = MultiThreadedExecutor(num_threads=4)
    executor.add_node(node)
    try:
        spin_until(executor, stop, node.context)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.close()          # while the context is valid: the link's last words still publish
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
