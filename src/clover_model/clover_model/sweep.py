"""One-parameter sensitivity sweeps (the paper's Fig. 7: efficiency vs one parameter)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from .errors import ModelError, ParameterError
from .jump import simulate_jump
from .params import Params, names

# Fig. 7 varies these proportionally (0..100 % of the table value), theta0 on its own axis.
FIG7_PARAMETERS = ('a', 'c', 'g', 'I1', 'I2', 'l0', 'm1', 'm2', 'm3', 'm4', 'm5', 'p', 'q')


@dataclass(frozen=True, eq=False)
class SweepResult:
    """Jump figures for each value of one parameter; NaN where the robot does not jump."""

    name: str
    values: np.ndarray
    efficiency: np.ndarray
    v0: np.ndarray
    push_time: np.ndarray
    errors: tuple[str | None, ...]  # the reason for each NaN, None where it jumped

    def to_dict(self) -> dict:
        """JSON-ready rows (NaN as None)."""
        def f(x):
            return None if not np.isfinite(x) else float(x)
        return {'name': self.name, 'rows': [
            {'value': float(v), 'efficiency': f(e), 'v0': f(s), 'push_time': f(t), 'error': err}
            for v, e, s, t, err in zip(self.values, self.efficiency, self.v0, self.push_time,
                                       self.errors)]}


def sweep(params: Params, name: str, values: Sequence[float], mechanics: str = 'paper',
          progress: Callable[[int, int], None] | None = None) -> SweepResult:
    """Simulate one jump per value of parameter `name`; invalid values give NaN, not an error."""
    if name not in names():
        raise ParameterError(f'unknown parameter {name!r}; known: {", ".join(names())}')
    vals = np.asarray(values, dtype=float)
    n = len(vals)
    eta, v0, toff = np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan)
    errors: list[str | None] = []
    for i, v in enumerate(vals):
        try:
            r = simulate_jump(params.replace(**{name: float(v)}), mechanics, samples=2)
            eta[i], v0[i], toff[i] = r.efficiency, r.v0, r.push_time
            errors.append(None)
        except ModelError as exc:
            errors.append(str(exc))
        if progress is not None:
            progress(i + 1, n)
    return SweepResult(name=name, values=vals, efficiency=eta, v0=v0, push_time=toff,
                       errors=tuple(errors))


def proportional_sweep(params: Params, name: str, fractions: Sequence[float],
                       mechanics: str = 'paper', progress=None) -> SweepResult:
    """Sweep `name` over fractions of its current value (Fig. 7's 0..100 % axis)."""
    base = getattr(params, name) if name in names() else None
    if base is None:
        raise ParameterError(f'unknown parameter {name!r}; known: {", ".join(names())}')
    return sweep(params, name, np.asarray(fractions, dtype=float) * base, mechanics, progress)
