"""Each effect of the mechanical IMU model alone at the edge of its range: the detector's errors.

All other effects at their nominal (mid-range) values; every row is its own set of seeded
sessions (3 jumps each, handling between them). Prints a Markdown table (docs/analysis.md).
Usage: bench/analysis_edges.py [--sessions N]
"""
import argparse
import sys
import time

import numpy as np

from clover_analysis.detector import RobotFigures, analyze_arrays
from clover_sim.domain import DOMAIN, generate
from clover_sim.mechanics import RANGES, MechConfig

NOMINAL = {**{k: getattr(MechConfig(), k) for k in RANGES},
           'imu_rate': 150.0, 'tilt_deg': 5.0, 'accel_noise': 0.05, 'gap_rate': 0.0, 'gap_len': (2, 8),
           'mu_scale': 1.0, 'vib_g': 0.06, 'vib_hz': 47.0}
SKIP = {'ring_azimuth'}           # a direction, no edge


def edges():
    yield 'nominal (all mid-range)', {}
    for name, (lo, hi, _) in list(RANGES.items()) + list(DOMAIN.items()):
        if name in SKIP:
            continue
        if name == 'imu_rate':
            yield 'imu_rate = 100', {name: 100.0}
            yield 'imu_rate = 200', {name: 200.0}
        elif name == 'gap_len':
            yield 'gaps 0.2/s of 8 samples', {'gap_rate': 0.2, 'gap_len': (8, 8)}
        elif name == 'gap_rate':
            continue
        else:
            yield f'{name} = {lo:g}', {name: int(lo) if name == 'bounces' else lo}
            yield f'{name} = {hi:g}', {name: int(hi) if name == 'bounces' else hi}


def score(fixed: dict, sessions: int, fig) -> dict:
    ft, eff, missing, false = [], [], 0, 0
    for seed in range(sessions):
        s = generate(5000 + seed, fixed={**NOMINAL, **fixed}, handling=1)
        reps = analyze_arrays(s.stamps_ns, s.accel, None, fig)
        used = set()
        for tj in s.jumps:
            hit = [i for i, r in enumerate(reps) if abs(r.t_takeoff - tj.t_takeoff) < 0.1]
            if not hit:
                missing += 1
                continue
            used.add(hit[0])
            ft.append(reps[hit[0]].flight_time - tj.flight_time)
            eff.append(reps[hit[0]].efficiency - tj.efficiency)
        false += len(reps) - len(used)
    ft, eff = np.abs(ft) * 1e3, np.abs(eff) * 100
    return {'n': len(ft) + missing, 'missing': missing, 'false': false,
            'ft_med': float(np.median(ft)), 'ft_p95': float(np.percentile(ft, 95)),
            'ft_max': float(ft.max()), 'eff_max': float(eff.max())}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--sessions', type=int, default=10)
    args = ap.parse_args()
    fig = RobotFigures.load()
    t0 = time.perf_counter()
    print('| effect at its edge | jumps | missed / false | flight error median / p95 / max (ms) '
          '| efficiency error max (pp) |')
    print('|---|---|---|---|---|')
    for label, fixed in edges():
        r = score(fixed, args.sessions, fig)
        print(f'| {label} | {r["n"]} | {r["missing"]} / {r["false"]} | {r["ft_med"]:.2f} / '
              f'{r["ft_p95"]:.2f} / {r["ft_max"]:.2f} | {r["eff_max"]:.2f} |', flush=True)
    print(f'({time.perf_counter() - t0:.0f} s)', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
