"""Time one jump and a 12-parameter x 21-value sweep of the dynamical model against the targets."""
import time

import numpy as np

import clover_model as M
from _figures import figure, main as bench_main

JUMP_TARGET_S = 0.020
SWEEP_TARGET_S = 5.0
SWEEP_PARAMETERS = ('a', 'c', 'g', 'I1', 'l0', 'm1', 'm2', 'm3', 'm4', 'm5', 'p', 'q')


def measure() -> dict:
    params = M.load_params()
    M.simulate_jump(params)  # warm-up (imports, caches)
    n = 50
    t0 = time.perf_counter()
    for _ in range(n):
        M.simulate_jump(params)
    jump = (time.perf_counter() - t0) / n
    fractions = np.linspace(0.0, 1.0, 21)
    t0 = time.perf_counter()
    failed = 0
    for name in SWEEP_PARAMETERS:
        failed += int(np.isnan(M.proportional_sweep(params.replace(mu_c=0.0), name, fractions).efficiency).sum())
    sweep = time.perf_counter() - t0
    return {'jump_s': jump, 'sweep_s': sweep, 'parameters': len(SWEEP_PARAMETERS), 'values': len(fractions),
            'failed': failed}


def report(r: dict) -> None:
    jump, sweep = r['jump_s'], r['sweep_s']
    print(f'one jump (paper, damped, 401 samples): {1e3 * jump:7.2f} ms   target <= {1e3 * JUMP_TARGET_S:.0f} ms   '
          f'{"ok" if jump <= JUMP_TARGET_S else "SLOW"}')
    print(f'sweep {r["parameters"]} parameters x {r["values"]} values (0..100 %, undamped): '
          f'{sweep:5.2f} s   target <= {SWEEP_TARGET_S:.0f} s   {"ok" if sweep <= SWEEP_TARGET_S else "SLOW"}'
          f'   ({r["failed"]} points without a jump)')


def figures(r: dict) -> list:
    return [
        figure('model: one jump (paper, damped, 401 samples)', f'{1e3 * r["jump_s"]:.2f} ms',
               f'<= {1e3 * JUMP_TARGET_S:.0f} ms', r['jump_s'] <= JUMP_TARGET_S, r['jump_s']),
        figure(f'model: sweep {r["parameters"]} x {r["values"]} (0..100 %, undamped)', f'{r["sweep_s"]:.2f} s',
               f'<= {SWEEP_TARGET_S:.0f} s', r['sweep_s'] <= SWEEP_TARGET_S, r['sweep_s']),
    ]


if __name__ == '__main__':
    bench_main(measure, report, figures)
