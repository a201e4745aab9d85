"""Offline jump analysis speed as a multiple of real time (target >= 1000x), one run. --json: bench/run."""
import time

import numpy as np

from clover_analysis.detector import RobotFigures, analyze_arrays
from clover_sim.imu_synth import synthesize_session

from _figures import figure, main as bench_main

TARGET_X = 1000


def measure() -> dict:
    s = synthesize_session(3, seed=0)
    st = np.array([x.t_us for x in s.samples], np.int64) * 1000
    a = np.array([[x.ax, x.ay, x.az] for x in s.samples], float) / 100.0
    sat = np.array([x.sat & 7 for x in s.samples]) != 0
    reps = 60                                   # ~10 min of recording with 180 jumps
    span = st[-1] - st[0] + 6_666_667
    st = np.concatenate([st + k * span for k in range(reps)])
    a, sat = np.tile(a, (reps, 1)), np.tile(sat, reps)
    fig = RobotFigures.load()
    t0 = time.perf_counter()
    reports = analyze_arrays(st, a, sat, fig)
    dt = time.perf_counter() - t0
    real = (st[-1] - st[0]) * 1e-9
    return {'samples': len(st), 'real_s': real, 'jumps': len(reports), 'wall_s': dt, 'x_real_time': real / dt}


def report(r: dict) -> None:
    print(f'analysis: {r["samples"]} samples ({r["real_s"]:.0f} s at 150 Hz), {r["jumps"]} jumps in '
          f'{r["wall_s"] * 1e3:.1f} ms: {r["x_real_time"]:.0f}x real time')


def figures(r: dict) -> list:
    return [figure(f'analysis: offline speed ({r["real_s"] / 60:.1f} min, {r["jumps"]} jumps)',
                   f'{r["x_real_time"]:,.0f}x real time ({r["real_s"]:.0f} s of data in {1e3 * r["wall_s"]:.0f} ms)',
                   f'>= {TARGET_X}x', r['x_real_time'] >= TARGET_X, r['x_real_time'])]


if __name__ == '__main__':
    bench_main(measure, report, figures)
