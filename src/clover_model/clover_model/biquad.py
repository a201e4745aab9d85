"""One second-order IIR section (biquad) in numpy: the filters the running stack needs, without scipy.signal.

The virtual robot's BNO055 model (a 2nd-order Butterworth low-pass at 1 kHz), its plate-mode
ringing (a 2nd-order resonator at 10 kHz) and the detector's edge tables (the same low-pass on a
50 kHz grid) each need one biquad. `import scipy.signal` costs ~1.4 s of CPU and ~75 MiB of
resident memory (docs/performance.md, "imports"), and it was the longest part of the virtual
robot's start; these few lines compute the same numbers (the direct form II transposed that
scipy's `sosfilt` / `lfilter` run, in the same order: bit-identical for the same coefficients;
the Butterworth design agrees with `scipy.signal.butter` to a few ulp).

An `sos` here is scipy's layout for one section: shape (1, 6), [b0, b1, b2, 1, a1, a2]; a state
`zi` has shape (1, 2, ...) as scipy's `sosfilt` takes it.
"""
from __future__ import annotations

import math

import numpy as np


def butter2_lowpass(cutoff_hz: float, fs: float) -> np.ndarray:
    """2nd-order Butterworth low-pass at `cutoff_hz` for sample rate `fs`, as one sos row.

    The analog prototype 1 / (s^2 + sqrt(2) s + 1) through the bilinear transform with the
    cutoff pre-warped (K = tan(pi fc / fs)), as scipy.signal.butter(2, fc, fs=fs, output='sos')."""
    if not 0.0 < cutoff_hz < fs / 2:
        raise ValueError(f'cutoff {cutoff_hz:g} Hz must be in (0, {fs / 2:g}) Hz for fs {fs:g} Hz')
    k = math.tan(math.pi * cutoff_hz / fs)
    k2, r = k * k, math.sqrt(2.0) * k
    norm = 1.0 / (1.0 + r + k2)
    b0 = k2 * norm
    return np.array([[b0, 2.0 * b0, b0, 1.0, 2.0 * (k2 - 1.0) * norm, (1.0 - r + k2) * norm]])


def bilinear2(num: tuple[float, float], den: tuple[float, float, float], fs: float) -> tuple[np.ndarray, np.ndarray]:
    """Digital (b, a) of the analog (n1 s + n0) / (d2 s^2 + d1 s + d0) by the bilinear transform
    s = 2 fs (z - 1) / (z + 1), without pre-warping (scipy.signal.bilinear(num, den, fs)); a[0] = 1."""
    n1, n0 = num
    d2, d1, d0 = den
    c = 2.0 * fs
    b = np.array([n1 * c + n0, 2.0 * n0, n0 - n1 * c])
    a = np.array([d2 * c * c + d1 * c + d0, 2.0 * (d0 - d2 * c * c), d2 * c * c - d1 * c + d0])
    return b / a[0], a / a[0]


def steady_state(sos: np.ndarray) -> np.ndarray:
    """The state (1, 2) of the section at rest under a unit input (scipy.signal.sosfilt_zi of one
    section): output = DC gain g, z1 = g - b0, z2 = b2 - a2 g."""
    b0, b1, b2, _, a1, a2 = (float(v) for v in sos[0])
    g = (b0 + b1 + b2) / (1.0 + a1 + a2)
    return np.array([[g - b0, b2 - a2 * g]])


def sosfilt(sos: np.ndarray, x: np.ndarray, axis: int = 0, zi: np.ndarray | None = None):
    """Filter `x` along `axis` with one section; (y, zf) with a state `zi` (1, 2, *rest), y alone
    without one (scipy.signal.sosfilt's contract). The loop runs over `axis`, vectorised over the
    other axes: fine for the short blocks and small tables it serves (thousands of samples)."""
    x = np.moveaxis(np.asarray(x, dtype=float), axis, 0)
    b0, b1, b2, _, a1, a2 = (float(v) for v in sos[0])
    shape = x.shape[1:]
    if zi is None:
        z1, z2 = np.zeros(shape), np.zeros(shape)
    else:
        z1, z2 = np.array(zi[0, 0], dtype=float), np.array(zi[0, 1], dtype=float)
    y = np.empty_like(x)
    if not shape:                      # 1-D: Python floats are ~10x faster than 0-d arrays
        z1f, z2f = float(z1), float(z2)
        out = [0.0] * len(x)
        for i, xi in enumerate(x.tolist()):
            yi = b0 * xi + z1f
            z1f = b1 * xi - a1 * yi + z2f
            z2f = b2 * xi - a2 * yi
            out[i] = yi
        y[:] = out
        z1, z2 = np.array(z1f), np.array(z2f)
    else:
        for i in range(len(x)):
            xi = x[i]
            yi = b0 * xi + z1
            z1 = b1 * xi - a1 * yi + z2
            z2 = b2 * xi - a2 * yi
            y[i] = yi
    y = np.moveaxis(y, 0, axis)
    if zi is None:
        return y
    return y, np.stack([z1, z2])[None]


def lfilter(b: np.ndarray, a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """1-D `x` through the 2nd-order (b, a) (scipy.signal.lfilter(b, a, x) for len(b) == len(a) == 3)."""
    b, a = np.asarray(b, dtype=float), np.asarray(a, dtype=float)
    if b.shape != (3,) or a.shape != (3,):
        raise ValueError(f'a biquad has 3 b and 3 a coefficients, not {b.shape[0]} and {a.shape[0]}')
    sos = np.concatenate([b, a])[None] / a[0]
    return sosfilt(sos, x)
