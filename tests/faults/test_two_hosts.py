"""Two hosts: the driver next to the robot, the operator on another machine, DDS over a real link.

The test builds two network namespaces joined by a veth pair (10.231.0.1/30 robot side,
10.231.0.2/30 operator side; nothing else is addressed), runs the virtual robot and the driver in
one and the analysis node and every operator command in the other, with
ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (multicast discovery over the veth) and Fast DDS restricted
to UDPv4 (FASTDDS_BUILTIN_TRANSPORTS=UDPv4: no shared-memory shortcut through /dev/shm, which
both namespaces share). It proves the path: no participant maps a Fast DDS SHM segment, every
IMU message the operator gets shows up in the veth's packet counters, a LOCALHOST participant on
the operator side sees no driver, and while the veth is down the stream stops.
Then it cuts the link for 5 s mid-stream. See docs/two-hosts.md for the figures.
"""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from clover_msgs_py.contract import qos
from clover_bringup.config import config_path
from clover_sim.imu_synth import FUSION_RATE

from .netns import ip, netns_names, remove_stale
from ..ros_harness import NodeProcess, ros_domain, ros_env, wait_until

pytestmark = pytest.mark.process

PREFIX = 'clover-2h-'                  # namespaces: clover-2h-<pytest pid>-<n>-robot / -operator
ROBOT_IP, OPERATOR_IP = '10.231.0.1', '10.231.0.2'
ROBOT_VETH, OPERATOR_VETH = 'veth-robot', 'veth-operator'   # exist only inside the namespaces
CUT_S = 5.0
PARAMS = str(config_path('sim.yaml'))
_runs = iter(range(1_000_000))
# the `clover` CLI, its modules imported, waiting for a line on stdin before it runs
PREWARMED = ('import sys; from clover_bringup import cli; cli.build_parser(); import rclpy; '
             'print("ready", flush=True); sys.stdin.readline(); sys.exit(cli.main(sys.argv[1:]))')


class TwoHosts:
    """The two namespaces, their environment, and the processes started in them."""

    def __init__(self, domain: int) -> None:
        run = f'{PREFIX}{os.getpid()}-{next(_runs)}'
        self.robot, self.operator = f'{run}-robot', f'{run}-operator'
        # SUBNET: discovery over the veth (multicast 239.255.0.1); UDPv4 only: no SHM transport
        self.env = ros_env(domain, ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET', FASTDDS_BUILTIN_TRANSPORTS='UDPv4')
        for key in ('ROS_STATIC_PEERS', 'FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE',
                    'RMW_FASTRTPS_USE_QOS_FROM_XML', 'ROS_LOCALHOST_ONLY'):
            self.env.pop(key, None)
        self.procs: list[NodeProcess] = []
        self.popens: list[subprocess.Popen] = []

    def create(self) -> None:
        ip('netns', 'add', self.robot)
        ip('netns', 'add', self.operator)
        # created directly inside the namespaces: never an interface in the test's own namespace
        ip('link', 'add', 'name', ROBOT_VETH, 'netns', self.robot, 'type', 'veth',
           'peer', 'name', OPERATOR_VETH, 'netns', self.operator)
        for ns, dev, addr in ((self.robot, ROBOT_VETH, ROBOT_IP), (self.operator, OPERATOR_VETH, OPERATOR_IP)):
            ip('-n', ns, 'link', 'set', 'lo', 'up')
            ip('-n', ns, 'addr', 'add', f'{addr}/30', 'dev', dev)
            ip('-n', ns, 'link', 'set', dev, 'up')
        # Fast DDS 2.14 takes its interface list when a participant is created; one created within
        # ~0.5 s of the veth coming up never uses it (measured: joins 239.255.0.1 on lo only, no
        # discovery ever). After 1 s it always did. docs/two-hosts.md
        time.sleep(2.0)

    def destroy(self) -> None:
        for p in self.procs:
            p.stop(timeout=5)
        for p in self.popens:
            if p.poll() is None:
                p.kill()
            p.wait()
        for ns in (self.robot, self.operator):      # deleting a namespace deletes its veth end
            if ns in netns_names():
                ip('netns', 'delete', ns, check=False)

    def argv(self, ns: str, *args: str) -> list[str]:
        return ['ip', 'netns', 'exec', ns, *args]

    def node(self, ns: str, module: str, *args: str) -> NodeProcess:
        p = NodeProcess(self.argv(ns, sys.executable, '-m', module, *args), self.env)
        self.procs.append(p)
        return p

    def clover(self, *args: str, env: dict | None = None, timeout: float = 90.0) -> subprocess.CompletedProcess:
        """A `clover` command on the operator side."""
        return subprocess.run(self.argv(self.operator, sys.executable, '-m', 'clover_bringup.cli', *args),
                              env=env or self.env, capture_output=True, text=True, timeout=timeout)

    def clover_bg(self, *args: str) -> subprocess.Popen:
        p = subprocess.Popen(self.argv(self.operator, sys.executable, '-m', 'clover_bringup.cli', *args),
                             env=self.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.popens.append(p)
        return p

    def clover_prewarmed(self, *args: str) -> subprocess.Popen:
        """`clover ARGS` on the operator side with Python's imports done ahead: it creates its DDS
        participant only when a line arrives on its stdin (so its timing does not hang on a slow start)."""
        p = subprocess.Popen(self.argv(self.operator, sys.executable, '-c', PREWARMED, *args), env=self.env,
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.popens.append(p)
        assert p.stdout.readline() == 'ready\n', p.stderr.read()
        return p

    def multicast_groups(self) -> list[str]:
        """IPv4 multicast groups joined on the operator's veth end (/proc/net/igmp of its namespace)."""
        text = subprocess.run(self.argv(self.operator, 'cat', '/proc/net/igmp'), capture_output=True, text=True,
                              timeout=10).stdout
        groups, device = [], None
        for line in text.splitlines()[1:]:
            if not line.startswith('\t'):
                device = line.split(':')[0].split()[1]
            elif device == OPERATOR_VETH:
                g = int(line.split()[0], 16).to_bytes(4, 'little')
                groups.append('.'.join(str(b) for b in g))
        return groups

    def rx_packets(self) -> int:
        """Packets received by the operator's end of the veth."""
        doc = json.loads(ip('-n', self.operator, '-s', '-j', 'link', 'show', OPERATOR_VETH).stdout)
        return doc[0]['stats64']['rx']['packets']

    def set_link(self, up: bool) -> None:
        ip('-n', self.robot, 'link', 'set', ROBOT_VETH, 'up' if up else 'down')


class Stream:
    """`clover echo imu/data_raw --json` on the operator side: (arrival time, header stamp) per message."""

    def __init__(self, hosts: TwoHosts) -> None:
        self.t_start = time.time()
        self.proc = hosts.clover_bg('echo', 'imu/data_raw', '--json', '--timeout', '60')
        self.samples: list[tuple[float, float]] = []
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            now = time.time()
            stamp = json.loads(line)['header']['stamp']
            self.samples.append((now, stamp['sec'] + stamp['nanosec'] * 1e-9))

    def count(self) -> int:
        return len(self.samples)

    def between(self, t0: float, t1: float) -> list[tuple[float, float]]:
        return [s for s in list(self.samples) if t0 <= s[0] < t1]


def go(p: subprocess.Popen) -> None:
    p.stdin.write('go\n')
    p.stdin.flush()


def shm_segments(pid: int) -> list[str]:
    """Fast DDS shared-memory files (/dev/shm/fastrtps_*) mapped by the process."""
    maps = Path(f'/proc/{pid}/maps').read_text()
    return sorted({line.split()[-1] for line in maps.splitlines() if '/dev/shm/fastrtps' in line})


@pytest.fixture
def hosts():
    remove_stale(PREFIX)
    h = TwoHosts(ros_domain())
    try:
        h.create()
        yield h
    finally:
        h.destroy()
        left = [ns for ns in (h.robot, h.operator) if ns in netns_names()]
        assert not left, f'namespaces not removed: {left}'


def test_driver_and_operator_on_two_hosts_survive_a_5s_link_cut(hosts, tmp_path):
    figures: dict[str, float] = {}
    link = tmp_path / 'clover-pty'
    truth_path = tmp_path / 'truth.json'
    ros = ['--ros-args', '--params-file', PARAMS]

    # robot side: virtual robot (its pty needs no network) and driver; operator side: analysis
    sim = hosts.node(hosts.robot, 'clover_sim.node', *ros, '-p', f'link:={link}', '-p', f'truth_json:={truth_path}',
                     '-p', 'auto_redock:=1.0')
    wait_until(lambda: link.exists() or not sim.alive(), 20, 'the virtual robot pty')
    assert sim.alive(), sim.output()[-2000:]
    driver = hosts.node(hosts.robot, 'clover_driver.node', *ros, '-p', f'port:={link}')
    analysis = hosts.node(hosts.operator, 'clover_analysis.node', *ros)

    # discovery over the veth: the operator's echo gets IMU samples from the other namespace
    stream = Stream(hosts)
    # the control starts once the local analysis node exists and has matched the driver's stream
    # (its readiness log line): the subscription it then checks for is a fact, not a race
    wait_until(lambda: re.search(r'\]: ready$', analysis.output(), re.M) or not analysis.alive(), 60,
               'the analysis node ready: ' + analysis.output()[-1500:])
    assert analysis.alive(), analysis.output()[-2000:]
    # control: a LOCALHOST participant on the operator side sees no driver. `clover topics` returns
    # as soon as discovery has resolved every node it knows (the local analysis node with its
    # readiness), so a long --timeout costs nothing when discovery is quick; one CI run with the
    # default 10 s listed no other node at all (no endpoint of the analysis node)
    localhost = subprocess.Popen(
        hosts.argv(hosts.operator, sys.executable, '-m', 'clover_bringup.cli', 'topics', '--json', '--timeout', '45'),
        env={**hosts.env, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True)
    hosts.popens.append(localhost)
    wait_until(lambda: stream.count() > 0 or stream.proc.poll() is not None, 30,
               'IMU samples on the operator side: ' + driver.output()[-1500:])
    figures['echo_start_to_first_sample_s'] = stream.samples[0][0] - stream.t_start
    assert '239.255.0.1' in hosts.multicast_groups(), hosts.multicast_groups()   # SPDP multicast on the veth
    out, err = localhost.communicate(timeout=120)      # its own --timeout (45 s) bounds it
    localhost_topics = json.loads(out)
    assert '/clover/imu/data_raw' in localhost_topics, err    # the local analysis node subscribes ...
    assert '/clover/imu/data' not in localhost_topics             # ... but the driver's topics are unseen
    assert '/clover/imu/mag' not in localhost_topics              # (the analysis node subscribes to
    assert '/clover/imu/temperature' not in localhost_topics      # robot/events and publishes /diagnostics
                                                                  # too: those are no sign of the driver)

    # the data crosses the veth: every IMU message the echo got arrived as (at least) one UDP packet
    time.sleep(1.0)
    n0, rx0 = stream.count(), hosts.rx_packets()
    time.sleep(2.0)
    n1, rx1 = stream.count(), hosts.rx_packets()
    figures['imu_rate_operator_hz'] = (n1 - n0) / 2.0
    figures['veth_rx_packets_per_s'] = (rx1 - rx0) / 2.0
    assert n1 - n0 > 0.75 * 2.0 * FUSION_RATE, f'{n1 - n0} IMU messages in 2 s'   # of the chip's 200
    assert rx1 - rx0 >= n1 - n0, (rx1 - rx0, n1 - n0)
    # ... and nobody uses Fast DDS shared memory (the namespaces share /dev/shm)
    for name, pid in (('sim', sim.proc.pid), ('driver', driver.proc.pid), ('analysis', analysis.proc.pid),
                      ('echo', stream.proc.pid)):
        assert shm_segments(pid) == [], (name, shm_segments(pid))

    # the experiment from the operator side: services, robot events and the analysis over the link,
    # once the driver and the analysis node (across the veth) both report ready
    r = hosts.clover('ready', '--nodes', 'clover_driver', 'clover_analysis', '--timeout', '60')
    assert r.returncode == 0, r.stdout + r.stderr + driver.output()[-1500:] + analysis.output()[-1500:]
    r = hosts.clover('jump', '--json', '--timeout', '60')
    assert r.returncode == 0, r.stderr + driver.output()[-1500:] + analysis.output()[-1500:]
    live = json.loads(r.stdout)
    wait_until(lambda: truth_path.exists() and json.loads(truth_path.read_text())['jumps'], 10, 'sim truth')
    truth = json.loads(truth_path.read_text())['jumps'][-1]
    assert live['efficiency'] == pytest.approx(truth['efficiency'], abs=0.015)
    assert live['flight_time'] == pytest.approx(truth['flight_time'], abs=0.005)

    # cut the link for 5 s mid-stream. A short echo is already receiving (it must report the gap);
    # `clover status` starts at the cut (a new participant: it must find no driver)
    for attempt in range(3):     # (on a loaded machine a new participant may take > 2 s to discover)
        watcher = hosts.clover_bg('echo', 'imu/data_raw', '--json', '--timeout', '2')
        if watcher.stdout.readline() != '':
            break
    assert watcher.poll() is None, watcher.stderr.read()
    threading.Thread(target=lambda: [None for _ in watcher.stdout], daemon=True).start()   # keep it drained
    status = hosts.clover_prewarmed('status', '--json', '--timeout', '2')
    time.sleep(0.5)
    t_cut = time.time()
    hosts.set_link(False)
    go(status)
    deadline = t_cut + CUT_S
    status_out = watcher_err = None
    t_status = t_watcher = None
    while time.time() < deadline:
        if t_status is None and status.poll() is not None:
            t_status, status_out = time.time(), status.stdout.read()
        if t_watcher is None and watcher.poll() is not None:
            t_watcher, watcher_err = time.time(), watcher.stderr.read()
        time.sleep(0.02)
    t_up = time.time()
    hosts.set_link(True)

    assert t_status is not None, 'clover status did not finish during the 5 s cut'
    assert status.returncode == 1, status_out
    assert json.loads(status_out) == {'success': False, 'message': 'no driver diagnostics (is `clover up` '
                                      'running in this ROS domain?)'}, status_out
    figures['status_reports_loss_after_s'] = t_status - t_cut
    assert t_watcher is not None, 'the short echo did not give up during the cut'
    assert watcher.returncode == 1 and 'no message on /clover/imu/data_raw for 2 s' in watcher_err, watcher_err
    figures['echo_reports_loss_after_s'] = t_watcher - t_cut
    during = stream.between(t_cut + 0.2, t_up)
    assert during == [], f'{len(during)} IMU messages arrived while the veth was down (not over the veth?)'

    # the stream resumes by itself: same echo process, same driver, the stamps carry on
    wait_until(lambda: stream.between(t_up, t_up + 60), 30, 'the stream to resume')
    first_after = stream.between(t_up, t_up + 60)[0]
    figures['stream_resumes_after_link_up_s'] = first_after[0] - t_up
    before = stream.between(0, t_cut)
    figures['stamp_gap_s'] = first_after[1] - before[-1][1]
    # echo subscribes reliably to the reliable publisher (as ros2 topic echo adapts its QoS): once
    # the link is back, the publisher re-sends what its history (qos.SENSOR_PUB: depth samples,
    # 5 s at the fusion mode's 100 Hz) still holds, older stamps first, then the current stream
    history_s = qos.SENSOR_PUB.depth / FUSION_RATE
    assert before[-1][1] < t_cut + 0.2 and first_after[1] > t_up - history_s - 0.5, \
        (before[-1], first_after, t_cut, t_up)
    stamps = [s for _, s in list(stream.samples)]
    backwards = [(i, a, b) for i, (a, b) in enumerate(zip(stamps, stamps[1:])) if b <= a]
    assert not backwards, f'IMU stamps not increasing at {len(backwards)} places: {backwards[:5]} of {len(stamps)}'
    time.sleep(1.0)
    t_rate = time.time()
    time.sleep(2.0)
    current = stream.between(t_rate, t_rate + 2.0)
    assert len(current) > 0.75 * 2.0 * FUSION_RATE, f'the stream did not resume at its rate: {len(current)} in 2 s'
    lag = sorted(arrival - stamp for arrival, stamp in current)[len(current) // 2]
    assert lag < 0.2, f'the resumed stream arrives {lag:.3f} s after its stamps (median): not current'

    # nothing crashed; the operator sees the driver again, and its serial link was never lost
    for name, p in (('sim', sim), ('driver', driver), ('analysis', analysis)):
        assert p.alive(), (name, p.output()[-2000:])
    assert stream.proc.poll() is None, stream.proc.stderr.read()
    r = hosts.clover('status', '--json', '--timeout', '10')
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc['values']['link'] == 'up'
    assert doc['values']['link_losses'] == '0' and doc['values']['reconnects'] == '0', \
        json.dumps({k: doc['values'].get(k) for k in ('link_losses', 'last_loss', 'reconnects', 'heartbeat_gap_max_ms',
                                                       'late_heartbeats', 'link_scheduling')})
    # (doc['last_jump'] is not checked: `clover status` waits only 0.2 s for the transient-local report)
    echo = hosts.clover_prewarmed('echo', 'imu/data_raw', '--once', '--json', '--timeout', '5')
    t0 = time.time()
    go(echo)
    out, err = echo.communicate(timeout=30)
    assert echo.returncode == 0, err
    figures['new_operator_participant_to_first_sample_s'] = time.time() - t0
    assert json.loads(out)['header']['frame_id'] == 'imu_link'

    # and a second jump works over the restored link
    r = hosts.clover('jump', '--json', '--timeout', '60')
    assert r.returncode == 0, r.stderr + driver.output()[-1500:]
    second = json.loads(r.stdout)
    assert second['index'] == live['index'] + 1
    truth = json.loads(truth_path.read_text())['jumps'][-1]
    assert second['efficiency'] == pytest.approx(truth['efficiency'], abs=0.015)

    stream.proc.send_signal(signal.SIGINT)
    for name, p in (('driver', driver), ('analysis', analysis), ('sim', sim)):
        assert p.stop() == 0, (name, p.output()[-2000:])
    print('two hosts:', json.dumps({k: round(v, 3) for k, v in figures.items()}))
