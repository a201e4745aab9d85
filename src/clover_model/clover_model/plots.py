"""Matplotlib figures of the model (Agg backend); imported only when a --plot is requested."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from . import geometry  # noqa: E402
from .equilibria import find_equilibria  # noqa: E402
from .errors import OutputError  # noqa: E402
from .jump import JumpResult  # noqa: E402
from .params import Params  # noqa: E402
from .portrait import trajectory, vector_field  # noqa: E402
from .sweep import SweepResult  # noqa: E402


def _save(fig, path: str | Path) -> Path:
    """Write a figure, turning file-system errors into a one-line OutputError."""
    path = Path(path)
    try:
        fig.savefig(path, dpi=120, bbox_inches='tight')
    except (OSError, ValueError) as exc:
        raise OutputError(f'cannot write plot {path}: {getattr(exc, "strerror", None) or exc}') from None
    finally:
        plt.close(fig)
    return path


def plot_sweep(result: SweepResult, path: str | Path, unit: str = '') -> Path:
    """Efficiency vs the swept parameter (Fig. 7 style)."""
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(result.values, 100 * result.efficiency, 'o-', ms=3)
    ax.set_xlabel(f'{result.name} [{unit}]' if unit else result.name)
    ax.set_ylabel('efficiency $\\eta$ [%]')
    ax.set_title(f'Sensitivity of $\\eta$ to {result.name}')
    ax.grid(True, alpha=0.3)
    return _save(fig, path)


def plot_portrait(params: Params, path: str | Path, mechanics: str = 'paper',
                  theta0s: Sequence[float] | None = None) -> Path:
    """Phase portrait (Fig. 6): undamped streamlines, damped and undamped release trajectories."""
    lo = max(geometry.theta_min(params) + 1e-3, -0.1)
    th0s = list(theta0s) if theta0s is not None else [params.theta0, 0.4, 0.8, 1.2, 1.33, 1.45]
    trajs = []
    for th0 in th0s:
        for mu in (0.0, params.mu_c):
            trajs.append(trajectory(params.replace(mu_c=mu), th0, mechanics=mechanics, t_end=0.5))
    wmax = max(float(np.max(np.abs(t.theta_dot))) for t in trajs) * 1.1 or 1.0
    fig, ax = plt.subplots(figsize=(7, 5))
    TH, W = np.meshgrid(np.linspace(lo, math.pi / 2, 60), np.linspace(-wmax, wmax, 60))
    U, V = vector_field(params, TH, W, mechanics)
    ax.streamplot(TH, W, U, V, color='0.8', density=1.2, linewidth=0.6, arrowsize=0.6)
    for t in trajs:
        damped = t.mu_c > 0
        ax.plot(t.theta, t.theta_dot, '-' if damped else '--', lw=1.4 if damped else 0.9,
                color='C3' if damped else 'C0')
    for e in find_equilibria(params, mechanics):
        ax.plot(e.theta, 0, 'x' if e.kind == 'saddle' else 'o', color='k', ms=7)
        ax.annotate(f'{e.kind} {e.theta:.3g}', (e.theta, 0), textcoords='offset points',
                    xytext=(4, 6), fontsize=8)
    ax.plot([], [], 'C3-', label=f'damped, $\\mu_C$ = {params.mu_c:.4g} N m')
    ax.plot([], [], 'C0--', label='undamped')
    ax.set_xlim(lo, math.pi / 2)
    ax.set_ylim(-wmax, wmax)
    ax.set_xlabel('$\\theta$ [rad]')
    ax.set_ylabel('$\\dot\\theta$ [rad/s]')
    ax.set_title(f'Phase portrait ({mechanics} mechanics)')
    ax.legend(loc='lower left', fontsize=8)
    return _save(fig, path)


def plot_curves(results: Sequence[JumpResult], path: str | Path) -> Path:
    """Kinematic curves of jumps (Fig. 5/8 style): h, h', h'', F_N and F_y vs time."""
    fig, axes = plt.subplots(4, 1, figsize=(7, 9), sharex=True)
    for r in results:
        c = r.curves
        label = f'$\\mu_C$ = {r.params.mu_c:.4g}'
        t_fl = np.linspace(0.0, r.flight_time, 200)
        axes[0].plot(c.t, c.h, label=label)
        axes[0].plot(c.t[-1] + t_fl, c.h[-1] + r.flight_height(t_fl), ':', color='0.5')
        axes[1].plot(c.t, c.hdot, label=label)
        axes[1].axhline(r.v0, ls=':', lw=0.8, color='0.4')
        axes[2].plot(c.t, c.hddot, label=label)
        axes[3].plot(c.t, c.F_N, label=f'$F_N$, {label}')
        axes[3].plot(c.t, c.F_y, '--', label=f'$F_y$, {label}')
        for ax in axes:
            ax.axvline(r.push_time, lw=0.6, color='0.6')
    axes[0].set_ylabel('$h$ [m]')
    axes[1].set_ylabel('$\\dot h$ [m/s]')
    axes[2].set_ylabel('$\\ddot h$ [m/s$^2$]')
    axes[3].set_ylabel('force [N]')
    axes[3].set_xlabel('t [s] (take-off at the vertical lines; dotted: ballistic flight)')
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_xlim(0, max(r.push_time for r in results) * 1.6)
    return _save(fig, path)


def plot_sensitivity(opt, sweeps, path: str | Path) -> Path:
    """Objective vs each free design variable around an optimum; infeasible points hollow."""
    n = max(1, len(sweeps))
    cols = min(3, n)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.2 * rows), squeeze=False)
    pb = opt.problem
    scale, ylabel = (100.0, '$\\eta$ [%]') if pb.objective == 'efficiency' else (1.0, 'apex [m]')
    best = opt.best.objective(pb.objective) * scale
    x_opt = opt.params.to_dict()
    for ax, s in zip(axes.flat, sweeps):
        ax.plot(s.values, s.objective * scale, '-', color='0.6', lw=0.8)
        ax.plot(s.values[s.feasible], s.objective[s.feasible] * scale, 'o', ms=3, color='C0',
                label='feasible')
        ax.plot(s.values[~s.feasible], s.objective[~s.feasible] * scale, 'o', ms=3, mfc='none',
                color='C3', label='violates a constraint')
        ax.axvline(x_opt[s.name], color='k', lw=0.7)
        ax.axhline(best, color='k', lw=0.5, ls=':')
        ax.set_xlabel(s.name)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    for ax in list(axes.flat)[len(sweeps):]:
        ax.axis('off')
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f'{pb.objective} around the optimum ({pb.mechanics} mechanics, '
                 f'{"damped" if pb.damped else "undamped"}); active: {", ".join(opt.active)}',
                 fontsize=9)
    fig.tight_layout()
    return _save(fig, path)
