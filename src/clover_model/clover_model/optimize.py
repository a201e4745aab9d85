"""Design optimisation: the band and linkage geometry that maximise efficiency or apex height.

The paper ends by conjecturing "an optimum spring force-strain curve for maximum mechanical
conversion efficiency for the masses and geometry of the linkage". This module searches for it
with the model we have, under the limits a builder states.

Design vector (SI units, per dyad like Params):
  a, c, theta0  linkage geometry (leg length, fixed leg separation, latch angle)
  l0            band natural (cut) length
  A0            total band cross-section of one dyad = n_bands x strip cross-section
  m1            foot mass (fixed unless its bound is opened: the builder states it)
The band material (TheraBand latex, C1, C2) is kept: a different strength of TheraBand is a
different thickness, i.e. a different A0.

Mass model (so that a longer leg or a bigger band is not free): the legs are a carbon-fibre
profile, so m2, m4 scale with a and I1, I2 (= m a^2/12 for the demonstrator) with a^3; the band
mass difference to the demonstrator's band, rho_latex (A0 l0 - A0' l0'), is added to the knee
mass m3 (the band is anchored at the knees). With the demonstrator's own design the model gives
the demonstrator's parameters exactly.

Constraints (each g >= 0 when satisfied):
  latch       the latch holding force, DYADS x (net static torque / dh/dtheta) at theta0, is at
              most latch_force_max [N, whole robot]
  winding     the reel must compress the linkage through the thrust peak: the largest force
              DYADS x G(theta) / (dh/dtheta) on [theta0, pi/2) is at most winding_force_max
              [N, whole robot] (demonstrator: 6.6 N)
  strain      the band stretch at theta0 (its largest) is at most strain_max
  prestretch  the stretch at full extension (theta = pi/2) lies within the prestretch bounds
  release     no blockage near the saddle point: the net static torque beats release_factor x
              the joints' Coulomb friction mu_c on all of [theta0 - release_tolerance, theta0],
              so a latch that lets go up to release_tolerance early (lax tolerances) still jumps
  first_law   the take-off kinetic energy E_K cannot exceed the band energy released up to
              take-off minus the gravitational energy gained, E_P(theta0) - E_P(theta_off) - dV.
              The paper mechanics (fixed-b thrust, (m_T - m1) h' momentum) does not conserve
              energy and can break this; without the constraint the optimiser exploits the
              approximation and reports efficiencies above 100 %. The demonstrator uses 98.7 %
              of the allowance. The exact mechanics meets it by construction.
  apex        the jump rises at least apex_min [m] (default 0: off), e.g. to ask for the most
              efficient design that still jumps as high as the demonstrator
Search: a seeded Sobol screening of the box, then SLSQP from the best screened points (scaled
variables, finite-difference gradients); deterministic for a given seed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable, Mapping, Sequence

import numpy as np
from scipy.optimize import minimize
from scipy.stats import qmc

from . import band, dynamics, geometry
from .errors import ModelError, ParameterError
from .jump import simulate_jump
from .params import DYADS, Params, names

OBJECTIVES = ('efficiency', 'apex')
VARIABLES = ('a', 'c', 'theta0', 'l0', 'A0', 'm1')
RHO_LATEX = 930.0  # kg/m^3, natural-rubber latex (TheraBand ~0.92-0.95 g/cm^3)

# Manufacturable ranges (the demonstrator sits inside each): see docs/optimize.md.
DEFAULT_BOUNDS: dict[str, tuple[float, float]] = {
    'a': (0.040, 0.100),       # m: carbon-fibre leg cut to length, robot envelope
    'c': (0.020, 0.080),       # m: knee part / band anchorage spacing
    'theta0': (0.020, 0.600),  # rad: trigger length sets theta0; below ~1 deg is not settable
    'l0': (0.040, 0.160),      # m: band cut length
    'strip': (2.0e-6, 14.0e-6),  # m^2: one strip, width 4..25 mm x TheraBand gauge 0.15..0.6 mm
    'n_bands': (1, 3),         # strips per dyad (stacked)
    'm1': (math.nan, math.nan),  # kg: the builder's foot mass; NaN = the base parameters' value
    'prestretch': (0.0, 1.0),  # stretch at full extension: <= 1 = slack at the leg stopper
}
BOUND_NAMES = tuple(DEFAULT_BOUNDS)


@dataclass(frozen=True)
class Limits:
    """The builder's constraints (see the module docstring)."""

    latch_force_max: float = 3.0     # N, whole robot, the latch pin's rated holding force
    winding_force_max: float = 10.0  # N, whole robot, what the reel and its thread can pull
    strain_max: float = 3.0          # band stretch lambda; the paper's range of interest is < 3
    release_tolerance: float = 0.02  # rad, how early a lax latch may let go
    release_factor: float = 1.0      # multiple of mu_c the release torque must reach
    apex_min: float = 0.0            # m, smallest acceptable apex (0: no requirement)

    def __post_init__(self) -> None:
        for k, v in self.__dict__.items():
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ParameterError(f'limit {k} must be a finite number >= 0, got {v!r}')
        if self.strain_max <= 1.0:
            raise ParameterError(f'limit strain_max must exceed 1, got {self.strain_max:g}')


LIMIT_NAMES = tuple(Limits.__dataclass_fields__)
CONSTRAINTS = ('latch', 'winding', 'strain', 'prestretch_min', 'prestretch_max', 'release', 'first_law',
               'apex')


@dataclass(frozen=True)
class Problem:
    """One optimisation problem: base parameters, objective, mechanics, bounds and limits."""

    base: Params
    objective: str = 'efficiency'
    mechanics: str = 'paper'
    damped: bool = False  # False: mu_c = 0 in the jump (the paper's theoretical efficiency)
    bounds: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    limits: Limits = Limits()

    def __post_init__(self) -> None:
        if self.objective not in OBJECTIVES:
            raise ParameterError(f'unknown objective {self.objective!r}; choose one of '
                                 f'{", ".join(OBJECTIVES)}')
        dynamics.check_mechanics(self.mechanics)
        merged = dict(DEFAULT_BOUNDS)
        for k, v in dict(self.bounds).items():
            if k not in DEFAULT_BOUNDS:
                raise ParameterError(f'unknown bound {k!r}; known: {", ".join(BOUND_NAMES)}')
            merged[k] = v
        lo, hi = merged['m1']
        if math.isnan(lo) or math.isnan(hi):
            merged['m1'] = (self.base.m1, self.base.m1)
        for k, (lo, hi) in merged.items():
            if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi or lo < 0:
                raise ParameterError(f'bound {k}={lo:g}:{hi:g} must be finite, >= 0 and lo <= hi')
        nlo, nhi = merged['n_bands']
        if nlo != int(nlo) or nhi != int(nhi) or nlo < 1:
            raise ParameterError(f'bound n_bands={nlo:g}:{nhi:g} must be whole numbers >= 1')
        if merged['strip'][0] <= 0 or merged['a'][0] <= 0 or merged['l0'][0] <= 0:
            raise ParameterError('bounds of a, l0 and strip must be > 0')
        if merged['theta0'][1] >= 0.5 * math.pi or merged['theta0'][0] < 0:
            raise ParameterError('bound theta0 must lie within [0, pi/2) (negative = inverted knee)')
        object.__setattr__(self, 'bounds', merged)

    def variable_bounds(self) -> dict[str, tuple[float, float]]:
        """Box of the design vector; A0 spans n_bands x strip."""
        b = self.bounds
        slo, shi = b['strip']
        nlo, nhi = b['n_bands']
        return {'a': b['a'], 'c': b['c'], 'theta0': b['theta0'], 'l0': b['l0'],
                'A0': (nlo * slo, nhi * shi), 'm1': b['m1']}

    def free(self) -> tuple[str, ...]:
        """The design variables with an open range (lo < hi)."""
        vb = self.variable_bounds()
        return tuple(k for k in VARIABLES if vb[k][1] > vb[k][0])


def band_layout(A0: float, strip: tuple[float, float], n_bands: tuple[int, int]) -> tuple[int, float] | None:
    """Fewest strips n (within bounds) whose strip cross-section A0/n fits the strip bounds."""
    for n in range(int(n_bands[0]), int(n_bands[1]) + 1):
        s = A0 / n
        if strip[0] * (1 - 1e-9) <= s <= strip[1] * (1 + 1e-9):
            return n, s
    return None


def design_of(params: Params) -> dict[str, float]:
    """The design vector of a parameter set."""
    return {k: getattr(params, k) for k in VARIABLES}


def apply_design(base: Params, design: Mapping[str, float]) -> Params:
    """Parameters of a design, with the legs and the band mass following the mass model."""
    a = design.get('a', base.a)
    A0, l0 = design.get('A0', base.A0), design.get('l0', base.l0)
    s = a / base.a
    band_dm = RHO_LATEX * (A0 * l0 - base.A0 * base.l0)
    m3 = base.m3 + band_dm
    if m3 < 0:
        raise ParameterError(f'design band is {-band_dm * 1e3:.2f} g lighter than the knee mass allows')
    return base.replace(a=a, c=design.get('c', base.c), theta0=design.get('theta0', base.theta0),
                        l0=l0, A0=A0, m1=design.get('m1', base.m1), m2=base.m2 * s,
                        m4=base.m4 * s, I1=base.I1 * s**3, I2=base.I2 * s**3, m3=m3)


def latch_force(params: Params, mechanics: str = 'paper') -> float:
    """Force the latch must hold at theta0, whole robot [N]: DYADS x G(theta0) / (dh/dtheta)."""
    th = params.theta0
    return DYADS * float(dynamics.net_static_torque(params, th, mechanics)) / float(
        geometry.dh_dtheta(params, th))


def winding_force(params: Params, mechanics: str = 'paper', points: int = 193) -> float:
    """Largest static force the reel must overcome on [theta0, pi/2), whole robot [N]."""
    th = np.linspace(params.theta0, 0.5 * math.pi - 1e-3, points)
    return DYADS * float(np.max(dynamics.net_static_torque(params, th, mechanics)
                                / geometry.dh_dtheta(params, th)))


def prestretch(params: Params) -> float:
    """Band stretch at full extension theta = pi/2 (< 1: slack at the leg stopper)."""
    return float(geometry.l(params, 0.5 * math.pi)) / params.l0


def max_strain(params: Params) -> float:
    """Band stretch at theta0, its largest on [theta0, pi/2] (l falls with theta)."""
    return float(geometry.l(params, params.theta0)) / params.l0


def release_torque(params: Params, tolerance: float, mechanics: str = 'paper', points: int = 9) -> float:
    """Smallest net static torque on [theta0 - tolerance, theta0] [N m]."""
    lo = max(params.theta0 - tolerance, geometry.theta_min(params) + 1e-9)
    th = np.linspace(lo, params.theta0, points)
    return float(np.min(dynamics.net_static_torque(params, th, mechanics)))


def first_law_ratio(params: Params, E_K: float, theta_off: float) -> float:
    """E_K over (band energy released to take-off - gravitational energy gained); <= 1 physical."""
    released = band.stored_energy(params) - band.stored_energy(params, theta_off)
    gained = float(dynamics.potential_energy(params, theta_off)
                   - dynamics.potential_energy(params, params.theta0))
    avail = released - gained
    return E_K / avail if avail > 0 else math.inf


def constraint_values(problem: Problem, params: Params, ev: 'Evaluation | None' = None) -> dict[str, float]:
    """Each constraint as a dimensionless margin, >= 0 when satisfied (ev: the design's jump)."""
    lim, (plo, phi) = problem.limits, problem.bounds['prestretch']
    mu_ref = max(problem.base.mu_c, 1e-6)
    lam_ext = prestretch(params)
    return {
        'latch': 1.0 - latch_force(params, problem.mechanics) / lim.latch_force_max
        if lim.latch_force_max > 0 else -latch_force(params, problem.mechanics),
        'winding': 1.0 - winding_force(params, problem.mechanics) / lim.winding_force_max
        if lim.winding_force_max > 0 else -winding_force(params, problem.mechanics),
        'strain': 1.0 - (max_strain(params) - 1.0) / (lim.strain_max - 1.0),
        'prestretch_min': lam_ext - plo,
        'prestretch_max': phi - lam_ext,
        'release': release_torque(params, lim.release_tolerance, problem.mechanics) / mu_ref
        - lim.release_factor,
        'first_law': -1.0 if ev is None or ev.error else 1.0 - first_law_ratio(
            params, ev.E_K, ev.theta_takeoff),
        'apex': 0.0 if lim.apex_min <= 0 else (
            -1.0 if ev is None or ev.error else ev.apex / lim.apex_min - 1.0),
    }


def measures(problem: Problem, params: Params) -> dict[str, float]:
    """The physical quantities behind the constraints (for reports)."""
    return {'latch_force': latch_force(params, problem.mechanics),
            'winding_force': winding_force(params, problem.mechanics), 'max_strain': max_strain(params),
            'prestretch': prestretch(params),
            'release_torque': release_torque(params, problem.limits.release_tolerance,
                                             problem.mechanics)}


@dataclass(frozen=True)
class Evaluation:
    """The jump figures of one design (NaN and a reason where it does not jump)."""

    params: Params
    efficiency: float
    apex: float
    v0: float
    E_P: float
    E_K: float
    push_time: float
    theta_takeoff: float
    error: str | None

    def objective(self, name: str) -> float:
        """Value of the objective `name` (NaN if no jump)."""
        return self.efficiency if name == 'efficiency' else self.apex


def evaluate(problem: Problem, params: Params, damped: bool | None = None) -> Evaluation:
    """Simulate one jump of `params` (undamped unless problem.damped / damped)."""
    damped = problem.damped if damped is None else damped
    run = params if damped else params.replace(mu_c=0.0)
    try:
        r = simulate_jump(run, problem.mechanics, samples=2)
    except ModelError as exc:
        nan = math.nan
        return Evaluation(params, nan, nan, nan, nan, nan, nan, nan, str(exc))
    return Evaluation(params, r.efficiency, r.apex, r.v0, r.E_P, r.E_K, r.push_time,
                      r.theta_takeoff, None)


@dataclass(frozen=True)
class Optimum:
    """Result of one optimisation run."""

    problem: Problem
    params: Params
    n_bands: int
    strip: float
    best: Evaluation
    damped: Evaluation            # the optimum with the joints' friction mu_c
    baseline: Evaluation          # the base (demonstrator) design, same objective setting
    baseline_damped: Evaluation
    constraints: dict[str, float]  # margins at the optimum
    baseline_constraints: dict[str, float]
    active: tuple[str, ...]        # binding constraints and bounds ('a=hi', 'latch', ...)
    starts: int
    agree: int                     # starts that reached the best objective (within 1e-4)
    evaluations: int
    seed: int

    @property
    def gain(self) -> float:
        """Objective at the optimum minus the baseline's (NaN if the baseline does not jump)."""
        return self.best.objective(self.problem.objective) - self.baseline.objective(
            self.problem.objective)

    def to_dict(self) -> dict:
        """JSON-ready summary."""
        def ev(e: Evaluation) -> dict:
            def f(x):
                return None if not math.isfinite(x) else float(x)
            return {'efficiency': f(e.efficiency), 'apex': f(e.apex), 'v0': f(e.v0),
                    'E_P': f(e.E_P), 'E_K': f(e.E_K), 'push_time': f(e.push_time),
                    'theta_takeoff': f(e.theta_takeoff), 'error': e.error}
        pb = self.problem
        return {
            'objective': pb.objective, 'mechanics': pb.mechanics, 'damped': pb.damped,
            'seed': self.seed, 'starts': self.starts, 'agree': self.agree,
            'evaluations': self.evaluations,
            'design': design_of(self.params) | {'n_bands': self.n_bands, 'strip': self.strip},
            'optimum': ev(self.best), 'optimum_damped': ev(self.damped),
            'baseline': ev(self.baseline), 'baseline_damped': ev(self.baseline_damped),
            'gain': None if not math.isfinite(self.gain) else self.gain,
            'constraints': self.constraints, 'baseline_constraints': self.baseline_constraints,
            'measures': measures(pb, self.params),
            'baseline_measures': measures(pb, pb.base),
            'active': list(self.active), 'bounds': {k: list(v) for k, v in pb.bounds.items()},
            'limits': dict(pb.limits.__dict__), 'params': self.params.to_dict(),
        }


class _Scaled:
    """The free design variables mapped to the unit cube, with an evaluation cache."""

    def __init__(self, problem: Problem):
        self.problem = problem
        self.vb = problem.variable_bounds()
        self.free = problem.free()
        self.fixed = {k: self.vb[k][0] for k in VARIABLES if k not in self.free}
        self.lo = np.array([self.vb[k][0] for k in self.free])
        self.span = np.array([self.vb[k][1] - self.vb[k][0] for k in self.free])
        self.cache: dict[tuple, tuple[float, dict[str, float]]] = {}
        self.evaluations = 0

    def design(self, u) -> dict[str, float]:
        x = self.lo + np.clip(np.asarray(u, dtype=float), 0.0, 1.0) * self.span
        return dict(zip(self.free, map(float, x))) | self.fixed

    def unit(self, design: Mapping[str, float]) -> np.ndarray:
        return np.array([(design[k] - lo) / sp for k, lo, sp in zip(self.free, self.lo, self.span)])

    def __call__(self, u) -> tuple[float, dict[str, float]]:
        """(-objective or a penalty, constraint margins) of the scaled point u."""
        key = tuple(np.round(np.asarray(u, dtype=float), 12))
        hit = self.cache.get(key)
        if hit is not None:
            return hit
        pb = self.problem
        try:
            params = apply_design(pb.base, self.design(u))
            e = evaluate(pb, params)
            cons = constraint_values(pb, params, e)
            self.evaluations += 1
            f = -e.objective(pb.objective)
            if not math.isfinite(f):
                f = 1.0  # no jump: worse than any jump
        except ParameterError:
            f, cons = 1.0, {k: -1.0 for k in CONSTRAINTS}
        self.cache[key] = (f, cons)
        return f, cons


def _violation(cons: Mapping[str, float]) -> float:
    return float(sum(max(0.0, -v) for v in cons.values()))


def optimize(problem: Problem, seed: int = 1, starts: int = 4, screen: int = 128,
             progress: Callable[[int, int], None] | None = None) -> Optimum:
    """Seeded Sobol screening + SLSQP from the `starts` best points; the best feasible optimum."""
    if starts < 1 or screen < starts:
        raise ParameterError(f'need starts >= 1 and screen >= starts (got {starts}, {screen})')
    fn = _Scaled(problem)
    dim = len(fn.free)
    if dim == 0:
        raise ParameterError('every design variable is fixed by its bounds: nothing to optimise')
    sobol = qmc.Sobol(dim, scramble=True, rng=np.random.default_rng(seed))
    pts = sobol.random(screen)
    scored = []
    for u in pts:
        f, cons = fn(u)
        scored.append((_violation(cons) > 0, _violation(cons), f, tuple(u)))
    scored.sort()
    x0s = [np.array(s[3]) for s in scored[:starts]]

    def cfun(u):
        return np.array([fn(u)[1][k] for k in CONSTRAINTS])

    results = []
    for i, x0 in enumerate(x0s):
        res = minimize(lambda u: fn(u)[0], x0, method='SLSQP', bounds=[(0.0, 1.0)] * dim,
                       constraints=[{'type': 'ineq', 'fun': cfun}],
                       options={'maxiter': 200, 'ftol': 1e-10, 'eps': 1e-6})
        f, cons = fn(res.x)
        results.append((_violation(cons) > 1e-7, f, tuple(np.clip(res.x, 0, 1))))
        if progress is not None:
            progress(i + 1, len(x0s))
    results.sort()
    infeasible, fbest, ubest = results[0]
    if infeasible or fbest >= 1.0:
        raise ModelError('no feasible design found: every start violates a constraint or does not '
                         'jump; loosen --bound/--limit or add --starts')
    agree = sum(1 for r in results if not r[0] and abs(r[1] - fbest) <= 1e-4)
    design = fn.design(ubest)
    layout = band_layout(design['A0'], problem.bounds['strip'], problem.bounds['n_bands'])
    if layout is None:  # A0 in a gap between the n x strip ranges (strip bounds too narrow)
        raise ModelError(f'A0 = {design["A0"]:.3g} m^2 is not n x strip for any n in bounds')
    params = apply_design(problem.base, design)
    best = evaluate(problem, params)
    base = evaluate(problem, problem.base)
    cons = constraint_values(problem, params, best)
    active = tuple(k for k in CONSTRAINTS if abs(cons[k]) <= 1e-4
                   and (k != 'apex' or problem.limits.apex_min > 0))
    u = fn.unit(design)
    active += tuple(f'{k}={"lo" if ui < 0.5 else "hi"}' for k, ui in zip(fn.free, u)
                    if ui <= 1e-5 or ui >= 1 - 1e-5)
    active += tuple(f'{k}=fixed' for k in VARIABLES if k not in fn.free)
    return Optimum(
        problem=problem, params=params, n_bands=layout[0], strip=layout[1], best=best,
        damped=evaluate(problem, params, damped=True), baseline=base,
        baseline_damped=evaluate(problem, problem.base, damped=True), constraints=cons,
        baseline_constraints=constraint_values(problem, problem.base, base), active=active,
        starts=len(x0s), agree=agree, evaluations=fn.evaluations, seed=seed)


@dataclass(frozen=True, eq=False)
class Sensitivity:
    """The objective along each free variable around the optimum, others held."""

    name: str
    values: np.ndarray
    objective: np.ndarray   # NaN where it does not jump
    feasible: np.ndarray    # bool: every constraint satisfied


def sensitivity(opt: Optimum, points: int = 21, span: float = 0.25) -> list[Sensitivity]:
    """One sweep per free variable over +-span of its range around the optimum (within bounds)."""
    pb = opt.problem
    vb = pb.variable_bounds()
    d0 = design_of(opt.params)
    out = []
    for k in pb.free():
        lo, hi = vb[k]
        r = span * (hi - lo)
        vals = np.linspace(max(lo, d0[k] - r), min(hi, d0[k] + r), points)
        obj, feas = np.full(points, np.nan), np.zeros(points, bool)
        for i, v in enumerate(vals):
            try:
                p = apply_design(pb.base, d0 | {k: float(v)})
            except ParameterError:
                continue
            e = evaluate(pb, p)
            obj[i] = e.objective(pb.objective)
            feas[i] = min(constraint_values(pb, p, e).values()) >= -1e-6
        out.append(Sensitivity(k, vals, obj, feas))
    return out


def params_yaml(opt: Optimum) -> str:
    """The optimum as a parameter file for `clover model jump --params` and `clover sim`."""
    pb = opt.problem
    d = opt.to_dict()
    lines = [
        '# CLOVER design optimum (clover model optimize); per dyad, SI units, like demonstrator.yaml.',
        f'# objective {pb.objective} ({"damped" if pb.damped else "undamped"}), mechanics '
        f'{pb.mechanics}, seed {opt.seed}',
        f'# band: {opt.n_bands} strip(s) of {opt.strip * 1e6:.3f} mm^2 per dyad, cut length '
        f'l0 = {opt.params.l0 * 1e3:.2f} mm, prestretch {d["measures"]["prestretch"]:.3f}, '
        f'max stretch {d["measures"]["max_strain"]:.3f}',
        f'# undamped efficiency {100 * _nz(opt.best.efficiency):.2f} %, apex '
        f'{_nz(opt.best.apex):.4f} m; with mu_c: efficiency {100 * _nz(opt.damped.efficiency):.2f} %',
        f'# active: {", ".join(opt.active) or "none"}',
    ]
    lines += [f'{k}: {v!r}' for k, v in opt.params.to_dict().items()]
    return '\n'.join(lines) + '\n'


def _nz(x: float) -> float:
    return x if math.isfinite(x) else float('nan')


def parse_bound(text: str) -> tuple[str, tuple[float, float]]:
    """Parse `name=lo:hi` (or `name=value` to fix it)."""
    name, sep, rng = text.partition('=')
    name = name.strip()
    if not sep or name not in DEFAULT_BOUNDS:
        raise ParameterError(f'expected NAME=LO:HI with NAME one of {", ".join(BOUND_NAMES)}, '
                             f'got {text!r}')
    parts = rng.split(':')
    try:
        vals = [float(x) for x in parts]
    except ValueError:
        raise ParameterError(f'bound {name}: {rng!r} is not LO:HI numbers') from None
    if len(vals) == 1:
        vals = vals * 2
    if len(vals) != 2:
        raise ParameterError(f'bound {name}: expected LO:HI, got {rng!r}')
    return name, (vals[0], vals[1])


def parse_limit(text: str) -> tuple[str, float]:
    """Parse `name=value` of one builder limit."""
    name, sep, value = text.partition('=')
    name = name.strip()
    if not sep or name not in LIMIT_NAMES:
        raise ParameterError(f'expected NAME=VALUE with NAME one of {", ".join(LIMIT_NAMES)}, '
                             f'got {text!r}')
    try:
        return name, float(value)
    except ValueError:
        raise ParameterError(f'limit {name}: {value!r} is not a number') from None


def make_problem(base: Params, objective: str = 'efficiency', mechanics: str = 'paper',
                 damped: bool = False, bounds: Sequence[str] = (), limits: Sequence[str] = ()) -> Problem:
    """A Problem from CLI-style `name=lo:hi` bounds and `name=value` limits."""
    lim = replace(Limits(), **dict(parse_limit(s) for s in limits))
    return Problem(base=base, objective=objective, mechanics=mechanics, damped=damped,
                   bounds=dict(parse_bound(s) for s in bounds), limits=lim)


__all__ = ['BOUND_NAMES', 'CONSTRAINTS', 'DEFAULT_BOUNDS', 'Evaluation', 'LIMIT_NAMES', 'Limits',
           'OBJECTIVES', 'Optimum', 'Problem', 'Sensitivity', 'VARIABLES', 'apply_design',
           'band_layout', 'constraint_values', 'design_of', 'evaluate', 'latch_force',
           'first_law_ratio', 'make_problem', 'max_strain', 'measures', 'winding_force', 'names', 'optimize', 'params_yaml',
           'parse_bound', 'parse_limit', 'prestretch', 'release_torque', 'sensitivity']
