"""Acoustic onsets: a whitened energy envelope against its running background, refined by AIC.

Whitening: a linear-prediction error filter (order 32, fitted every 0.5 s to the mean
autocorrelation of the quieter half of its 50 ms sub-blocks, so loud events do not bias it) removes what is
predictable - the motor whine's lines, hum, the pink room noise's colour - and keeps what is
not: the first samples of a click or an impact pass unchanged (the standard prewhitening of
impulse detection in machine diagnostics). Coarse: frames (hop ~0.25 ms) whose band energy is onset_db above the running-median background
and rise_db above the preceding rise_lookback (so a spike on the tail of another sound is a new
onset, its reflections and reverberation are not). Fine: the Akaike information criterion
change point of the high-passed waveform in the few ms before the coarse frame, the standard
first-arrival picker of seismology and acoustic emission (Maeda 1985); sample resolution.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import linalg, ndimage

from .config import AudioConfig


@dataclass(frozen=True)
class Onset:
    """One acoustic onset."""

    t: float         # s from the start of the file (refined)
    peak_db: float   # band level peak within 3 ms, above the background
    level: float     # band RMS peak (linear, full scale = 1)


@dataclass(frozen=True, eq=False)
class Envelope:
    """The band level and its background on the hop grid (for plots and checks)."""

    t: np.ndarray
    level_db: np.ndarray
    background_db: np.ndarray


ORDER = 32
REGION = 0.5    # s, one prediction filter per region
SUB = 0.05      # s, sub-blocks whose median autocorrelation fits it
MERGE = 0.001   # s, onsets closer than this are one sound
LAG_WINDOW = np.exp(-0.5 * (2 * np.pi * 0.002 * np.arange(64)) ** 2)  # Gaussian, ~40 Hz at 44.1 kHz


def whiten(x: np.ndarray, rate: int) -> np.ndarray:
    """Prediction error of x under a robust, piecewise linear predictor (same length as x)."""
    x = np.asarray(x, dtype=np.float64)
    n, p = len(x), ORDER
    nreg, nsub = int(REGION * rate), int(SUB * rate)
    out = np.empty(n)
    xp = np.concatenate([np.zeros(p), x])
    for a in range(0, n, nreg):
        b = min(n, a + nreg)
        seg = x[a:b]
        m = len(seg) // nsub
        if m >= 1:
            blocks = seg[: m * nsub].reshape(m, nsub)
            blocks = blocks - blocks.mean(axis=1, keepdims=True)
            F = np.fft.rfft(blocks, 2 * nsub, axis=1)
            ac = np.fft.irfft(np.abs(F) ** 2, axis=1)[:, : p + 1]
            quiet = ac[:, 0] <= np.median(ac[:, 0])   # the quieter half: no loud event
            r = ac[quiet].mean(axis=0)                 # a mean of autocorrelations stays valid
            r = r / r[0] if r[0] > 0 else np.eye(1, p + 1)[0]
        else:
            r = np.eye(1, p + 1)[0]
        r = r * LAG_WINDOW[: p + 1]   # bandwidth expansion and a -40 dB white floor keep the
        r[0] *= 1.0 + 1e-4             # predictor well-conditioned when a whine dominates
        try:
            coef = linalg.solve_toeplitz(r[:p], r[1: p + 1])
        except (linalg.LinAlgError, ValueError):
            coef = np.zeros(p)
        if not np.all(np.isfinite(coef)):
            coef = np.zeros(p)
        fir = np.concatenate([[1.0], -coef])
        out[a:b] = np.convolve(xp[a: b + p], fir, mode='valid')[: b - a]
    return out


def envelope(x: np.ndarray, rate: int, cfg: AudioConfig, white: np.ndarray | None = None) -> Envelope:
    """Whitened energy level (dB re full scale) on a hop grid and its running-median background."""
    xb = whiten(x, rate) if white is None else white
    hop = max(1, int(round(cfg.hop * rate)))
    win = max(hop, int(round(cfg.window * rate)))
    c = np.concatenate([[0.0], np.cumsum(xb * xb)])
    ends = np.arange(win, len(xb) + 1, hop)
    energy = (c[ends] - c[ends - win]) / win
    level = 10.0 * np.log10(energy + 1e-20)
    step = max(1, int(round(0.005 / cfg.hop)))           # background on a 5 ms grid
    coarse = level[: len(level) // step * step].reshape(-1, step).mean(axis=1) if len(level) >= step \
        else level[:1]
    size = max(3, int(round(cfg.background / 0.005)) | 1)
    bg = ndimage.median_filter(coarse, size=size, mode='nearest')
    t = (ends - 1) / rate
    tc = (np.arange(len(bg)) * step + step / 2) * hop / rate + (win - 1) / rate
    return Envelope(t=t, level_db=level, background_db=np.interp(t, tc, bg))


def aic_pick(x: np.ndarray) -> int:
    """Index of the AIC change point of a window that holds noise then an arrival."""
    n = len(x)
    if n < 8:
        return 0
    x = x - x.mean()
    c1, c2 = np.cumsum(x), np.cumsum(x * x)
    k = np.arange(2, n - 1)
    var1 = c2[k - 1] / k - (c1[k - 1] / k) ** 2
    s1, s2 = c1[-1] - c1[k - 1], c2[-1] - c2[k - 1]
    m = n - k
    var2 = s2 / m - (s1 / m) ** 2
    aic = k * np.log(np.maximum(var1, 1e-30)) + (m - 1) * np.log(np.maximum(var2, 1e-30))
    return int(k[np.argmin(aic)])


def detect_onsets(x: np.ndarray, rate: int, cfg: AudioConfig = AudioConfig(),
                  env: Envelope | None = None, white: np.ndarray | None = None) -> list[Onset]:
    """All onsets of a mono signal, time-ordered."""
    white = whiten(x, rate) if white is None else white
    env = env if env is not None else envelope(x, rate, cfg, white)
    L, B = env.level_db, env.background_db
    nlook = max(1, int(round(cfg.rise_lookback / cfg.hop)))
    # mean level over the preceding lookback (in energy), via cumulative sums
    e = 10.0 ** (L / 10.0)
    ce = np.concatenate([[0.0], np.cumsum(e)])
    idx = np.arange(len(L))
    lo = np.maximum(idx - nlook, 0)
    prev = np.where(idx > 0, (ce[idx] - ce[lo]) / np.maximum(idx - lo, 1), e)
    rise = L - 10.0 * np.log10(prev + 1e-20)
    hit = (L - B >= min(cfg.onset_db, cfg.foot_db)) & (rise >= cfg.rise_db)
    starts = np.flatnonzero(hit & ~np.concatenate([[False], hit[:-1]]))
    hp = white
    n_peak = max(1, int(round(0.003 / cfg.hop)))
    out: list[Onset] = []
    last = -1
    for i, k in enumerate(starts):
        end_sample = int(round(env.t[k] * rate))
        a = max(end_sample - int(0.004 * rate), last + int(0.0003 * rate), 0)
        b = min(end_sample + int(0.0005 * rate), len(hp))
        if b - a < 16:
            continue
        j = a + aic_pick(hp[a:b])
        if out and j - last < int(MERGE * rate):   # a sub-onset inside one sound: keep the first
            nxt = starts[i + 1] if i + 1 < len(starts) else len(L)
            pk = int(np.argmax(L[k:max(k + 1, min(k + n_peak, nxt, len(L)))])) + k
            if L[pk] - B[pk] > out[-1].peak_db:
                out[-1] = Onset(t=out[-1].t, peak_db=float(L[pk] - B[pk]),
                                level=float(10.0 ** (L[pk] / 20.0)))
            continue
        nxt = starts[i + 1] if i + 1 < len(starts) else len(L)
        seg = slice(k, max(k + 1, min(k + n_peak, nxt, len(L))))   # up to the next onset
        pk = int(np.argmax(L[seg])) + k
        out.append(Onset(t=j / rate, peak_db=float(L[pk] - B[pk]),
                         level=float(10.0 ** (L[pk] / 20.0))))
        last = j
    return out
