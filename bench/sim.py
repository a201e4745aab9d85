"""Bench: IMU timing jitter of the virtual robot at 150 Hz over its pty, and fast-mode speed.

Starts `clover sim` (real time), streams IMU at 150 Hz for DURATION s, timestamps each frame's
arrival with time.monotonic() and prints p50/p99 of |inter-sample interval - 1/150 s| (the
target is p99 <= 2 ms), plus the sim's own write lateness; then times a jump in --fast mode.
"""
import sys
import time

import numpy as np

from clover_msgs_py.protocol import ArmCmd, Event, EventKind, ImuSample, ReelWind, StreamConfig
from clover_sim.imu_synth import synthesize_session
from clover_sim.testing import ProtocolClient, SimProcess

DURATION = float(sys.argv[1]) if len(sys.argv) > 1 else 20.0


def main() -> None:
    with SimProcess('--watchdog-ms', '600000') as sim:
        with ProtocolClient(sim.port) as c:
            c.hello()
            c.command(lambda i: StreamConfig(cmd_id=i, rate_hz=150, fields=7))
            c.frames.clear()
            t_end = time.monotonic() + DURATION
            while time.monotonic() < t_end:
                c.poll(0.001)
            arrivals = np.array([t for t, f in c.frames if isinstance(f.message, ImuSample)])
            stamps = np.array([f.message.t_us for _, f in c.frames if isinstance(f.message, ImuSample)])
        sim.stop()
        timing = sim.truth().get('timing', {})
    err = np.abs(np.diff(arrivals) - 1 / 150) * 1e3
    print(f'IMU 150 Hz over the pty, {len(arrivals)} frames in {DURATION:g} s '
          f'(stamp interval {np.median(np.diff(stamps)):.0f} us)')
    print(f'  arrival interval error: p50 {np.percentile(err, 50):.3f} ms, p99 {np.percentile(err, 99):.3f} ms, '
          f'max {err.max():.3f} ms')
    print(f'  sim write lateness: p50 {timing.get("lateness_p50_ms", float("nan")):.3f} ms, '
          f'p99 {timing.get("lateness_p99_ms", float("nan")):.3f} ms')

    with SimProcess('--watchdog-ms', '600000', fast=True) as sim:
        with ProtocolClient(sim.port) as c:
            c.hello()
            t0 = time.monotonic()
            c.command(lambda i: StreamConfig(cmd_id=i, rate_hz=150, fields=7))
            c.command(lambda i: ArmCmd(cmd_id=i))
            c.command(lambda i: ReelWind(cmd_id=i, speed_permille=1000, max_duration_ms=65535))
            c.wait_for(lambda m: isinstance(m, Event) and m.kind == EventKind.LANDING, timeout=30)
            wall = time.monotonic() - t0
        truth = sim.wait_truth(1)['jumps'][0]
    print(f'--fast (x10) over the pty: wind + jump to landing, {truth["t_landing"]:.2f} s sim in {wall:.2f} s wall')
    t0 = time.perf_counter()
    s = synthesize_session(3)
    wall = time.perf_counter() - t0
    print(f'synthesize_session(3): {len(s.samples)} samples, {s.times[-1]:.1f} s sim in {wall:.2f} s '
          f'({s.times[-1] / wall:.0f}x real time)')


if __name__ == '__main__':
    main()
