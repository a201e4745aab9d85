"""The one adapter between the virtual robot and the dynamical model (clover_sim.model).

The model gives the decompression (release to take-off: theta, h'' of the upper plate m5) and
the ballistic take-off figures (v0, flight time, energies). The model stops at take-off, so
this module adds three simple, documented pieces (docs/sim.md, 'Contact model'):

- momentum sharing: the plate moves at h'(t_off) > v0 at take-off; the leg stopper brings it
  to the dyad's v0 over `share_time` (a constant deceleration: the take-off plunge below 0 g);
- linkage ringing: a damped sinusoid on the plate's specific force after take-off and landing;
- landing: a unilateral linear spring-damper (stiffness from `landing_peak_g`, damping ratio
  `landing_zeta`) catching the robot at -v0; it may bounce, then settles at +1 g.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from .model import (DYADS, Params, load_params, simulate_jump, standing_angle)
from .model import h as model_h

SHARE_TIME = 0.005      # s, leg stopper: plate velocity h'(t_off) -> v0 (hardware.md: ~5 ms)
CONTACT_DT = 2e-4       # s, step of the landing spring-damper integration
SETTLE_TIME = 1.5       # s after landing simulated by the contact model


@dataclass(frozen=True)
class ContactModel:
    """Parameters of the take-off/flight/landing additions to the model (SI, g = model g)."""
    share_time: float = SHARE_TIME     # s, plate velocity shared with the foot after F_N = 0
    ring_g: float = 0.8                # g, amplitude of linkage ringing after take-off
    ring_hz: float = 28.0              # Hz, ringing frequency
    ring_tau: float = 0.05             # s, ringing decay time constant (gone after ~150 ms)
    landing_peak_g: float = 6.0        # g, peak deceleration of an undamped catch at v0
    landing_zeta: float = 0.25         # damping ratio of the landing spring-damper
    landing_ring_g: float = 1.5        # g, linkage ringing excited by the impact


@dataclass(frozen=True, eq=False)
class JumpProfile:
    """True kinematics of one jump as functions of time since latch release (s)."""
    params: Params
    mechanics: str
    contact: ContactModel
    theta_standing: float     # rad, standing (docked) leg angle
    t_takeoff: float          # s after release
    flight_time: float        # s, take-off to landing (ballistic, 2 v0 / g)
    v0: float                 # m/s
    hdot_takeoff: float       # m/s, plate velocity at F_N = 0
    apex: float               # m
    E_P: float                # J, whole robot (DYADS bands)
    E_K: float                # J, whole robot
    E_P_dyad: float           # J, per dyad as in the paper
    E_K_dyad: float           # J
    efficiency: float         # E_K / E_P
    mass: float               # kg, whole robot
    _t_dec: np.ndarray = field(repr=False, default=None)
    _a_dec: np.ndarray = field(repr=False, default=None)     # plate h'' during decompression
    _a_land: np.ndarray = field(repr=False, default=None)    # contact force / m after landing

    @property
    def t_landing(self) -> float:
        """Landing time after release [s]."""
        return self.t_takeoff + self.flight_time

    @property
    def duration(self) -> float:
        """Time after release when the robot has settled [s]."""
        return self.t_landing + SETTLE_TIME

    def specific_force(self, t) -> np.ndarray:
        """Upward specific force of the upper plate (m/s^2; +g at rest) at times t after release."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        g = self.params.g
        c = self.contact
        out = np.full(t.shape, g)
        dec = (t >= 0) & (t < self.t_takeoff)
        out[dec] = g + np.interp(t[dec], self._t_dec, self._a_dec)
        t_share_end = self.t_takeoff + c.share_time
        share = (t >= self.t_takeoff) & (t < t_share_end)
        out[share] = -(self.hdot_takeoff - self.v0) / c.share_time
        fl = (t >= t_share_end) & (t < self.t_landing)
        out[fl] = 0.0
        after = t >= t_share_end
        tr = t[after] - t_share_end
        out[after] += c.ring_g * g * np.exp(-tr / c.ring_tau) * np.sin(2 * math.pi * c.ring_hz * tr)
        land = t >= self.t_landing
        tl = t[land] - self.t_landing
        n = len(self._a_land)
        idx = np.minimum((tl / CONTACT_DT).astype(int), n - 1)
        out[land] += self._a_land[idx]
        out[land] += c.landing_ring_g * g * np.exp(-tl / c.ring_tau) * np.sin(2 * math.pi * c.ring_hz * 1.3 * tl)
        return out

    def summary(self) -> dict:
        """Scalar figures of the jump (whole-robot energies, SI units)."""
        return {'t_takeoff': self.t_takeoff, 'flight_time': self.flight_time, 'v0': self.v0,
                'apex': self.apex, 'E_K': self.E_K, 'E_P': self.E_P, 'E_K_dyad': self.E_K_dyad,
                'E_P_dyad': self.E_P_dyad, 'efficiency': self.efficiency, 'mass': self.mass}


def load(path: str | Path | None = None, overrides: Mapping[str, float] | None = None) -> Params:
    """Model parameters from a YAML file (default: the demonstrator) with NAME=VALUE overrides."""
    return load_params(path, overrides)


def height(params: Params, theta: float) -> float:
    """Linkage height h(theta) from the model's geometry [m]."""
    return float(model_h(params, theta))


def standing(params: Params, mechanics: str = 'paper') -> float:
    """Standing (docked) leg angle from the model's equilibria [rad]."""
    return float(standing_angle(params, mechanics))


def _landing_curve(v0: float, g: float, c: ContactModel) -> np.ndarray:
    """Contact force per mass (m/s^2) after a landing at -v0: unilateral spring-damper, may bounce."""
    omega = c.landing_peak_g * g / max(v0, 1e-3)
    k, d = omega * omega, 2.0 * c.landing_zeta * omega     # per unit mass
    n = int(SETTLE_TIME / CONTACT_DT) + 1
    a = np.empty(n)
    x, v = 0.0, -v0
    for i in range(n):
        f = -k * x - d * v if x < 0 else 0.0
        f = max(f, 0.0)
        a[i] = f
        v += (f - g) * CONTACT_DT
        x += v * CONTACT_DT
    return a


def build_profile(params: Params, mechanics: str = 'paper',
                  contact: ContactModel = ContactModel()) -> JumpProfile:
    """Run the model for `params` and wrap its curves into a JumpProfile."""
    r = simulate_jump(params, mechanics)
    curves = r.curves
    return JumpProfile(
        params=params, mechanics=mechanics, contact=contact,
        theta_standing=standing(params, mechanics), t_takeoff=float(r.t_takeoff),
        flight_time=float(r.flight_time), v0=float(r.v0), hdot_takeoff=float(r.hdot_takeoff),
        apex=float(r.apex), E_P=DYADS * float(r.E_P), E_K=DYADS * float(r.E_K),
        E_P_dyad=float(r.E_P), E_K_dyad=float(r.E_K), efficiency=float(r.efficiency),
        mass=DYADS * float(r.mass),
        _t_dec=np.asarray(curves.t, dtype=float), _a_dec=np.asarray(curves.hddot, dtype=float),
        _a_land=_landing_curve(float(r.v0), params.g, contact))
