"""Take-off and landing times from what the sensor chain makes of them, with an error bound.

The chain (BNO055 datasheet BST-BNO055-DS000-14, section 3.5.2 / table 3-4): the specific force is
clipped per axis at the range (+-4 g in the fusion modes) *before* the accelerometer's digital
low-pass (bandwidth 62.5 Hz, taken as a 2nd-order Butterworth: docs/analysis.md), then sampled.
Neither estimator uses a trace of any robot model; each fits a small family of inputs that
every physics of the kind produces, through that chain, to the samples around the edge, and
reports the *whole* range of edge times the samples allow (the estimate is its midpoint, the
bound its half-width): where the samples cannot tell two shapes apart, the bound says so.

* Take-off (the end of the push). Until take-off the plate's specific force is the push P (at
  or above the clip when clipped); at F_N = 0 it falls to the free-extension level L (the
  leg's weight hanging on the band, -g m1/M_b, robot figures, near 0) and, after an unknown
  time d >= 0, the leg stopper drives it to some level S in [-range, L] (clipped at -range).
  Input x = P, then L from t_off, then S from t_off + d; through the filter
  y(t) = P - (P - L) s(t - t_off) - (L - S) s(t - t_off - d),  s = the unit step response.
  Samples used: from two before the last clipped (or peak) push sample to the first local
  minimum after it (beyond it the stopper lets go / rings: not modelled).
* Landing (first ground contact). In free fall the plate reads a base level B (0 g plus the
  zero-mean ringing); a contact raises its force from B, at a rate set by the ground, the foot
  pad and the linkage (a Kelvin-Voigt floor: a step, a Hertz / Hunt-Crossley law or a pad:
  a rise over ms). Family: a ramp from B at t0 to H over T >= 0 (T = 0 is the step), H the
  clip when any sample is clipped, else fitted:
  y(t) = B + (H - B) (S1(t - t0) - S1(t - t0 - T)) / T,  S1 = the unit ramp response.
  A ramp is the first-order shape of any rise (force = its slope x time since contact); a
  convex rise (Hertz: F ~ t^1.5) is bounded between the step and the ramp through the same
  samples, and the bound covers both.

The fit is a grid search (edge time x shape) with the amplitudes solved in closed form; a
candidate is consistent with the data when its chi-square is within CHI2_SLACK of the best.
A clipped sample (within 3 noise sd of the range) only says the signal was at least there.

Samples at least every FINE_DT (the 400+ Hz jump-capture mode: 500 Hz, 16 g, 250 Hz bandwidth)
resolve the edges' own time scales, so each edge is a first-order local model of the input
through the filter instead (`takeoff_fine`: lines into and out of L at F_N = 0; `landing_fine`:
a damper's step, a spring's ramp and a Hertz rise from the contact, non-negative).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from clover_model import biquad

CLIP = 0.995          # fraction of the range at which a sample counts as clipped
CHI2_SLACK = 4.0      # a shape/time is consistent when chi2 <= best + this (2 sd on one parameter)
GRID = 1e-4           # s: edge-time step of the search
SHAPE_STEP = 5e-4     # s: step of the shape parameter (stopper delay d, rise/fall time T)
FALL_MAX = 0.004      # s: longest fall of the push from the clip to F_N = 0 searched
FALL_STEP = 5e-4     # s: its step
FADE_STEP = 1e-3     # s: the fall-time step of the fade hypothesis (`takeoff`: only its range's ends count,
                     # on a COARSE x GRID grid and widened by one step of it)
STOPPER_MAX = 0.010   # s: longest take-off-to-stopper time searched (free extension: a few ms)
RISE_MAX = 0.020      # s: longest contact rise (to the clip) searched
RISE_STEP = 5e-4      # s: step of the rise time T
MODEL_TOL = 0.1       # m/s^2 (10 LSB, 0.01 g): what the ideal shapes leave out (docs/analysis.md)


NOISE_DENSITY = 150e-6 * 9.80665   # m/s^2/sqrt(Hz): the accelerometer's output noise density
                                   # (datasheet table 3-4: 150 ug/sqrt(Hz))


def chip_noise(cutoff_hz: float) -> float:
    """White-noise sd of one sample: the noise density over a 2nd-order Butterworth's noise
    bandwidth (pi / (2 sqrt 2) x ... = 1.11 x cutoff)."""
    return NOISE_DENSITY * math.sqrt(1.1107 * cutoff_hz)


@dataclass(frozen=True)
class Edge:
    """An edge time (s, stamp base) and the half-width of the range of times the samples allow."""
    t: float
    bound: float          # s, >= 0
    samples: int          # samples that constrained it (0: only bracketed)
    chi2: float = math.nan    # the best fit's chi-square


def zeta_omega(cutoff_hz: float) -> float:
    """zeta * omega_n of a 2nd-order Butterworth at cutoff (omega_d is the same for zeta = 1/sqrt 2)."""
    return 2 * math.pi * cutoff_hz / math.sqrt(2.0)


def step(tau, cutoff_hz: float) -> np.ndarray:
    """Unit step response s(tau) of the 2nd-order Butterworth (0 for tau < 0)."""
    tau = np.maximum(np.asarray(tau, dtype=float), 0.0)
    z = zeta_omega(cutoff_hz)
    return 1.0 - np.exp(-z * tau) * (np.cos(z * tau) + np.sin(z * tau))


def ramp(tau, cutoff_hz: float) -> np.ndarray:
    """Unit ramp response S1(tau) = integral of s: tau - (1 - exp(-z tau) cos z tau) / z."""
    tau = np.maximum(np.asarray(tau, dtype=float), 0.0)
    z = zeta_omega(cutoff_hz)
    return tau - (1.0 - np.exp(-z * tau) * np.cos(z * tau)) / z


def ramp2(tau, cutoff_hz: float) -> np.ndarray:
    """Integral of the ramp response, S2(tau) = tau^2/2 - tau/z + (1 + exp(-z tau)(sin z tau - cos z tau)) / 2z^2
    (0 for tau < 0): the filtered tau^2 / 2."""
    tau = np.maximum(np.asarray(tau, dtype=float), 0.0)
    z = zeta_omega(cutoff_hz)
    return tau * tau / 2 - tau / z + (1.0 + np.exp(-z * tau) * (np.sin(z * tau) - np.cos(z * tau))) / (2 * z * z)


def _weights(y: np.ndarray, limit: float, sigma: float):
    """(upper-clipped, lower-clipped) masks: a sample within 3 sd of +-range only bounds the signal."""
    top = min(CLIP * limit, limit - 3 * sigma)
    return y >= top, y <= -top


def _chi2(pred: np.ndarray, y: np.ndarray, hi: np.ndarray, lo: np.ndarray, sigma: float) -> np.ndarray:
    """Chi-square of predictions (..., n) against samples y (n); clipped samples one-sided.
    (One clip of the residuals to per-sample bounds and one dot product per row: the fits' cost.)"""
    r = np.subtract(pred, y)
    if hi.any() or lo.any():
        # at the clip the signal was at least there: a residual only counts on the inner side
        np.clip(r, np.where(lo, 0.0, -np.inf).astype(r.dtype), np.where(hi, 0.0, np.inf).astype(r.dtype), out=r)
    return np.einsum('...k,...k->...', r, r) / (sigma * sigma)


COARSE = 10           # the search runs on a COARSE x GRID grid, then refines the best and both ends


def _limit(best: float, dof: int) -> float:
    """The chi-square up to which an edge time is within its bound: best + CHI2_SLACK, the slack scaled by
    best / dof when the best fit is worse than the noise allows (the PDG's scale factor: a family
    that cannot reproduce the samples has errors larger than the noise; its range of times widens
    by sqrt(best / dof) instead of claiming the noise's precision). dof: samples - parameters
    (0: not scaled)."""
    return best + CHI2_SLACK * (max(1.0, best / max(dof, 1)) if dof > 0 else 1.0)


def _search(best_at, t_lo: float, t_hi: float, n: int, full: bool = False, dof: int = 0) -> Edge:
    """Edge from best_at(times) -> the best chi2 over the shapes at each time.

    The estimate is the midpoint of the range of times some shape fits within CHI2_SLACK of the
    best (the smallest worst-case error when the samples cannot tell the shapes apart); the bound
    covers the range at `_limit`'s slack (wider when no shape reproduces the samples) from it.
    Coarse grid first, then GRID points around the coarse best and outward from each end of each
    range until the end's GRID neighbour outside it has been evaluated. (A bisection between
    coarse points assumes one crossing; the chi-square of the shape families is not smooth on a
    0.1 ms scale, and the best time may lie between coarse points none of which is consistent.)
    full: every GRID point at once instead (fine samples: the chi-square is a comb there, one
    informative sample on a steep rise fixes the time of each shape of the grid to < GRID, so a
    scan that stops at the first inconsistent point would miss consistent shapes beyond it)."""
    def ends(T, C, limit):
        ok = np.flatnonzero(C <= limit)
        return int(ok[0]), int(ok[-1])

    if full:
        T = np.arange(t_lo, max(t_hi, t_lo) + GRID / 2, GRID)
        C = best_at(T)
    else:
        step = COARSE * GRID
        tc = np.arange(t_lo, max(t_hi, t_lo) + step, step)
        T, C = tc, best_at(tc)
        grid_n = int(round((tc[-1] - tc[0]) / GRID)) + 1      # GRID points from tc[0] to tc[-1]
        done = np.arange(len(tc), dtype=np.int64) * COARSE    # those evaluated
        # then GRID points, a few calls in all (the per-call cost dominates these small fits)
        i = int(np.argmin(C))
        new = tc[i] + GRID * np.arange(-COARSE + 1, COARSE)
        for _ in range(8):
            k = np.round((new[(new >= tc[0]) & (new <= tc[-1])] - tc[0]) / GRID).astype(np.int64)
            fresh = np.zeros(grid_n, bool)
            fresh[k] = True
            fresh[done] = False
            k = np.flatnonzero(fresh)
            done = np.concatenate((done, k))
            new = k * GRID + tc[0]
            if not len(new):
                break
            T, C = np.concatenate((T, new)), np.concatenate((C, best_at(new)))
            order = np.argsort(T)
            T, C = T[order], C[order]
            best = float(C.min())
            more = []
            for k0, k1 in {ends(T, C, best + CHI2_SLACK), ends(T, C, _limit(best, dof))}:
                if k0 > 0:
                    more.append(T[k0] - GRID * np.arange(1, int(round((T[k0] - T[k0 - 1]) / GRID))))
                if k1 + 1 < len(T):
                    more.append(T[k1] + GRID * np.arange(1, int(round((T[k1 + 1] - T[k1]) / GRID))))
            new = np.concatenate(more) if more else np.empty(0)
    best = float(C.min())
    k0, k1 = ends(T, C, best + CHI2_SLACK)
    t = 0.5 * (float(T[k0]) + float(T[k1]))
    k0, k1 = ends(T, C, _limit(best, dof))
    bound = max(float(T[k1]) - t, t - float(T[k0])) + 0.5 * GRID
    return Edge(float(t), float(bound), int(n), best)


TABLE_FS = 50_000.0    # Hz: grid of the shape-response tables (the filter is analog-like there)
TABLE_SPAN = 0.06      # s after a shape's start covered by the tables
FUSION_HZ = 62.5      # Hz: the fusion modes' accelerometer bandwidth (datasheet table 3-4), the
                      # setting the shape steps above are for; a wider filter resolves finer shapes,
                      # so they scale with its time constant (`shape_scale`)
RISE_POWERS = (1.0, 1.5)   # contact rise ~ time^p from contact (besides the step of a viscous
                           # floor): 1 a linear spring (foot pad, linkage), 1.5 a Hertz contact


def shape_scale(cutoff_hz: float) -> float:
    """The factor on the shape steps (rise, fall, stopper delay) at a filter bandwidth: 1 at the
    fusion modes' 62.5 Hz, FUSION_HZ / cutoff above it (the filter's time constant, sqrt 2 / w,
    shrinks as 1 / cutoff: 0.9 ms at 250 Hz, where a 0.5 ms shape step would be half of it and
    the best fit would jump between shapes as the edge time moves)."""
    return min(1.0, FUSION_HZ / cutoff_hz)


@lru_cache(maxsize=8)
def _tables(cutoff_hz: float):
    """(Ts, p, table): filtered unit shapes min(1, (tau/T)^p) per (p, T) on a tau grid of 1/TABLE_FS.

    Row 0 is the step (T = 0); then for every power p in RISE_POWERS one row per T in Ts[1:]
    (T on a RISE_STEP x shape_scale grid)."""
    n = int(TABLE_SPAN * TABLE_FS) + 1
    tau = np.arange(n) / TABLE_FS
    rs = RISE_STEP * shape_scale(cutoff_hz)
    Ts = np.arange(0.0, RISE_MAX + rs / 2, rs)
    rows, keys = [np.ones(n)], [(0.0, 0.0)]
    for p in RISE_POWERS:
        for T in Ts[1:]:
            rows.append(np.minimum(1.0, (tau / T) ** p))
            keys.append((p, T))
    x = np.array(rows)
    y = biquad.sosfilt(biquad.butter2_lowpass(cutoff_hz, TABLE_FS), x, axis=1)
    # float32: the fits' residuals are compared with a 0.1 m/s^2 tolerance on values up to
    # 16 g (7 digits: 2e-5 m/s^2), and half the memory traffic is half the time of these fits
    return np.array(keys), y.astype(np.float32)


def _eval(table: np.ndarray, rows: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """table[rows] at tau (s; 0 before 0, held after the span), to the table's 20 us.
    rows: (R,), tau: (..., R, n) -> (..., R, n)."""
    ncol = table.shape[1]
    x = tau * TABLE_FS
    x += 0.5
    np.clip(x, 0.5, TABLE_SPAN * TABLE_FS + 0.5, out=x)
    i = x.astype(np.intp)
    np.minimum(i, ncol - 1, out=i)
    # one gather on the flat table (faster than a 2-D one); tau may broadcast against rows
    return np.take(table.ravel(), i + (rows * ncol)[:, None])


def takeoff(t: np.ndarray, y: np.ndarray, limit: float, level_free: float, sigma: float,
            cutoff_hz: float, t_min: float = -math.inf, full: bool = False) -> Edge:
    """Take-off from the dominant-axis samples (t, y) around the end of the push (see module doc).

    t[0..] runs from before the last push sample to the first local minimum after it; t_min:
    the edge is not before this (e.g. the start of the push); full: scan every GRID time (fine
    samples, `_search`).

    The estimate is the short-fall family's (falls to F_N = 0 of at most FALL_MAX); its bound also
    covers the fade: a push whose force fades through F_N = 0 over longer than that, as long as the
    samples allow (from the last clipped sample to the first at L: no constant), whose take-off
    the same samples place later (so it is searched from the short falls' range on). At 100-150 Hz one or two samples lie on the end of the push and
    a short fall followed by the stopper's ringing and a long fade both fit them (measured: ours'
    take-offs up to 9 ms late, gen2's up to 9 ms early, each with a short-fall bound of ~1 ms):
    the data cannot tell the two apart, so the bound spans both (docs/analysis.md)."""
    short, (t_lo, t_hi, n, dof) = _takeoff(t, y, limit, level_free, sigma, cutoff_hz, t_min, 0.0, FALL_MAX,
                                           FALL_STEP)
    edge = _search(short, t_lo, t_hi, n, full, dof)
    if full:
        return edge
    sig = math.hypot(sigma, MODEL_TOL)
    hi, _ = _weights(y, limit, sigma)
    top = np.flatnonzero(hi)
    c = int(top[-1]) if len(top) else int(np.argmax(y))
    at_l = np.flatnonzero((y < level_free + 3 * sig) & (np.arange(len(y)) > c))
    span = min(RISE_MAX, (float(t[at_l[0]]) if len(at_l) else float(t[-1])) - float(t[c]))
    if span <= FALL_MAX + FADE_STEP:
        return edge
    fade, _ = _takeoff(t, y, limit, level_free, sigma, cutoff_hz, t_min, FALL_MAX + FADE_STEP, span, FADE_STEP)
    step = COARSE * GRID
    # a longer fall through the same samples ends later: the fade's range starts after the short
    # falls' (scanned from their range's start on)
    times = np.arange(t_lo, max(t_hi, t_lo) + step, step)
    times = times[times >= edge.t - edge.bound - step]
    C = fade(times)
    ok = np.flatnonzero(C <= _limit(min(edge.chi2, float(C.min())), dof))
    if not len(ok):
        return edge
    lo, hi_ = float(times[ok[0]]) - step, float(times[ok[-1]]) + step
    return Edge(edge.t, max(edge.bound, edge.t - lo, hi_ - edge.t), edge.samples, edge.chi2)


def _takeoff(t, y, limit, level_free, sigma, cutoff_hz, t_min, fall_min, fall_max, fall_step):
    """The take-off family over falls of fall_min..fall_max (on a fall_step grid, scaled by
    `shape_scale`): (best_at(times) -> the best chi-square at each time, (t_lo, t_hi, samples, dof)
    for `_search`)."""
    keys, table = _tables(cutoff_hz)
    sig = math.hypot(sigma, MODEL_TOL)
    hi, lo = _weights(y, limit, sigma)
    y = y.astype(np.float32)
    top = np.flatnonzero(hi)
    c = int(top[-1]) if len(top) else int(np.argmax(y))
    # the push's fall to L is a ramp of duration T_f ending at take-off (rows: T = 0 step, p = 1)
    ramps = np.flatnonzero((keys[:, 0] <= 1.0) & (keys[:, 1] <= fall_max + 1e-9)
                           & (keys[:, 1] >= fall_min - 1e-9))
    Tf = keys[ramps, 1]
    scale = shape_scale(cutoff_hz)
    fs = fall_step * scale
    keep = np.isclose(np.round(Tf / fs) * fs, Tf)      # the fall on a FALL_STEP grid (scaled)
    ramps, Tf = ramps[keep], Tf[keep]
    ds = np.arange(0.0, STOPPER_MAX + SHAPE_STEP * scale / 2, 2 * SHAPE_STEP * scale)
    P = limit if len(top) else float(np.max(y))
    tt = t[None, None, :]

    def best_at(times):
        fall = _eval(table, ramps, tt - (times[:, None, None] - Tf[None, :, None]))     # (N, F, n)
        stop = _eval(table, np.zeros(len(ds), np.int64),
                     tt - times[:, None, None] - ds[None, :, None])                    # (N, D, n)
        fall = fall[:, :, None, :]
        stop = stop[:, None, :, :]
        # y = P - (P - L) fall - (L - S) stop; S (the stopper's level) by least squares in [-range, L]
        base = P - (P - level_free) * fall
        S = np.clip(level_free - _lsq1(stop, base - y), -limit, level_free)
        pred = base - (level_free - S[..., None]) * stop
        chi2 = _chi2(np.clip(pred, -limit, limit), y, hi, lo, sig)
        return chi2.reshape(len(times), -1).min(axis=1)

    return best_at, (float(max(t[max(c - 1, 0)], t_min)), float(t[-1]), int(np.sum(~hi & (t > t[c]))),
                     len(t) - 4)     # parameters: t_off, T_f, d, S


def landing(t: np.ndarray, y: np.ndarray, base: float, limit: float, sigma: float,
            cutoff_hz: float, t_min: float, full: bool = False) -> Edge:
    """First ground contact from the dominant-axis samples (t, y): the last free-fall samples, the
    rise, up to the first clipped one after it (or the peak). t_min: not before this; full: scan
    every GRID time (fine samples, `_search`)."""
    keys, table = _tables(cutoff_hz)
    sig = math.hypot(sigma, MODEL_TOL)
    hi, lo = _weights(y, limit, sigma)
    y = y.astype(np.float32)
    rows = np.arange(len(keys))
    risen = np.flatnonzero(y - base > 3 * sig)

    def best_at(times):
        g = _eval(table, rows, t[None, None, :] - times[:, None, None])               # (N, R, n)
        if hi.any():
            pred = base + (limit - base) * g
        else:
            H = np.clip(base + _lsq1(g, y - base), base, limit)
            pred = base + (H[..., None] - base) * g
        chi2 = _chi2(np.clip(pred, -limit, limit), y, hi, lo, sig)
        return chi2.min(axis=1)

    return _search(best_at, t_min, float(t[-1]), len(risen), full,
                   len(t) - (2 if hi.any() else 3))     # t0, the shape (and H when unclipped)


def _lsq1(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per-row least squares of b ~ k a over the last axis: k."""
    den = np.einsum('...k,...k->...', a, a)
    num = np.einsum('...k,...k->...', a, b)
    return np.where(den > 1e-12, num / np.where(den > 1e-12, den, 1.0), 0.0)


def _lsq2(a1, a2, b):
    """Per-row least squares of b ~ p a1 + q a2 over the last axis: (p, q)."""
    s11 = np.sum(a1 * a1, -1)
    s22 = np.sum(a2 * a2, -1)
    s12 = np.sum(a1 * a2, -1)
    r1 = np.sum(a1 * b, -1)
    r2 = np.sum(a2 * b, -1)
    det = s11 * s22 - s12 * s12
    ok = np.abs(det) > 1e-12
    det = np.where(ok, det, 1.0)
    p = np.where(ok, (r1 * s22 - r2 * s12) / det, _lsq1(a1, b))
    q = np.where(ok, (s11 * r2 - s12 * r1) / det, 0.0)
    return p, q


FINE_DT = 1.0 / 400.0  # s: samples at least this close (the jump-capture mode, >= 400/s) resolve
                       # the edges' own time scales (falls and rises of 1-10 ms), so each edge is
                       # fitted with a first-order local model of the input instead of a family
FINE_BEFORE = 3        # samples before the crossing / the rise the local models read
FINE_AFTER = 1         # samples after it (the stopper / the contact's peak come later)


OVERSHOOT = 0.0432    # a 2nd-order Butterworth's step overshoot: exp(-pi) (zeta = 1/sqrt 2)


def fine(dt: float) -> bool:
    """True when samples come at least every FINE_DT (see there)."""
    return 0 < dt <= FINE_DT


def takeoff_fine(t: np.ndarray, y: np.ndarray, level_free: float, sigma: float,
                 cutoff_hz: float) -> Edge:
    """Take-off from fine samples (t, y) of the dominant axis: the instant the input crosses the
    free-extension level L (F_N = 0 makes the plate's specific force exactly -g m1/M_b there,
    whatever the band), the input modelled near it to second order: before t_off
    L - s1 tau + q tau^2 (the push's fall, whose slope may change as it nears F_N = 0: the paper's
    linkage steepens it), after it L + s2 tau (any sign: the foot's weight held, s2 = 0, or a band
    that keeps fading). Through the filter (tau = t - t_off; S1, S2 the filtered unit ramp and its
    integral, 1/z the ramp's delay): y = L + s1 (1/z - tau + S1) + s2 S1
    + q (tau^2 - 2 tau/z + 1/z^2 - 2 S2), linear in (s1, s2, q) for each t_off.
    Samples: FINE_BEFORE before the first one below L to FINE_AFTER after it (the stopper's
    pulse follows within a few ms)."""
    sig = math.hypot(sigma, MODEL_TOL)
    c = int(np.argmax(y))
    below = np.flatnonzero((y < level_free + 3 * sig) & (np.arange(len(y)) > c))
    if not len(below):
        return Edge(float(t[-1]), float(t[-1] - t[0]), 0)
    i = int(below[0])
    # after the crossing, samples only while the filter's undershoot of the push's fall can explain
    # them (a 2nd-order Butterworth undershoots a monotone fall by at most OVERSHOOT of it)
    floor = level_free - OVERSHOOT * (y[c] - level_free) - 3 * sig
    k = i
    while k + 1 < len(t) and k + 1 <= i + FINE_AFTER and y[k + 1] >= floor:
        k += 1
    w = slice(max(0, i - FINE_BEFORE), k + 1)
    tw, yw = t[w], y[w] - level_free
    z = zeta_omega(cutoff_hz)

    def best_at(times):
        tau = tw[None, :] - times[:, None]
        r2 = ramp(tau, cutoff_hz)
        r1 = 1.0 / z - tau + r2
        r3 = tau * tau - 2 * tau / z + 1 / (z * z) - 2 * ramp2(tau, cutoff_hz)
        A = np.stack([r1, r2, r3], axis=-1)                                   # (N, n, 3)
        M = np.einsum('nki,nkj->nij', A, A) + 1e-18 * np.eye(3)
        coef = np.linalg.solve(M, np.einsum('nki,k->ni', A, yw)[..., None])[..., 0]
        pred = np.einsum('nki,ni->nk', A, coef)
        return np.sum(((pred - yw[None, :]) / sig) ** 2, axis=1)

    lo = float(t[max(0, i - FINE_BEFORE)])
    return _search(best_at, lo, float(t[min(len(t) - 1, i + 1)]), int(w.stop - w.start),
                   dof=int(w.stop - w.start) - 4)     # t_off, s1, s2, q


def landing_fine(t: np.ndarray, y: np.ndarray, base: float, sigma: float, cutoff_hz: float,
                 t_min: float) -> Edge:
    """First contact from fine samples: the input modelled from the contact t0 as B + A + b tau +
    c tau^1.5 (A >= 0 a damper's step, b >= 0 a spring's ramp, c >= 0 a Hertz contact's
    first-order rise: any contact law to first order), through the filter, fitted (non-negative
    least squares) to the samples from FINE_BEFORE before the first risen one (> B + 3 sd) to
    FINE_AFTER after it. t_min: not before this."""
    from scipy.optimize import nnls
    sig = math.hypot(sigma, MODEL_TOL)
    risen = np.flatnonzero(y - base > 3 * sig)
    if not len(risen):
        return Edge(float(t[-1]), float(t[-1] - t[0]), 0)
    i = int(risen[0])
    w = slice(max(0, i - FINE_BEFORE), min(len(t), i + FINE_AFTER + 1))
    tw, yw = t[w], y[w] - base
    keys, table = _tables(cutoff_hz)
    hertz = int(np.flatnonzero((keys[:, 0] == 1.5) & np.isclose(keys[:, 1], RISE_MAX))[0])

    def best_at(times):
        out = np.empty(len(times))
        for k, t0 in enumerate(times):
            tau = tw - t0
            cols = np.stack([step(tau, cutoff_hz), ramp(tau, cutoff_hz),
                             _eval(table, np.array([hertz]), tau[None, :])[0] * RISE_MAX ** 1.5], axis=1)
            _, res = nnls(cols / sig, yw / sig)
            out[k] = res * res
        return out

    return _search(best_at, max(t_min, float(t[max(0, i - FINE_BEFORE)])), float(t[i]), int(w.stop - w.start),
                   dof=int(w.stop - w.start) - 4)     # t0, A, b, c
