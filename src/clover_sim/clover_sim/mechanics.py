"""Two-body mechanical model of one jump as the IMU on the upper plate feels it (docs/sim.md).

Bodies: the foot plate m1 and the linkage + upper plate (the moving mass M_b = m_T - m1 of the
paper, `model.momentum_mass`). Phases, all precomputed on a 10 kHz grid from the latch release:

1. decompression: the paper's DM (foot static, exact ground reaction F_N); take-off when F_N = 0;
2. free extension: the linkage keeps opening at h'(t_off) - 0 relative speed, the foot now
   hanging on it (internal force m1 g at take-off) until the leg stopper at full extension;
3. leg stopper: a stiff, damped (bilateral, the band holds the linkage on it) spring on the
   relative coordinate: the relative speed goes to 0 within a few ms, the plate's specific force
   swings strongly negative (it may clip at -4 g) and the robot moves as one at v0;
4. flight: ballistic; landing = the foot's first ground contact (the foot hangs the stopper
   travel lower than at take-off, so the flight is a little shorter than 2 v0 / g);
5. landing: a compliant, damped ground (Kelvin-Voigt contact); `bounces` rebounds with
   restitution `restitution`, the next impact is caught (critically damped) and the robot rests;
6. structural ringing: every impact (stopper, each ground contact) excites a zero-mean plate
   mode (20-80 Hz, decay 50-250 ms), partly on the lateral axes.

Everything is closed form per phase (numpy, no ODE loop), so a jump costs ~1 ms.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np
from clover_model import biquad, dynamics, geometry

from .errors import SimInputError

FS = 10_000.0          # Hz, grid of the mechanical signals
SETTLE = 1.5           # s simulated after the last ground contact starts
CATCH_SOFTER = 4.0     # the band's catch after a stopper rebound is this much softer than the pad

# name: (low, high, what it is physically) -- the ranges the domain randomisation draws from
RANGES: dict[str, tuple[float, float, str]] = {
    'stopper_time': (0.001, 0.008, 's, half period of the leg-stopper contact (stiffness of the '
                     'stopper pad and linkage): shorter = harder = deeper negative spike'),
    'stopper_zeta': (0.2, 1.0, 'damping ratio of the stopper contact (pad material)'),
    'ring_hz': (20.0, 80.0, 'Hz, first structural mode of plate + linkage (3D-printed parts)'),
    'ring_decay': (0.05, 0.25, 's, time for the ringing envelope to fall to 5 % (structural damping)'),
    'ring_stop_g': (0.2, 3.0, 'g, peak ringing excited by the leg-stopper impact'),
    'ring_land_g': (0.2, 3.0, 'g, peak ringing excited by the landing impacts'),
    'ring_lateral': (0.0, 0.6, 'fraction of the ringing on the lateral (x, y) axes (asymmetric '
                     'linkage, off-centre plate)'),
    'ring_lateral_ratio': (0.8, 1.25, 'lateral mode frequency / vertical mode frequency'),
    'ring_azimuth': (0.0, 2 * math.pi, 'rad, direction of the lateral ringing in the plate plane'),
    'ground_time': (0.005, 0.040, 's, half period of the landing contact (floor + foot pad '
                    'compliance): hard floor 5 ms, foam 40 ms'),
    'bounces': (0, 2, 'rebounds after the first ground contact before the robot rests'),
    'restitution': (0.1, 0.5, 'coefficient of restitution of a bouncing ground impact'),
}


@dataclass(frozen=True)
class MechConfig:
    """The effects of the mechanical model; defaults are mid-range (the running virtual robot)."""
    stopper_time: float = 0.003
    stopper_zeta: float = 0.5
    ring_hz: float = 40.0
    ring_decay: float = 0.15
    ring_stop_g: float = 1.5
    ring_land_g: float = 1.5
    ring_lateral: float = 0.3
    ring_lateral_ratio: float = 1.1
    ring_azimuth: float = 0.7
    ground_time: float = 0.015
    bounces: int = 1
    restitution: float = 0.3

    def __post_init__(self) -> None:
        for f in fields(self):
            lo, hi, _ = RANGES[f.name]
            v = getattr(self, f.name)
            if not lo <= v <= hi:
                raise SimInputError(f'{f.name} = {v!r} is outside its range {lo:g}..{hi:g}')
        if int(self.bounces) != self.bounces:
            raise SimInputError('bounces must be an integer')

    def replace(self, **changes) -> MechConfig:
        from dataclasses import replace
        return replace(self, **changes)


@dataclass(frozen=True, eq=False)
class MechJump:
    """One jump's true kinematics: specific force of the plate (body frame) from the release."""
    push_time: float          # s, release to take-off: F_N = 0, the foot leaves the ground
    t_landing: float          # s after release: the foot's first ground contact
    t_stopper: float          # s after release: leg-stopper contact starts
    v0: float                 # m/s, centre-of-mass take-off velocity (paper eq_consmom)
    v_impact: float           # m/s, foot speed at the first ground contact
    contacts: tuple           # (start, end) s of every ground contact (end inf: at rest)
    g: float                  # m/s^2
    force: np.ndarray = field(repr=False)      # (N, 3) m/s^2 on the FS grid, body frame
    foot_z: np.ndarray = field(repr=False)     # m, foot height above the floor on the grid

    @property
    def duration(self) -> float:
        return len(self.force) / FS

    def specific_force(self, t) -> np.ndarray:
        """(len(t), 3) body-frame specific force at times t (s after release); +g z at rest."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        idx = np.clip(np.rint(t * FS).astype(np.int64), 0, len(self.force) - 1)
        out = self.force[idx]
        out[t < 0] = (0.0, 0.0, self.g)
        return out


def ring_kernel(hz: float, decay: float) -> tuple[np.ndarray, np.ndarray]:
    """Digital filter (b, a) of the zero-mean plate mode: s w / ((s + 1/tau)^2 + w^2) at FS."""
    w = 2 * math.pi * hz
    tau = decay / 3.0                 # exp(-3) ~ 5 %
    return biquad.bilinear2((w, 0.0), (1.0, 2.0 / tau, 1.0 / tau ** 2 + w * w), FS)


def ringing(excitation: np.ndarray, hz: float, decay: float, peak: float) -> np.ndarray:
    """Plate-mode response to an impact force (per mass), scaled so its largest swing is `peak`."""
    if peak == 0 or not np.any(excitation):
        return np.zeros_like(excitation)
    b, a = ring_kernel(hz, decay)
    r = biquad.lfilter(b, a, excitation)
    m = np.abs(r).max()
    return r * (peak / m) if m > 0 else r


def _contact(v_in: float, omega: float, zeta: float, a_pre: float, t: np.ndarray,
             y0: float = 0.0):
    """Kelvin-Voigt contact: compression y, rate y', force per mass at t >= 0 (closed form).

    y'' + 2 zeta omega y' + omega^2 y = a_pre, y(0) = y0, y'(0) = v_in.
    """
    yp = a_pre / omega ** 2
    if zeta < 1.0:
        wd = omega * math.sqrt(1 - zeta * zeta)
        A = y0 - yp
        B = (v_in + zeta * omega * A) / wd
        e = np.exp(-zeta * omega * t)
        c, s = np.cos(wd * t), np.sin(wd * t)
        y = yp + e * (A * c + B * s)
        dy = e * ((-zeta * omega * A + wd * B) * c + (-zeta * omega * B - wd * A) * s)
    else:                               # critically damped
        A = y0 - yp
        B = v_in + omega * A
        e = np.exp(-omega * t)
        y = yp + (A + B * t) * e
        dy = (B - omega * (A + B * t)) * e
    return y, dy, omega ** 2 * y + 2 * zeta * omega * dy


def build_mechanics(result, params, cfg: MechConfig = MechConfig()) -> MechJump:
    """The mechanical jump for a model JumpResult (clover_model.simulate_jump) and `cfg`."""
    g = params.g
    m_T = dynamics.total_mass(params)
    M_b = dynamics.momentum_mass(params, result.mechanics)     # moving mass on the linkage
    m1 = m_T - M_b
    mu = M_b * m1 / m_T                                         # reduced mass of foot/body
    curves = result.curves
    t_off = float(result.push_time)
    u0 = float(result.hdot_takeoff)                             # relative speed at take-off
    v0 = float(result.v0)
    # free extension to the stopper at full extension, internal force m1 g (take-off value)
    travel = float(geometry.h(params, 0.5 * math.pi) - geometry.h(params, result.theta_takeoff))
    a_rel = m1 * g / mu
    disc = u0 * u0 - 2 * a_rel * travel
    if disc <= 0:
        raise SimInputError('the linkage does not reach the leg stopper after take-off')
    t_free = (u0 - math.sqrt(disc)) / a_rel
    u_s = math.sqrt(disc)
    t_stop = t_off + t_free
    # foot: CoM ballistic at v0 from take-off, the foot hangs (M_b/m_T) x the extension lower
    drop = M_b / m_T * travel
    disc_l = v0 * v0 - 2 * g * drop
    t_land = t_off + (v0 + math.sqrt(disc_l)) / g
    v_imp = math.sqrt(disc_l)

    # ground contacts: bounces, then a critically damped catch
    w_g = math.pi / cfg.ground_time
    lnr = math.log(cfg.restitution)
    zeta_b = -lnr / math.sqrt(math.pi ** 2 + lnr ** 2)
    contacts = []
    t_c, v_c = t_land, v_imp
    segments = []                       # (start, zeta, v_in, end)
    for k in range(int(cfg.bounces) + 1):
        if k < cfg.bounces:
            tt = np.arange(1, int(4 * cfg.ground_time * FS)) / FS
            y, dy, F = _contact(v_c, w_g, zeta_b, g, tt)
            sep = np.flatnonzero(F <= 0)
            if len(sep):
                i = int(sep[0])
                t_end = t_c + tt[i]
                v_out = -float(dy[i])
                segments.append((t_c, zeta_b, v_c, t_end))
                contacts.append((t_c, t_end))
                t_c, v_c = t_end + 2 * v_out / g, v_out
                continue
        segments.append((t_c, 1.0, v_c, math.inf))
        contacts.append((t_c, math.inf))
        break
    t_end_all = contacts[-1][0] + SETTLE
    n = int(math.ceil(t_end_all * FS)) + 1
    t = np.arange(n) / FS
    fz = np.zeros(n)
    dec = t < t_off
    fz[dec] = g + np.interp(t[dec], curves.t, curves.hddot)
    free = (t >= t_off) & (t < t_stop)
    fz[free] = -m1 * g / M_b
    # stopper: unilateral Kelvin-Voigt until it lets go, then the band holds the linkage on it
    # (critically damped); the internal force F per reduced mass decelerates the plate by F mu/M_b
    w_s = math.pi / cfg.stopper_time
    stop_force = np.zeros(n)
    tt = np.arange(0, int(4 * cfg.stopper_time * FS)) / FS
    y, dy, F = _contact(u_s, w_s, cfg.stopper_zeta, 0.0, tt)
    sep = np.flatnonzero((F <= 0) & (tt > 0))
    i_sep = int(sep[0]) if len(sep) else len(tt)
    i0 = int(math.ceil(t_stop * FS))
    first = np.maximum(F[:i_sep], 0.0)
    stop_force[i0:i0 + i_sep] = first[:max(0, min(i_sep, n - i0))]
    if len(sep):
        i1 = i0 + i_sep
        _, _, F2 = _contact(float(dy[i_sep]), w_s / CATCH_SOFTER, 1.0, 0.0, t[i1:] - t[i1],
                            y0=float(y[i_sep]))
        stop_force[i1:] = F2
    stop_force *= mu / M_b
    st = t >= t_stop
    fz[st] = -stop_force[st]
    # ground contacts on top of flight (0 g)
    ground = np.zeros(n)
    for (t0, zeta, v_in, t1) in segments:
        m = (t >= t0) & (t < t1)
        _, _, F = _contact(v_in, w_g, zeta, g, t[m] - t0)
        ground[m] = np.maximum(F, 0.0)
    fz += ground
    force = np.zeros((n, 3))
    force[:, 2] = fz
    # structural ringing, one plate mode per impact class (stopper, ground)
    for exc, peak in ((stop_force, cfg.ring_stop_g * g), (ground * (t >= t_land), cfg.ring_land_g * g)):
        rz = ringing(exc, cfg.ring_hz, cfg.ring_decay, peak)
        rl = ringing(exc, cfg.ring_hz * cfg.ring_lateral_ratio, cfg.ring_decay,
                     peak * cfg.ring_lateral)
        force[:, 2] += rz
        force[:, 0] += rl * math.cos(cfg.ring_azimuth)
        force[:, 1] += rl * math.sin(cfg.ring_azimuth)
    # foot height (for the truth and plots)
    tau = np.maximum(t - t_off, 0.0)
    foot = np.where(t < t_off, 0.0, v0 * tau - 0.5 * g * tau * tau
                    - M_b / m_T * np.minimum(u0 * tau - 0.5 * a_rel * tau * tau, travel))
    foot = np.where(t >= t_land, 0.0, np.maximum(foot, 0.0))
    return MechJump(push_time=t_off, t_landing=t_land, t_stopper=t_stop, v0=v0,
                    v_impact=v_imp, contacts=tuple(contacts), g=g, force=force, foot_z=foot)
