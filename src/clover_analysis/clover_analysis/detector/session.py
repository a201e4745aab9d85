"""Session statistics over the complete jumps, with the mu_c the model needs for their mean."""
from __future__ import annotations

import math

import numpy as np

import clover_model as model
from clover_msgs_py.contract.report import JumpReport, SessionStats


def _mean_std(values: list[float]) -> tuple[float, float]:
    if not values:
        return math.nan, math.nan
    a = np.asarray(values, dtype=float)
    return float(a.mean()), float(a.std(ddof=1)) if len(a) > 1 else 0.0


def session_stats(reports: list[JumpReport], params=None) -> SessionStats:
    """Mean/std (sample, ddof 1) of flight time, v0, efficiency; mu_c_fit if params are given."""
    done = [r for r in reports if r.complete and math.isfinite(r.flight_time)]
    ft = _mean_std([r.flight_time for r in done])
    v0 = _mean_std([r.v0 for r in done])
    eff = _mean_std([r.efficiency for r in done])
    mu = math.nan
    if params is not None and done:
        try:
            mu = float(model.fit_friction(params, ft[0]).mu_c)
        except model.ModelError:
            mu = math.nan     # the mean is outside what the model can reach with mu_c >= 0
    return SessionStats(n_jumps=len(done), flight_time_mean=ft[0], flight_time_std=ft[1],
                        v0_mean=v0[0], v0_std=v0[1], efficiency_mean=eff[0],
                        efficiency_std=eff[1], mu_c_fit=mu)
