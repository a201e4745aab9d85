"""CPU and memory of the whole `clover up --sim --record` process tree, composed vs separate, one run.

For each mode (`--composed`: every node in one process; `--separate`: one process per node),
one after the other in the same run, it starts the stack as the lab does (`clover up --sim
--record DIR --MODE`), waits for its `[up] ready:` line, lets it settle SETTLE s, then measures
two windows of WINDOW s each (default 20):
  - idle: the stream only (the robot docked, IMU at its rate);
  - jump: one `clover jump` started at the window's start (the operator CLI is not counted), so
    the analysis node and the recorder see a jump, not only a quiet stream.
For each window, over every process of the tree (the supervisor `clover up`, the node processes,
the driver's link process, the virtual robot's serving process):
  - CPU: the delta of utime + stime (/proc/<pid>/stat) summed over the tree / wall time, in % of
    one core (the machine has 2; 100 % = one core busy);
  - peak PSS: the largest sum of Pss (/proc/<pid>/smaps_rollup, shared pages split between the
    processes sharing them: what the tree costs the machine) of the samples taken every
    SAMPLE_EVERY s.
At the end of the run it also reads each process's VmHWM (its peak RSS since it started, start-up
imports included) and sums them (an upper bound: shared pages counted once per process). The
recording's imu/data_raw count checks that the stream really flowed, /proc/stat gives the whole
machine's busy share over each window (other work on this shared machine shows there).
Targets (issue 29, the composed mode): tree CPU <= 10 % of a core, peak RSS of the tree <= 200 MiB.
Run: .venv/bin/python bench/resources.py [WINDOW_S] [--rate=HZ] [--json]
(--rate: the IMU rate, `-p imu_rate:=HZ` to the sim and the driver; default config/sim.yaml's 100 Hz)
"""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from clover_msgs_py.dds_env import loopback_env  # noqa: E402
os.environ.update(loopback_env())   # the shipped loopback profile, as scripts/ros-env
os.environ.setdefault('ROS_DOMAIN_ID', '95')
os.environ.setdefault('ROS_LOG_DIR', '/tmp/clover-bench-ros-log')

from _figures import figure, main as bench_main, stop_stack  # noqa: E402

CLK_TCK = os.sysconf('SC_CLK_TCK')
RATE_HZ = 100                   # the BNO055 fusion rate, config/sim.yaml's imu_rate
MODES = ('composed', 'separate')
SETTLE = 5.0                    # s after ready: start-up transients out of the windows
SAMPLE_EVERY = 1.0              # s between PSS samples of the tree
TARGET_CPU, TARGET_MIB = 10.0, 200.0     # issue 29: % of one core, MiB for the whole tree
# what each process of the tree is, by its command line
ROLES = (('clover_bringup.composed', 'nodes (composed)'), ('clover_sim.node', 'sim'),
         ('clover_driver.node', 'driver'), ('clover_analysis.node', 'analysis'), (' record ', 'recorder'),
         ('serve_process', 'sim serving process'), ('link_process', 'driver link process'),
         (' up --sim', 'supervisor (clover up)'))


def tree(pid: int) -> list[int]:
    """`pid` and its living descendants."""
    out = [pid]
    try:
        for task in os.listdir(f'/proc/{pid}/task'):
            with open(f'/proc/{pid}/task/{task}/children') as f:
                for child in f.read().split():
                    out += tree(int(child))
    except OSError:
        pass
    return out


def cpu_seconds(pid: int) -> float:
    """utime + stime of one process (fields 14, 15 of /proc/<pid>/stat)."""
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def tree_cpu(pids: list[int]) -> dict[int, float]:
    out = {}
    for pid in pids:
        try:
            out[pid] = cpu_seconds(pid)
        except OSError:
            pass
    return out


def pss_kb(pid: int) -> int:
    with open(f'/proc/{pid}/smaps_rollup') as f:
        for line in f:
            if line.startswith('Pss:'):
                return int(line.split()[1])
    return 0


def status_kb(pid: int, key: str) -> int:
    with open(f'/proc/{pid}/status') as f:
        for line in f:
            if line.startswith(key + ':'):
                return int(line.split()[1])
    raise KeyError(key)


def machine_busy() -> tuple[int, int]:
    """(busy jiffies, total jiffies) of all CPUs from /proc/stat."""
    with open('/proc/stat') as f:
        v = [int(x) for x in f.readline().split()[1:]]
    return sum(v[:8]) - v[3] - v[4], sum(v[:8])


def role(pid: int) -> str:
    with open(f'/proc/{pid}/cmdline', 'rb') as f:
        cl = ' ' + f.read().replace(b'\0', b' ').decode(errors='replace')
    for key, name in ROLES:
        if key in cl:
            return name
    return cl.strip()[:40]


class PssSampler:
    """The tree's summed PSS every SAMPLE_EVERY s on a thread; `peak` is the largest sum seen."""

    def __init__(self, root: int) -> None:
        self.root, self.peak = root, 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(SAMPLE_EVERY):
            total = 0
            for pid in tree(self.root):
                try:
                    total += pss_kb(pid)
                except OSError:
                    pass
            self.peak = max(self.peak, total)

    def take(self) -> int:
        """The peak since the last take (the next window starts afresh)."""
        peak, self.peak = self.peak, 0
        return peak

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()


def window(root: int, seconds: float, sampler: PssSampler, during=None) -> dict:
    """CPU of the tree over `seconds` (per process and summed), the peak PSS in it; `during()`
    runs at its start (in a thread) and its result is returned as 'during'."""
    pids = tree(root)
    sampler.take()
    c0, m0, t0, ns0 = tree_cpu(pids), machine_busy(), time.monotonic(), time.time_ns()
    result: list = []
    worker = None
    if during is not None:
        worker = threading.Thread(target=lambda: result.append(during()), daemon=True)
        worker.start()
    time.sleep(seconds)                 # the measurement window itself: a duration
    if worker is not None:
        worker.join(60)
    c1, m1, t1, ns1 = tree_cpu(pids), machine_busy(), time.monotonic(), time.time_ns()
    wall = t1 - t0
    per = {pid: 100.0 * (c1[pid] - c0[pid]) / wall for pid in c0 if pid in c1}
    return {'wall_s': wall, 'wall_ns': (ns0, ns1), 'cpu_pct': sum(per.values()), 'per_pid_pct': per,
            'pss_peak_kb': sampler.take(), 'machine_busy_pct': 100.0 * (m1[0] - m0[0]) / max(1, m1[1] - m0[1]),
            'during': result[0] if result else None}


def run_mode(mode: str, seconds: float, tmp: Path, rate_hz: float = RATE_HZ) -> dict:
    py = sys.executable
    rec = tmp / mode / 'rec'
    rate = [] if rate_hz == RATE_HZ else ['--ros-args', '-p', f'imu_rate:={rate_hz:g}']
    up = subprocess.Popen([py, '-m', 'clover_bringup.cli', 'up', '--sim', f'--{mode}', '--record', str(rec),
                           '--run-dir', str(tmp / mode / 'run'), *rate], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          stdin=subprocess.DEVNULL, text=True, start_new_session=True)
    lines: list[str] = []
    ready = threading.Event()

    def pump() -> None:
        for line in up.stdout:
            lines.append(line.rstrip())
            if line.startswith('[up] ready'):
                ready.set()
    threading.Thread(target=pump, daemon=True).start()
    sampler = None
    try:
        if not ready.wait(90):
            raise RuntimeError(f'clover up --{mode} not ready in 90 s: ' + ' | '.join(lines[-5:]))
        time.sleep(SETTLE)
        sampler = PssSampler(up.pid)
        idle = window(up.pid, seconds, sampler)

        def jump():
            return subprocess.run([py, '-m', 'clover_bringup.cli', 'jump', '--json', '--timeout', '30'],
                                  capture_output=True, text=True, timeout=60)
        jumped = window(up.pid, seconds, sampler, jump)
        pids = tree(up.pid)
        roles = {pid: role(pid) for pid in pids}
        hwm = {pid: status_kb(pid, 'VmHWM') for pid in pids}
    finally:
        if sampler is not None:
            sampler.stop()
        stop_stack(up)
    j = jumped.pop('during')
    n_imu, span = count_imu(rec, *idle['wall_ns'])
    return {'idle': idle, 'jump': jumped, 'roles': roles, 'hwm_kb': hwm, 'processes': len(pids),
            'jump_ok': j is not None and j.returncode == 0, 'jump_err': '' if j is None else j.stderr.strip()[-200:],
            'imu_messages': n_imu, 'imu_rate_recorded': n_imu / span if span else 0.0}


def measure() -> dict:
    args = [a for a in sys.argv[1:] if not a.startswith('--')]
    seconds = float(args[0]) if args else 20.0
    rate_hz = next((float(a.split('=', 1)[1]) for a in sys.argv[1:] if a.startswith('--rate=')), RATE_HZ)
    tmp = Path(tempfile.mkdtemp(prefix='clover-bench-res-'))
    load = open('/proc/loadavg').read().split()[:3]
    modes = {mode: run_mode(mode, seconds, tmp, rate_hz) for mode in MODES}
    return {'window_s': seconds, 'rate_hz': rate_hz, 'modes': modes, 'cores': os.cpu_count(), 'loadavg': load}


def count_imu(rec_dir: Path, start_ns: int, end_ns: int) -> tuple[int, float]:
    """imu/data_raw messages recorded (receive time) in the idle window, and their time span: a
    jump's capture adds its 500 samples/s, so the stream's rate is checked where there is none."""
    from clover_msgs_py.bag import iter_raw
    files = sorted(rec_dir.glob('*/*.mcap')) or sorted(rec_dir.glob('*.mcap'))   # a bag directory inside
    if not files:
        return 0, 0.0
    times = [m.log_time for _, ch, m in iter_raw(files[0])
             if ch.topic.endswith('imu/data_raw') and start_ns <= m.log_time <= end_ns]
    if len(times) < 2:
        return len(times), 0.0
    return len(times), (times[-1] - times[0]) * 1e-9


def _mib(kb: float) -> float:
    return kb / 1024


def report(r: dict) -> None:
    print(f'clover up --sim --record at {r["rate_hz"]} Hz, two {r["window_s"]:g} s windows per mode '
          f'(idle stream; one clover jump), load average at the start {" ".join(r["loadavg"])}')
    for mode, m in r['modes'].items():
        print(f'--{mode}: {m["processes"]} processes; jump {"ok" if m["jump_ok"] else "FAILED " + m["jump_err"]}; '
              f'recorded {m["imu_messages"]} imu/data_raw in the idle window, {m["imu_rate_recorded"]:.1f} Hz')
        for name in ('idle', 'jump'):
            w = m[name]
            print(f'  {name:5s} tree CPU {w["cpu_pct"]:5.1f} % of a core, peak PSS {_mib(w["pss_peak_kb"]):6.1f} MiB '
                  f'(machine busy {w["machine_busy_pct"] * r["cores"]:.0f} % of a core)')
            if name == 'jump':
                for pid, pct in sorted(w['per_pid_pct'].items(), key=lambda kv: -kv[1]):
                    print(f'      {m["roles"].get(pid, pid)!s:28s} {pct:5.1f} %  peak RSS {_mib(m["hwm_kb"].get(pid, 0)):6.1f} MiB')
        print(f'  sum of peak RSS (VmHWM) over the tree: {_mib(sum(m["hwm_kb"].values())):.1f} MiB')
    c, s = r['modes']['composed'], r['modes']['separate']
    for name in ('idle', 'jump'):
        print(f'ratio composed / separate, {name}: CPU {c[name]["cpu_pct"] / s[name]["cpu_pct"]:.2f}, '
              f'peak PSS {c[name]["pss_peak_kb"] / s[name]["pss_peak_kb"]:.2f}')


def figures(r: dict) -> list:
    out = []
    c, s = r['modes']['composed'], r['modes']['separate']
    for name in ('idle', 'jump'):
        out.append(figure(f'resources: tree CPU, {name}, composed / separate ({r["window_s"]:g} s, {r["rate_hz"]} Hz)',
                          f'{c[name]["cpu_pct"]:.1f} / {s[name]["cpu_pct"]:.1f} % of a core '
                          f'= {c[name]["cpu_pct"] / s[name]["cpu_pct"]:.2f}', f'composed <= {TARGET_CPU:g} %',
                          c[name]['cpu_pct'] <= TARGET_CPU, c[name]['cpu_pct']))
        out.append(figure(f'resources: tree peak PSS, {name}, composed / separate',
                          f'{_mib(c[name]["pss_peak_kb"]):.0f} / {_mib(s[name]["pss_peak_kb"]):.0f} MiB '
                          f'= {c[name]["pss_peak_kb"] / s[name]["pss_peak_kb"]:.2f}', f'composed <= {TARGET_MIB:g} MiB',
                          _mib(c[name]['pss_peak_kb']) <= TARGET_MIB, _mib(c[name]['pss_peak_kb'])))
    hc, hs = (_mib(sum(m['hwm_kb'].values())) for m in (c, s))
    out.append(figure('resources: sum of peak RSS (VmHWM) over the tree, composed / separate',
                      f'{hc:.0f} / {hs:.0f} MiB = {hc / hs:.2f}', f'composed <= {TARGET_MIB:g} MiB',
                      hc <= TARGET_MIB, hc))
    for mode, m in r['modes'].items():
        out.append(figure(f'resources: recorded imu/data_raw rate in the idle window, {mode} (check)', f'{m["imu_rate_recorded"]:.1f} Hz',
                          f'{r["rate_hz"]} Hz', abs(m['imu_rate_recorded'] - r['rate_hz']) < 0.02 * r['rate_hz'],
                          m['imu_rate_recorded']))
    return out


if __name__ == '__main__':
    bench_main(measure, report, figures)
