"""Figure of an audio analysis: the level over the file, and each jump's take-off and landing."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import AnalysisInputError


def plot_audio(path: str | Path, x: np.ndarray, rate: int, an, title: str = '') -> Path:
    """Write a PNG: whitened level + background with the events; zooms of up to 4 jumps."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    jumps = an.jumps[:4]
    rows = 1 + len(jumps)
    fig, axes = plt.subplots(rows, 2, figsize=(11, 2.4 * rows), squeeze=False)
    top = plt.subplot2grid((rows, 2), (0, 0), colspan=2, fig=fig)
    axes[0, 0].remove()
    axes[0, 1].remove()
    env = an.envelope
    step = max(1, len(env.t) // 20000)
    top.plot(env.t[::step], env.level_db[::step], lw=0.4, color='0.4', label='whitened level')
    top.plot(env.t[::step], env.background_db[::step], lw=0.8, color='C2', label='background')
    for j in an.jumps:
        for t, c in ((j.t_release, 'C0'), (j.t_takeoff, 'C1'), (j.t_landing, 'C3')):
            top.axvline(t, color=c, lw=0.8)
    top.set_xlabel('t [s] (blue release, orange take-off, red landing)')
    top.set_ylabel('dB re full scale')
    top.set_title(title or f'{len(an.jumps)} jump(s)', fontsize=9)
    top.legend(fontsize=7, loc='upper right')
    for k, j in enumerate(jumps, start=1):
        for col, (t0, marks) in enumerate(((j.t_takeoff, (('foot engage', j.t_takeoff, 'C1'),
                                                           ('stopper', j.t_stopper, 'C4'))),
                                           (j.t_landing, (('landing', j.t_landing, 'C3'),)))):
            ax = axes[k, col]
            a, b = int((t0 - 0.01) * rate), int((t0 + 0.025) * rate)
            a, b = max(a, 0), min(b, len(x))
            tt = np.arange(a, b) / rate
            ax.plot((tt - t0) * 1e3, x[a:b], lw=0.5, color='0.2')
            for name, t, c in marks:
                ax.axvline((t - t0) * 1e3, color=c, lw=0.9, label=name)
            ax.set_xlabel(f'ms from {t0:.4f} s')
            ax.legend(fontsize=6, loc='upper right')
            ax.set_title(f'jump {j.index}: flight {1e3 * j.flight_time:.2f} ms' if col == 0 else '',
                         fontsize=8)
    fig.tight_layout()
    path = Path(path)
    try:
        fig.savefig(path, dpi=110)
    except (OSError, ValueError) as exc:
        raise AnalysisInputError(f'cannot write plot {path}: {getattr(exc, "strerror", None) or exc}') from None
    finally:
        plt.close(fig)
    return path
