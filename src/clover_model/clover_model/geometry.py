"""Linkage geometry (paper eqs. var_h, var_leg, eq_elonga): h, b, l and their derivatives.

All functions accept a scalar or a numpy array of leg angles theta [rad] and broadcast.
"""
from __future__ import annotations

import numpy as np

from .errors import ParameterError
from .params import Params

SQRT3 = float(np.sqrt(3.0))


def h(params: Params, theta):
    """Linkage height h = 2 a sin(theta) + 2 p (eq. var_h) [m]."""
    return 2.0 * params.a * np.sin(theta) + 2.0 * params.p


def dh_dtheta(params: Params, theta):
    """dh/dtheta = 2 a cos(theta) [m/rad]."""
    return 2.0 * params.a * np.cos(theta)


def theta_of_h(params: Params, height):
    """Inverse of h(theta) on -pi/2..pi/2: the leg angle giving linkage height `height`."""
    s = (np.asarray(height, dtype=float) - 2.0 * params.p) / (2.0 * params.a)
    if np.any(np.abs(s) > 1.0):
        raise ParameterError(f'linkage height outside the reachable range '
                             f'[{2 * params.p - 2 * params.a:g}, {2 * params.p + 2 * params.a:g}] m')
    out = np.arcsin(s)
    return float(out) if out.ndim == 0 else out


def b2(params: Params, theta):
    """b^2 = a^2 + p^2 + q^2 + 2 a (p sin + q cos) (eq. var_leg) [m^2]."""
    a, p, q = params.a, params.p, params.q
    return a * a + p * p + q * q + 2.0 * a * (p * np.sin(theta) + q * np.cos(theta))


def b(params: Params, theta):
    """Body-leg joint to band anchorage distance b (eq. var_leg) [m]."""
    return np.sqrt(b2(params, theta))


def l(params: Params, theta):
    """Band length l = c + sqrt(12 b^2 h^4 - 3 h^6) / (2 h^2) (eq. eq_elonga) [m].

    Algebraically l = c + sqrt(3) (a cos(theta) + q): the band joins the anchorage points of
    two neighbouring dyads, 120 degrees apart on a circle of radius a cos(theta) + q.
    """
    hh = h(params, theta)
    return params.c + np.sqrt(12.0 * b2(params, theta) * hh**4 - 3.0 * hh**6) / (2.0 * hh**2)


def dl_dh(params: Params, theta):
    """Paper's dl/dh at fixed b (eq. eq_forcespecific): -sqrt(3) h^3 / (2 sqrt(4 b^2 h^4 - h^6))."""
    hh = h(params, theta)
    return -SQRT3 * hh**3 / (2.0 * np.sqrt(4.0 * b2(params, theta) * hh**4 - hh**6))


def dl_dtheta(params: Params, theta):
    """Exact total dl/dtheta with b varying with theta (equals -sqrt(3) a sin(theta)) [m/rad]."""
    a, p, q = params.a, params.p, params.q
    hh = h(params, theta)
    d4b2 = 8.0 * a * (p * np.cos(theta) - q * np.sin(theta))
    dh2 = 2.0 * hh * dh_dtheta(params, theta)
    return SQRT3 / 4.0 * (d4b2 - dh2) / np.sqrt(4.0 * b2(params, theta) - hh**2)


def theta_min(params: Params) -> float:
    """The smallest leg angle with a positive linkage height (h = 0 below it)."""
    return float(-np.arcsin(min(1.0, params.p / params.a)))


def slack_angle(params: Params) -> float | None:
    """The leg angle in [0, pi/2] at which the band reaches its natural length l0, or None."""
    # l = c + sqrt(3)(a cos + q) is monotone decreasing on [0, pi/2]
    cos_s = ((params.l0 - params.c) / SQRT3 - params.q) / params.a
    if cos_s >= 1.0:
        return None  # slack everywhere on [0, pi/2]
    if cos_s <= 0.0:
        return float(np.pi / 2)  # stretched all the way to full extension
    return float(np.arccos(cos_s))
