"""The trace with the detected events marked (like the paper's Fig. 9E), matplotlib Agg."""
from __future__ import annotations

import numpy as np

from .detector.config import G


def plot_trace(path, stamps_ns, accel, reports, title: str = '') -> None:
    """Write a PNG of |a| (g) against time with release/take-off/landing lines per jump."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    t0 = stamps_ns[0]
    t = (np.asarray(stamps_ns) - t0) * 1e-9
    fig, ax = plt.subplots(figsize=(10, 4))
    ax.plot(t, np.asarray(accel)[:, 2] / G, lw=0.8, color='k', label='a_z')
    colors = {'t_release': 'tab:orange', 't_takeoff': 'tab:green', 't_landing': 'tab:red'}
    for r in reports:
        for key, c in colors.items():
            v = getattr(r, key)
            if np.isfinite(v):
                ax.axvline(v - t0 * 1e-9, color=c, lw=1, ls='--')
        if np.isfinite(r.flight_time):
            ax.annotate(f'#{r.index} {r.flight_time * 1e3:.0f} ms', (r.t_takeoff - t0 * 1e-9, 4.2),
                        fontsize=8)
    for key, c in colors.items():
        ax.plot([], [], color=c, ls='--', label=key[2:])
    ax.set_xlabel('time [s]')
    ax.set_ylabel('specific force [g]')
    ax.set_title(title)
    ax.legend(loc='upper right', fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
