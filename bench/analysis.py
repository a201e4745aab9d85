"""Offline jump analysis speed as a multiple of real time (target >= 1000x), one run."""
import time

import numpy as np

from clover_analysis.detector import RobotFigures, analyze_arrays
from clover_sim.imu_synth import synthesize_session


def main() -> None:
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
    print(f'analysis: {len(st)} samples ({real:.0f} s at 150 Hz), {len(reports)} jumps in '
          f'{dt * 1e3:.1f} ms: {real / dt:.0f}x real time')


if __name__ == '__main__':
    main()
