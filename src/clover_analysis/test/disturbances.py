"""Handling disturbances the virtual robot lacks: bumps, re-docking, carrying, tipping, drops.

Specific force in the sensor frame at 1 kHz, run through the sensor's 62.5 Hz Butterworth,
decimated, noised and clipped like the BNO055 (only the sensor model, no robot physics).
"""
from __future__ import annotations

import numpy as np
from scipy import signal

G = 9.80665


def handling(duration_s: float, rate: float = 150.0, seed: int = 0, range_g: float = 4.0):
    """(stamps_ns, accel, sat) of idle rest with random bumps, carries, tips, re-docks and drops."""
    rng = np.random.default_rng(seed)
    fs = 1000.0
    n = int(duration_s * fs)
    t = np.arange(n) / fs
    up = np.tile([0.0, 0.0, 1.0], (n, 1))
    extra = np.zeros((n, 3))
    i = int(rng.uniform(1, 5) * fs)
    while i < n - 3000:
        kind = rng.choice(['bump', 'carry', 'tip', 'redock', 'drop', 'shake'])
        if kind == 'bump':                           # knock on the table: short spike
            w = int(rng.uniform(3, 15))
            extra[i:i + w] += rng.normal(0, 1, 3) * rng.uniform(1, 6) * G
            i += w
        elif kind == 'carry':                        # lifted and carried: swaying around 1 g
            w = int(rng.uniform(2, 8) * fs)
            w = min(w, n - i - 1)
            sway = np.cumsum(rng.normal(0, 0.02, (w, 3)), axis=0)
            extra[i:i + w] += (sway - sway.mean(axis=0)) * G * 0.3
            i += w
        elif kind == 'tip':                          # falls over onto its side and stays
            w = min(int(rng.uniform(1, 5) * fs), n - i - 1)
            ang = np.minimum(np.arange(w) / 300.0, 1.0) * np.pi / 2
            up[i:i + w] = np.stack([np.sin(ang), np.zeros(w), np.cos(ang)], axis=1)
            extra[i + 300:i + 330] += rng.uniform(1, 3) * G * np.array([1.0, 0, 0])
            i += w
        elif kind == 'redock':                       # lifted, put back with a thump
            extra[i:i + 120, 2] += -0.4 * G
            extra[i + 120:i + 200, 2] += 0.6 * G
            extra[i + 400:i + 410, 2] += rng.uniform(1, 3) * G
            i += 600
        elif kind == 'drop':                         # slips from the hand: free fall, no push
            w = int(rng.uniform(0.1, 0.3) * fs)
            extra[i:i + w] -= up[i:i + w] * G
            extra[i + w:i + w + 20, 2] += rng.uniform(3, 8) * G
            i += w + 20
        else:                                        # shaken by hand
            w = int(rng.uniform(0.5, 2) * fs)
            extra[i:i + w] += np.sin(2 * np.pi * rng.uniform(2, 6) * t[:w, None]) * rng.uniform(0.5, 2) * G
            i += w
        i += int(rng.uniform(0.5, 6) * fs)
    f = up * G + extra
    sos = signal.butter(2, 62.5, fs=fs, output='sos')
    f = signal.sosfilt(sos, f, axis=0, zi=signal.sosfilt_zi(sos)[:, :, None] * f[0][None, None, :])[0]
    step = fs / rate
    idx = np.arange(0, n, step).astype(int)
    a = f[idx] + rng.normal(0, 0.08, (len(idx), 3))
    lim = range_g * G
    sat = (np.abs(a) >= lim).any(axis=1)
    a = np.clip(a, -lim, lim)
    stamps = (idx / fs * 1e9).astype(np.int64) + 1_700_000_000_000_000_000
    return stamps, a, sat
