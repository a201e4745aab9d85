"""Equations of motion of one dyad during decompression (paper's Dynamic modelling section).

Two mechanics share the paper's Lagrangian (T eq. eq_kine, V eq. eq_pote); they differ only in
how the band drives the linkage and in which momentum the ground sees:

* ``paper`` (default) — Q = F_y dh/dtheta - mu_c sgn(theta') with F_y from eq_forcespecific
  (dl/dh taken at fixed b), ground reaction F_N = (m_T - m1) h'' + m_T g (eq_toget), and
  v0 = (m_T - m1) h'(t_off) / m_T (eq_consmom).
* ``exact`` — Q = -F_l dl/dtheta (virtual work with b varying with theta, hence energy
  consistent with E_P), and the centre-of-mass momentum of m2..m5,
  P = sum m_i y_i' = (M3/4) h', so F_N = (M3/4) h'' + m_T g and v0 = P / m_T.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from . import band, geometry
from .errors import ParameterError
from .params import Params

MECHANICS = ('paper', 'exact')
SQRT3 = math.sqrt(3.0)


def check_mechanics(mechanics: str) -> str:
    """Validate a mechanics name ('paper' or 'exact')."""
    if mechanics not in MECHANICS:
        raise ParameterError(f'unknown mechanics {mechanics!r}; choose one of {", ".join(MECHANICS)}')
    return mechanics


@dataclass(frozen=True)
class MassGroups:
    """The paper's substitution masses M1..M4 (eqs. eqn:eqlabel) [kg]."""

    M1: float
    M2: float
    M3: float
    M4: float


def mass_groups(params: Params) -> MassGroups:
    """M1 = m4+2m5, M2 = m2+4m3+5m4+8m5, M3 = m2+2m3+3m4+4m5, M4 = m3+2m4+2m5."""
    P = params
    return MassGroups(M1=P.m4 + 2 * P.m5, M2=P.m2 + 4 * P.m3 + 5 * P.m4 + 8 * P.m5,
                      M3=P.m2 + 2 * P.m3 + 3 * P.m4 + 4 * P.m5, M4=P.m3 + 2 * P.m4 + 2 * P.m5)


def total_mass(params: Params) -> float:
    """m_T = m1 + .. + m5 of one dyad (eq. eq_totmass); the robot's mass is 3 m_T [kg]."""
    return params.m1 + params.m2 + params.m3 + params.m4 + params.m5


def momentum_mass(params: Params, mechanics: str = 'paper') -> float:
    """Mass that multiplies h' in the moving parts' momentum: m_T - m1 (paper) or M3/4 (exact)."""
    if check_mechanics(mechanics) == 'paper':
        return total_mass(params) - params.m1
    return mass_groups(params).M3 / 4.0


def inertia_denominator(params: Params, theta):
    """a^2 (4 M1 cos 2theta + M2) + 4 (I1 + I2): four times the generalized inertia."""
    M = mass_groups(params)
    return params.a**2 * (4 * M.M1 * np.cos(2 * theta) + M.M2) + 4 * (params.I1 + params.I2)


def kinetic_energy(params: Params, theta, theta_dot):
    """T of eq. eq_kine [J]."""
    return inertia_denominator(params, theta) * np.asarray(theta_dot)**2 / 8.0


def potential_energy(params: Params, theta):
    """Gravitational V of eq. eq_pote [J]."""
    M = mass_groups(params)
    return 0.5 * params.a * params.g * M.M3 * np.sin(theta) + params.p * params.g * M.M4


def thrust(params: Params, theta, mechanics: str = 'paper'):
    """Thrust F_y along h [N]: eq_forcespecific (paper) or -F_l (dl/dtheta)/(dh/dtheta) (exact)."""
    f_l = band.band_force(params, geometry.l(params, theta))
    if check_mechanics(mechanics) == 'paper':
        return -f_l * geometry.dl_dh(params, theta)
    return -f_l * geometry.dl_dtheta(params, theta) / geometry.dh_dtheta(params, theta)


def driving_torque(params: Params, theta, mechanics: str = 'paper'):
    """The band's share of Q: F_y dh/dtheta (paper) or -F_l dl/dtheta (exact) [N m]."""
    f_l = band.band_force(params, geometry.l(params, theta))
    if check_mechanics(mechanics) == 'paper':
        return -f_l * geometry.dl_dh(params, theta) * geometry.dh_dtheta(params, theta)
    return -f_l * geometry.dl_dtheta(params, theta)


def gravity_torque(params: Params, theta):
    """dV/dtheta = a g M3 cos(theta) / 2 [N m]."""
    return 0.5 * params.a * params.g * mass_groups(params).M3 * np.cos(theta)


def net_static_torque(params: Params, theta, mechanics: str = 'paper'):
    """Driving minus gravity torque at rest; it must beat mu_c for motion to start [N m]."""
    return driving_torque(params, theta, mechanics) - gravity_torque(params, theta)


def generalized_force(params: Params, theta, theta_dot, mechanics: str = 'paper'):
    """Q = driving torque - mu_c sgn(theta') (eq. eq_genforce) [N m]."""
    return driving_torque(params, theta, mechanics) - params.mu_c * np.sign(theta_dot)


def theta_ddot(params: Params, theta, theta_dot, mechanics: str = 'paper', friction_sign=None):
    """The governing equation eq_lagrangiantotal for theta'' [rad/s^2].

    friction_sign overrides sgn(theta') (e.g. +1 at the release instant, when theta' = 0).
    """
    M = mass_groups(params)
    a = params.a
    s = np.sign(theta_dot) if friction_sign is None else friction_sign
    num = (4 * M.M1 * a * a * np.sin(2 * theta) * np.asarray(theta_dot)**2
           - 2 * a * np.cos(theta) * params.g * M.M3 + 4 * driving_torque(params, theta, mechanics)
           - 4 * params.mu_c * s)
    return num / inertia_denominator(params, theta)


def h_dot(params: Params, theta, theta_dot):
    """h' = 2 a cos(theta) theta' (eq. eq_hdot) [m/s]."""
    return 2 * params.a * np.cos(theta) * theta_dot


def h_ddot(params: Params, theta, theta_dot, theta_dd):
    """h'' = 2 a cos(theta) theta'' - 2 a sin(theta) theta'^2 (eq. eq_hddot) [m/s^2]."""
    return 2 * params.a * (np.cos(theta) * theta_dd - np.sin(theta) * np.asarray(theta_dot)**2)


def ground_reaction(params: Params, hdd, mechanics: str = 'paper'):
    """F_N = M h'' + m_T g with M = m_T - m1 (eq. eq_toget) or M3/4 (exact) [N]."""
    return momentum_mass(params, mechanics) * hdd + total_mass(params) * params.g


def make_rhs(params: Params, mechanics: str = 'paper') -> tuple[Callable, Callable]:
    """Fast scalar (rhs, ground_reaction) closures of state y = (theta, theta') for solve_ivp.

    rhs(t, y, s) takes the friction sign s as an argument, fixed over one integration segment.
    """
    check_mechanics(mechanics)
    M = mass_groups(params)
    a, c, p, q, l0, g = params.a, params.c, params.p, params.q, params.l0, params.g
    A0, C1, C2, mu = params.A0, params.C1, params.C2, params.mu_c
    k_cent, k_grav = 4 * M.M1 * a * a, 2 * a * g * M.M3
    I4 = 4 * (params.I1 + params.I2)
    a2 = a * a
    mm = momentum_mass(params, mechanics)
    wT = total_mass(params) * g
    aa, pp2 = a2 + p * p + q * q, 2 * a
    paper = mechanics == 'paper'
    sin, cos, sqrt = math.sin, math.cos, math.sqrt

    def accel(th: float, w: float, s: float) -> float:
        st, ct = sin(th), cos(th)
        hh = 2 * a * st + 2 * p
        bb = aa + pp2 * (p * st + q * ct)
        h2 = hh * hh
        root = sqrt(12 * bb * h2 * h2 - 3 * h2 * h2 * h2)
        lam = (c + root / (2 * h2)) / l0
        if lam > 1.0:
            fl = A0 * (2 * C1 * (lam - 1 / (lam * lam)) + 2 * C2 * (1 - 1 / (lam * lam * lam)))
            if paper:  # F_y dh/dtheta, F_y = sqrt(3) F_l h^3 / (2 sqrt(4 b^2 h^4 - h^6))
                tq = SQRT3 * fl * h2 * hh / (2 * sqrt(4 * bb * h2 * h2 - h2 * h2 * h2)) * 2 * a * ct
            else:  # -F_l dl/dtheta with b = b(theta)
                tq = -fl * SQRT3 / 4 * (8 * a * (p * ct - q * st) - 4 * a * hh * ct) / sqrt(4 * bb - h2)
        else:
            tq = 0.0
        den = a2 * (4 * M.M1 * (ct * ct - st * st) + M.M2) + I4
        return (k_cent * 2 * st * ct * w * w - k_grav * ct + 4 * tq - 4 * mu * s) / den

    def rhs(t: float, y, s: float = 1.0):
        th, w = y[0], y[1]
        return [w, accel(th, w, s)]

    def f_n(t: float, y, s: float = 1.0) -> float:
        th, w = y[0], y[1]
        hdd = 2 * a * (cos(th) * accel(th, w, s) - sin(th) * w * w)
        return mm * hdd + wT

    return rhs, f_n
