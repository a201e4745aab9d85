"""clover record / clover replay with real processes: a publisher, the recorder, the player.

The publisher (PUBLISHER below, run with `python -c`) sends sensor_msgs/Imu at 150 Hz on
/clover/imu/data_raw (SENSOR_PUB), a TimeReference at 5 Hz on /clover/robot/events (EVENTS,
transient local) and a DiagnosticStatus at 2 Hz on /clover/jump/report (EVENTS); each message
carries its sequence number so loss and order can be checked.
"""
from __future__ import annotations

import json
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.ros_harness import NodeProcess, RosClient, clover_here, ros_domain, ros_env, wait_until

pytestmark = pytest.mark.process

IMU = '/clover/imu/data_raw'
EVENTS = '/clover/robot/events'
REPORT = '/clover/jump/report'
TOPICS = (IMU, EVENTS, REPORT)

PUBLISHER = r'''
import sys, time, rclpy
from rclpy.executors import ExternalShutdownException
from sensor_msgs.msg import Imu, TimeReference
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from clover_msgs_py.contract import qos
rclpy.init()
node = rclpy.create_node('rr_publisher', namespace='clover')
imu = node.create_publisher(Imu, 'imu/data_raw', qos.SENSOR_PUB)
ev = node.create_publisher(TimeReference, 'robot/events', qos.EVENTS)
rep = node.create_publisher(DiagnosticStatus, 'jump/report', qos.EVENTS)
clock = node.get_clock()
n = 0
period = 1 / 150
start = time.monotonic()
try:
    while rclpy.ok():
        now = clock.now().to_msg()
        m = Imu()
        m.header.stamp = now
        m.header.frame_id = 'imu_link'
        m.linear_acceleration.x = float(n)
        m.linear_acceleration.z = 9.81
        m.angular_velocity.y = n * 0.001
        m.orientation_covariance[0] = -1.0
        imu.publish(m)
        if n % 30 == 0:
            e = TimeReference()
            e.header.stamp = now
            e.header.frame_id = 'imu_link'
            e.time_ref = now
            e.source = f'event_{n // 30}'
            ev.publish(e)
        if n % 75 == 0:
            s = DiagnosticStatus(level=DiagnosticStatus.OK, name='rr', message=f'report {n // 75}',
                                 values=[KeyValue(key='n', value=str(n))])
            rep.publish(s)
        n += 1
        delay = start + n * period - time.monotonic()
        if delay > 0:
            time.sleep(delay)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
'''


def clover(*args: str) -> list[str]:
    return [sys.executable, '-m', 'clover_bringup.cli', *args]


def seq(topic: str, msg) -> int:
    """The sequence number a publisher message carries."""
    if topic == IMU:
        return int(msg.linear_acceleration.x)
    if topic == EVENTS:
        return int(msg.source.split('_')[1])
    return int(msg.message.split()[1])


def decode_ours(path: Path, strict: bool = True) -> list[tuple[str, int, object]]:
    from clover_msgs_py.bag import BagError, read_messages
    out = []
    try:
        for topic, _type, log_time, _pub, msg in read_messages(path):
            out.append((topic, log_time, msg))
    except BagError:
        if strict:
            raise
    return out


def mcap_file(path: Path) -> Path:
    """The MCAP file of a recording (a bag directory's DIR_0.mcap, or the file itself)."""
    from clover_msgs_py.bag.metadata import recording_file
    return recording_file(path)


def decode_rosbags(path: Path) -> list[tuple[str, int, object]]:
    from rosbags.highlevel import AnyReader
    out = []
    with AnyReader([path]) as reader:       # types from the definitions embedded in the file
        for conn, timestamp, raw in reader.messages(connections=reader.connections):
            out.append((conn.topic, timestamp, reader.deserialize(raw, conn.msgtype)))
    return out


class _NoSeek:
    """A forward-only stream: makes mcap read the records in order (no summary needed)."""

    def __init__(self, f) -> None:
        self._f = f

    def read(self, n: int = -1) -> bytes:
        return self._f.read(n)

    def seekable(self) -> bool:
        return False


def decode_mcap_ros2(path: Path, seekable: bool = True) -> list[tuple[str, int, object]]:
    from mcap_ros2.reader import read_ros2_messages
    from clover_msgs_py import bag
    assert bag.zstd_ready()                # mcap's own zstandard dependency
    from mcap.exceptions import EndOfFile
    out = []
    with open(mcap_file(path), 'rb') as f:
        try:
            source = f if seekable else _NoSeek(f)
            for m in read_ros2_messages(source, log_time_order=seekable):
                out.append((m.channel.topic, m.log_time_ns, m.ros_msg))
        except EndOfFile:               # forward-only read of a file without footer
            if seekable:
                raise
    return out


def same_content(topic: str, a, b) -> bool:
    """A message as rclpy decodes it (a) equals a dynamic decode (b: rosbags or mcap_ros2)."""
    stamp = (a.header.stamp.sec, a.header.stamp.nanosec) if hasattr(a, 'header') else None
    if stamp is not None and stamp != (b.header.stamp.sec, b.header.stamp.nanosec):
        return False
    if topic == IMU:
        return (a.header.frame_id == b.header.frame_id
                and a.linear_acceleration.x == b.linear_acceleration.x
                and a.linear_acceleration.z == b.linear_acceleration.z
                and a.angular_velocity.y == b.angular_velocity.y
                and list(a.orientation_covariance) == list(b.orientation_covariance))
    if topic == EVENTS:
        return (a.source == b.source and a.time_ref.sec == b.time_ref.sec
                and a.time_ref.nanosec == b.time_ref.nanosec)
    return (_level(a.level) == _level(b.level) and a.message == b.message
            and [(k.key, k.value) for k in a.values] == [(k.key, k.value) for k in b.values])


def _level(value) -> int:
    return value[0] if isinstance(value, (bytes, bytearray)) else int(value)


def recorded_count(rec: NodeProcess) -> int:
    """Messages in the recorder's last status line (-1 before the first one)."""
    lines = [ln for ln in rec.output().splitlines() if ln.startswith('recording ') and ' msgs,' in ln]
    return int(lines[-1].split(': ', 1)[1].split()[0]) if lines else -1


def start_publisher(env) -> NodeProcess:
    return NodeProcess([sys.executable, '-c', PUBLISHER], env)


@pytest.fixture(scope='module')
def recording(tmp_path_factory):
    """~3 s of the publisher recorded by `clover record` (started first), ended by SIGINT."""
    path = tmp_path_factory.mktemp('rec') / 'run'            # a rosbag2 bag directory
    env = ros_env(ros_domain())
    # --expect: the recorder says 'ready' once subscribed to and matched with the publisher's
    # topics (a message count > 0 no longer means that: its own latched readiness is recorded)
    rec = NodeProcess(clover('record', '-o', str(path), '-a', '--expect', *TOPICS), env)
    pub = None
    try:
        try:
            wait_until(lambda: recorded_count(rec) >= 0, 15, 'the recorder to start')
            pub = start_publisher(env)      # appears after the recorder: discovered while running
            wait_until(lambda: ']: ready' in rec.output(), 15, 'the recorder matched to the publisher')
            wait_until(lambda: recorded_count(rec) > 0, 15, 'the recorder to get messages')
            # ~3 s of the 157 msgs/s publisher, counted by the recorder itself (no fixed sleep:
            # a loaded machine publishes and records slower)
            wait_until(lambda: recorded_count(rec) >= 450, 60, 'the recorder to get 450 messages')
        except AssertionError as exc:
            raise AssertionError(f'{exc}\nrecorder: {rec.output()[-2000:]}\npublisher: '
                                 f'{pub.output()[-2000:] if pub else ""}') from None
        code = rec.stop(signal.SIGINT)
        output = rec.log_path.read_text(errors='replace')   # (output() needs the log open)
        assert code == 0, output
        return path, output
    finally:
        if pub is not None:
            pub.stop()
        rec.stop()


def test_record_decodes_in_three_readers(recording):
    path, output = recording
    assert 'recorded' in output and 'msgs' in output, output
    ours = decode_ours(path)
    by_topic = {t: [m for tt, _, m in ours if tt == t] for t in TOPICS}
    imu = [seq(IMU, m) for m in by_topic[IMU]]
    assert len(imu) > 150 * 2, len(imu)                     # ~2.5 s of 150 Hz
    assert sorted(p.name for p in path.iterdir()) == ['metadata.yaml', 'run_0.mcap']
    assert mcap_file(path).read_bytes()[-8:] == b'\x89MCAP0\r\n'
    assert imu == list(range(imu[0], imu[0] + len(imu))), 'IMU messages lost or reordered'
    assert by_topic[EVENTS] and by_topic[REPORT]
    log_times = [t for _, t, _ in ours]
    assert log_times == sorted(log_times)
    # publish time: not the header stamp but the time the message reached the recorder
    # (`clover record` spins the EventsExecutor, which gives no MessageInfo: the receive time)
    latency = publish_delays(path)
    print(f'clover record: publish time - header stamp: median {statistics.median(latency) / 1e3:.0f} us, '
          f'max {max(latency) / 1e3:.0f} us')
    # receive time: after the stamp (a header stamp copied as publish time gives 0) and, in the
    # median, within 5 ms of it (a time taken at a chunk flush or at close gives 100s of ms). No
    # tail bound: one stall of the recorder's process (332 ms seen in CI, 310 ms beside another
    # xdist worker) delays ~50 messages at 150 Hz without saying which time is recorded
    assert 0 < min(latency) and statistics.median(latency) < 5e6, (min(latency), statistics.median(latency))
    for decode in (decode_rosbags, decode_mcap_ros2):
        other = decode(path)
        assert len(other) == len(ours), decode.__name__
        for (t1, l1, m1), (t2, l2, m2) in zip(ours, other):
            assert (t1, l1) == (t2, l2), decode.__name__
            assert same_content(t1, m1, m2), (decode.__name__, t1, m1, m2)
    # the offered QoS is in the channel metadata (rosbag2's YAML, parsed by rosbags)
    from rosbags.highlevel import AnyReader
    with AnyReader([path]) as reader:
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    assert qos[EVENTS][0].durability.name == 'TRANSIENT_LOCAL'
    assert qos[IMU][0].reliability.name == 'RELIABLE'


def publish_delays(path: Path) -> list[int]:
    """publish time - header stamp (ns) of the recorded IMU messages; asserts
    header stamp <= publish time <= log time for each."""
    from clover_msgs_py.bag import read_messages
    out = []
    for _topic, _type, log_time, pub_time, msg in read_messages(path, topics=[IMU]):
        stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        assert stamp <= pub_time <= log_time, (stamp, pub_time, log_time)
        out.append(pub_time - stamp)
    return out


def test_record_is_a_rosbag2_bag(recording):
    """rosbags' rosbag2 Reader (metadata.yaml first) opens the directory `clover record` wrote:
    topics, counts, types and offered QoS as recorded, and every message deserializes."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore
    path, _ = recording
    ours = decode_ours(path)
    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(path) as reader:
        assert reader.message_count == len(ours)
        counts = {c.topic: c.msgcount for c in reader.connections}
        types = {c.topic: c.msgtype for c in reader.connections}
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
        got = [(c.topic, t, store.deserialize_cdr(raw, c.msgtype))
               for c, t, raw in reader.messages()]
    for topic in TOPICS:
        assert counts[topic] == sum(1 for t, _, _ in ours if t == topic), topic
    assert types[IMU] == 'sensor_msgs/msg/Imu' and types[EVENTS] == 'sensor_msgs/msg/TimeReference'
    assert types[REPORT] == 'diagnostic_msgs/msg/DiagnosticStatus'
    # (history is 'unknown' in the offers DDS discovery reports, as in Jazzy's own bags)
    assert qos[IMU][0].reliability.name == 'RELIABLE' and qos[IMU][0].durability.name == 'VOLATILE'
    assert qos[EVENTS][0].durability.name == 'TRANSIENT_LOCAL'
    assert [(t, ts) for t, ts, _ in got] == [(t, ts) for t, ts, _ in ours]
    assert all(same_content(t, m1, m2) for (t, _, m1), (_, _, m2) in zip(ours, got))


def test_sigkill_loses_at_most_one_chunk_interval(tmp_path):
    path = tmp_path / 'killed'
    env = ros_env(ros_domain())
    interval = 0.5
    pub = start_publisher(env)
    rec = NodeProcess(clover('record', '-o', str(path), '-a', '--chunk-interval', str(interval)), env)
    try:
        wait_until(lambda: recorded_count(rec) > 0, 15, 'the recorder to write messages')
        # a few checkpoints in (the recorder's own count, not a fixed sleep)
        wait_until(lambda: recorded_count(rec) >= 300, 60, 'the recorder to write 300 messages')
        killed_at = time.time_ns()
        rec.proc.send_signal(signal.SIGKILL)
        rec.proc.wait(timeout=5)
    finally:
        rec.stop()
        pub.stop()
    ours = decode_ours(path, strict=False)
    assert len(ours) > 150, len(ours)
    loss = (killed_at - max(t for _, t, _ in ours)) / 1e9
    print(f'SIGKILL with --chunk-interval {interval}: last message {loss * 1000:.0f} ms '
          'before the kill')
    assert loss < interval + 0.15, loss
    imu = [seq(IMU, m) for t, _, m in ours if t == IMU]
    assert imu == list(range(imu[0], imu[0] + len(imu)))
    # a killed recording is analyzable (exit 3 only if killed inside a checkpoint)
    ana = clover_here('analyze', str(path), '--json')
    assert ana.returncode in (0, 3), ana.stderr
    assert isinstance(json.loads(ana.stdout), (dict, list))
    if mcap_file(path).read_bytes()[-8:] == b'\x89MCAP0\r\n':
        # killed between checkpoints: rosbags opens the bag by the last checkpoint's metadata.yaml
        # (killed inside one, the file has no end yet: rosbags reads MCAP from its end, and refuses)
        # metadata.yaml is replaced after the file it describes is complete, so a kill between the
        # two leaves the previous checkpoint's count (262 of 340 seen once): never more than the file
        from rosbags.rosbag2 import Reader
        with Reader(path) as reader:
            assert reader.message_count <= sum(1 for _ in reader.messages()) <= len(ours)
            assert reader.message_count >= len(ours) - 300 * interval * 1.2
        assert len(decode_ours(path)) == len(ours)          # complete: no error at the end
        assert len(decode_rosbags(path)) == len(ours)
        assert len(decode_mcap_ros2(path)) == len(ours)
    else:   # killed inside a checkpoint (a few ms of each interval): no footer yet
        print('killed during a checkpoint: file has no footer')
        assert len(decode_mcap_ros2(path, seekable=False)) == len(ours)
        return      # the cut below is this case, made deterministic from a complete file
    # a kill inside a checkpoint, made deterministic: the file cut where its summary starts
    import io

    from mcap.records import DataEnd
    from mcap.stream_reader import StreamReader
    data = mcap_file(path).read_bytes()
    buf = io.BytesIO(data)
    for record in StreamReader(buf, skip_magic=False, emit_chunks=True).records:
        if isinstance(record, DataEnd):
            break
    cut = tmp_path / 'no_footer.mcap'
    cut.write_bytes(data[:buf.tell() - 13])            # DataEnd = opcode, length, crc: 13 B
    assert len(decode_ours(cut, strict=False)) == len(ours)
    assert len(decode_mcap_ros2(cut, seekable=False)) == len(ours)


def _replay_and_measure(path: Path, rate: float, extra: tuple[str, ...] = ()):
    domain = ros_domain()
    env = ros_env(domain)
    got: list[tuple[str, int, bytes]] = []
    with RosClient(domain, name='rr_listener') as client:
        from diagnostic_msgs.msg import DiagnosticStatus
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import Imu, TimeReference
        from clover_bringup.recorder import source_time_ns
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        # timed by each message's DDS source timestamp (the replayer's publish time, as the
        # recorder takes it), not by this listener's receive: its thread's stalls are not the replay's
        for topic, cls in ((IMU, Imu), (EVENTS, TimeReference), (REPORT, DiagnosticStatus)):
            client.node.create_subscription(
                cls, topic, lambda data, info, _t=topic: got.append((_t, source_time_ns(info, time.time_ns()), data)),
                qos, raw=True)
        proc = subprocess.run(clover('replay', str(path), '--rate', str(rate),
                                     '--wait-subscribers', '5', *extra),
                              env=env, capture_output=True, text=True, timeout=30)
        time.sleep(0.2)
    return proc, got


def _recorded_raw(path: Path, topics=TOPICS):
    from clover_msgs_py import bag
    return [(c.topic, m.log_time, bytes(m.data)) for _, c, m in bag.iter_raw(path) if c.topic in topics]


def _per_topic(items):
    return {t: [(x, d) for tt, x, d in items if tt == t] for t in {t for t, _, _ in items}}


@pytest.mark.parametrize('rate', [1.0, 2.0])
def test_replay_reproduces_messages_and_timing(recording, rate):
    path, _ = recording
    proc, got = _replay_and_measure(path, rate)
    assert proc.returncode == 0, proc.stderr
    want = _recorded_raw(path)
    # per topic: the same bytes in the same order (across topics, messages published within
    # microseconds of each other may be delivered in either order)
    got_t, want_t = _per_topic(got), _per_topic(want)
    assert set(got_t) == set(want_t) == set(TOPICS)
    for topic in TOPICS:
        assert [d for _, d in got_t[topic]] == [d for _, d in want_t[topic]], topic
    # timing: receive time vs recorded log time / rate, both relative to the first message
    t0_got, t0_want = got[0][1], want[0][1]
    offsets = [(g - t0_got) - (w - t0_want) / rate
               for topic in TOPICS for (g, _), (w, _) in zip(got_t[topic], want_t[topic])]
    base = statistics.median(offsets)
    errors = sorted(abs(o - base) / 1e6 for o in offsets)
    p50 = errors[len(errors) // 2]
    p99 = errors[int(0.99 * (len(errors) - 1))]
    span = (want[-1][1] - t0_want) / 1e9 / rate
    print(f'replay rate {rate:g}: {len(got)} msgs over {span:.2f} s, timing error p50 '
          f'{p50:.2f} ms, p99 {p99:.2f} ms, max {errors[-1]:.2f} ms (median offset '
          f'{base / 1e6:.2f} ms)')
    # functional bounds only (the shared 2-core machine stalls processes for tens of ms; the
    # measured figures are in docs/recording.md): most messages on time, none wildly off, and the
    # whole replay takes the recorded span divided by the rate
    assert p50 < 3.0 and errors[-1] < 150.0, (p50, p99, errors[-1])
    got_span = (got[-1][1] - t0_got) / 1e9
    assert got_span == pytest.approx(span, rel=0.1, abs=0.05)


def test_replay_topic_filter(recording):
    path, _ = recording
    proc, got = _replay_and_measure(path, 4.0, ('--topics', EVENTS, REPORT))
    assert proc.returncode == 0, proc.stderr
    got_t, want_t = _per_topic(got), _per_topic(_recorded_raw(path, (EVENTS, REPORT)))
    assert set(got_t) == {EVENTS, REPORT}
    for topic in (EVENTS, REPORT):
        assert [d for _, d in got_t[topic]] == [d for _, d in want_t[topic]], topic


def test_replay_errors_exit_2_and_publish_nothing(recording, tmp_path):
    path, _ = recording
    truncated = tmp_path / 'truncated.mcap'
    data = mcap_file(path).read_bytes()
    truncated.write_bytes(data[:200])        # inside the first chunk: nothing readable
    # (a file with a readable part replays it, exit 3: tests/bringup/test_bag_damage.py)
    text = tmp_path / 'notes.mcap'
    text.write_text('not a recording\n')
    empty = tmp_path / 'empty_bag'
    empty.mkdir()
    cases = {
        'missing': [str(tmp_path / 'nope.mcap')],
        'empty directory': [str(empty)],
        'truncated': [str(truncated)],
        'not mcap': [str(text)],
        'unknown topic': [str(path), '--topics', '/clover/no/such/topic'],
    }
    domain = ros_domain()
    env = ros_env(domain)
    got: list = []
    with RosClient(domain, name='rr_listener') as client:
        from diagnostic_msgs.msg import DiagnosticStatus
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import Imu, TimeReference
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
        for topic, cls in ((IMU, Imu), (EVENTS, TimeReference), (REPORT, DiagnosticStatus)):
            client.node.create_subscription(cls, topic, got.append, qos, raw=True)
        procs = {name: subprocess.Popen(clover('replay', *args, '--delay', '0'), env=env,
                                        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                 for name, args in cases.items()}
        try:
            results = {name: (p.wait(timeout=20), p.communicate()[1]) for name, p in procs.items()}
        finally:
            for p in procs.values():
                if p.poll() is None:
                    p.kill()
                    p.wait()
        time.sleep(0.5)
    for name, (code, err) in results.items():
        lines = err.strip().splitlines()
        assert code == 2, (name, code, err)
        assert len(lines) == 1 and lines[0].startswith('clover replay: error:'), (name, err)
        assert 'Traceback' not in err
    assert 'nothing readable' in results['truncated'][1] and 'truncated' in results['truncated'][1]
    assert 'not an MCAP' in results['not mcap'][1]
    assert 'no metadata.yaml and no .mcap' in results['empty directory'][1]
    assert '/clover/no/such/topic' in results['unknown topic'][1]
    assert got == [], 'a failing replay published messages'


def test_recorder_in_process_library(tmp_path):
    """start_recorder() on a caller's node (what `clover up --record` does), --topics subset."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from clover_bringup.recorder import start_recorder
    domain = ros_domain()
    env = ros_env(domain)
    path = tmp_path / 'lib'
    pub = start_publisher(env)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node('rr_recorder', context=context)
    statuses = []
    try:
        rec = start_recorder(node, path, ['clover/robot/events', 'clover/imu/data_raw'],
                             chunk_interval=0.2,
                             on_status=statuses.append, status_interval=0.5)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        # spun until matched to the publisher, then 1 s of its stream (150 IMU, 5 events):
        # facts, not a time (discovery alone took > 2.5 s at load 7)
        end = time.monotonic() + 30
        while time.monotonic() < end and not (all(rec.readiness().values()) and rec.status().messages >= 155):
            executor.spin_once(timeout_sec=0.05)
        final = rec.close()
    finally:
        node.destroy_node()
        context.try_shutdown()
        pub.stop()
    assert rec.topics == [IMU, EVENTS]
    msgs = decode_ours(path)
    assert msgs and {t for t, _, _ in msgs} == {EVENTS, IMU}
    # a Python executor delivers MessageInfo: publish time = the publisher's source timestamp,
    # after the header stamp and before the receive time
    delays = publish_delays(path)
    print(f'source timestamp - header stamp: median {statistics.median(delays) / 1e3:.0f} us, '
          f'max {max(delays) / 1e3:.0f} us')
    assert statistics.median(delays) < 5e6
    assert final.messages == len(msgs) and final.bytes > 0
    assert statuses and statuses[-1].messages <= final.messages


def test_replay_loop_until_sigint(tmp_path):
    """--loop starts again at the end; SIGINT ends it cleanly (exit 0)."""
    from clover_msgs_py.bag import BagWriter
    from sensor_msgs.msg import Imu
    path = tmp_path / 'short.mcap'
    t0 = time.time_ns()
    with BagWriter(path) as writer:
        writer.add_topic(IMU, 'sensor_msgs/msg/Imu')
        for i in range(10):
            m = Imu()
            m.linear_acceleration.x = float(i)
            writer.write(IMU, m, t0 + i * 20_000_000)
    domain = ros_domain()
    got: list = []
    with RosClient(domain, name='rr_listener') as client:
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        client.node.create_subscription(
            Imu, IMU, got.append, QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        player = NodeProcess(clover('replay', str(path), '--loop', '--wait-subscribers', '5'),
                             ros_env(domain))
        try:
            wait_until(lambda: len(got) >= 30, 20, 'three passes of the loop')
        finally:
            code = player.stop(signal.SIGINT)
    assert code == 0, player.log_path.read_text()
    values = [int(m.linear_acceleration.x) for m in got]
    assert values[:30] == list(range(10)) * 3


LATE_PUBLISHER = r'''
import sys, time, rclpy
from sensor_msgs.msg import Imu, TimeReference
from clover_msgs_py.contract import qos
name, n_imu = sys.argv[1], int(sys.argv[2])
rclpy.init()
node = rclpy.create_node(f'late_{name}', namespace='late')
ev = node.create_publisher(TimeReference, f'{name}/events', qos.EVENTS)
for k in range(5):                     # latched before anyone subscribes
    e = TimeReference()
    e.source = f'event_{k}'
    ev.publish(e)
imu = node.create_publisher(Imu, f'{name}/imu', qos.SENSOR_PUB)
matched = None
start = time.monotonic()
for n in range(n_imu):
    if matched is None and imu.get_subscription_count() > 0:
        matched = n
        print('MATCHED', n, flush=True)
    m = Imu()
    m.header.stamp = node.get_clock().now().to_msg()
    m.linear_acceleration.x = float(n)
    imu.publish(m)
    delay = start + (n + 1) / 150 - time.monotonic()
    if delay > 0:
        time.sleep(delay)
print('DONE', flush=True)
try:
    while rclpy.ok():                  # stay: the recorder keeps its match until it has all
        time.sleep(0.1)
except KeyboardInterrupt:
    pass
'''


def test_topics_appearing_while_recording_lose_nothing(tmp_path):
    """`clover record --topics` spinning before any of its topics exists: publisher A appears,
    then B while A streams (subscribed while messages flow). Every IMU sample published once the
    publisher saw the match is recorded, in order, and the 5 latched events each sent before the
    recorder knew the topic (transient local) are in the file."""
    path = tmp_path / 'late.mcap'
    env = ros_env(ros_domain())
    n_imu = 900
    topics = [f'/late/{x}/{t}' for x in ('a', 'b') for t in ('imu', 'events')]
    rec = NodeProcess(clover('record', '-o', str(path), '--topics', *topics), env)
    pubs: dict[str, NodeProcess] = {}

    def matched(name: str) -> int | None:
        out = pubs[name].output() if name in pubs else ''
        return int(out.split('MATCHED ', 1)[1].split()[0]) if 'MATCHED ' in out else None
    try:
        wait_until(lambda: recorded_count(rec) >= 0, 15, 'the recorder to start')
        pubs['a'] = NodeProcess([sys.executable, '-c', LATE_PUBLISHER, 'a', str(n_imu)], env)
        wait_until(lambda: matched('a') is not None, 30, 'publisher a matched by the recorder')
        wait_until(lambda: recorded_count(rec) > 0, 15, 'the recorder writing a')
        pubs['b'] = NodeProcess([sys.executable, '-c', LATE_PUBLISHER, 'b', str(n_imu)], env)
        wait_until(lambda: all('DONE' in p.output() for p in pubs.values()), 60, 'both publishers done')
        assert matched('b') is not None, pubs['b'].output()
        expected = sum(n_imu - matched(x) + 5 for x in pubs)
        wait_until(lambda: recorded_count(rec) >= expected, 30, f'the recorder to have {expected} messages')
        assert rec.stop(signal.SIGINT) == 0, rec.output()
    finally:
        rec.stop()
        for p in pubs.values():
            p.stop()
    msgs = decode_ours(path)
    for name in ('a', 'b'):
        imu = [int(m.linear_acceleration.x) for t, _, m in msgs if t == f'/late/{name}/imu']
        events = [m.source for t, _, m in msgs if t == f'/late/{name}/events']
        first = matched(name)
        assert imu and imu[0] <= first, (name, first, imu[:3])
        assert imu == list(range(imu[0], n_imu)), f'{name}: IMU samples lost or reordered'
        assert events == [f'event_{k}' for k in range(5)], (name, events)
