"""Time one jump and a 12-parameter x 21-value sweep of the dynamical model against the targets."""
import time

import numpy as np

import clover_sim.model as M

JUMP_TARGET_S = 0.020
SWEEP_TARGET_S = 5.0
SWEEP_PARAMETERS = ('a', 'c', 'g', 'I1', 'l0', 'm1', 'm2', 'm3', 'm4', 'm5', 'p', 'q')


def main() -> None:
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
    print(f'one jump (paper, damped, 401 samples): {1e3 * jump:7.2f} ms   target <= {1e3 * JUMP_TARGET_S:.0f} ms   '
          f'{"ok" if jump <= JUMP_TARGET_S else "SLOW"}')
    print(f'sweep {len(SWEEP_PARAMETERS)} parameters x {len(fractions)} values (0..100 %, undamped): '
          f'{sweep:5.2f} s   target <= {SWEEP_TARGET_S:.0f} s   {"ok" if sweep <= SWEEP_TARGET_S else "SLOW"}'
          f'   ({failed} points without a jump)')


if __name__ == '__main__':
    main()
