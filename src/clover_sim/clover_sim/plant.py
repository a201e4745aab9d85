"""The mechanical robot: reel and latch (theta while winding), the jump in progress, docking."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .jump_profile import JumpProfile


@dataclass(frozen=True)
class JumpTimes:
    """True times (s, simulation clock) of one jump's events and its model figures."""
    index: int
    t_release: float
    t_takeoff: float
    t_landing: float
    theta_release: float
    profile: JumpProfile


class Plant:
    """Reel, linkage angle theta and the current jump, as functions of true time (s)."""

    def __init__(self, profile: JumpProfile) -> None:
        self.profile = profile
        self.theta0 = profile.params.theta0
        self.docked = True
        self._theta = profile.theta_standing     # theta when the reel last changed speed
        self._t_ref = 0.0
        self._rate = 0.0                         # rad/s of theta decrease (reel winding)
        self.speed_frac = 0.0                    # commanded fraction of full speed
        self._winds: list[tuple[float, float, float]] = []   # (t_start, t_end, speed_frac)
        self.jumps: list[JumpTimes] = []

    @property
    def winding(self) -> bool:
        """True while the reel motor runs."""
        return self._rate > 0.0

    def theta_at(self, t: float) -> float:
        """Linkage angle at time t (rad): the standing angle minus what the reel wound."""
        return max(self.theta0, self._theta - self._rate * (t - self._t_ref))

    def start_wind(self, t: float, rate: float, speed_frac: float) -> None:
        """Reel on at `rate` rad/s of theta (the motor model: theta falls linearly)."""
        self._theta, self._t_ref, self._rate = self.theta_at(t), t, rate
        self.speed_frac = speed_frac
        self._winds.append((t, float('inf'), speed_frac))

    def stop_wind(self, t: float) -> None:
        """Reel off; the worm gear holds theta."""
        if self._rate > 0.0:
            self._theta, self._t_ref, self._rate = self.theta_at(t), t, 0.0
            start, _, frac = self._winds[-1]
            self._winds[-1] = (start, t, frac)
        self.speed_frac = 0.0

    def release_due(self) -> float | None:
        """True time at which theta reaches theta0 at the current reel rate, or None."""
        if self._rate <= 0.0:
            return None
        return self._t_ref + (self._theta - self.theta0) / self._rate

    def release(self, t: float) -> JumpTimes:
        """The latch opens at t: start a jump with the model's profile."""
        self.stop_wind(t)
        p = self.profile
        jump = JumpTimes(index=len(self.jumps) + 1, t_release=t, t_takeoff=t + p.push_time,
                         t_landing=t + p.t_landing, theta_release=self.theta0, profile=p)
        self.jumps.append(jump)
        self.docked = False
        self._theta = self.theta0
        return jump

    def redock(self, t: float) -> None:
        """Put the robot back on its dock, standing, latch closed."""
        self.stop_wind(t)
        self._theta, self._t_ref = self.profile.theta_standing, t
        self.docked = True

    def specific_force(self, t: np.ndarray) -> np.ndarray:
        """(len(t), 3) true body-frame specific force of the upper plate (m/s^2) at true times t."""
        g = self.profile.params.g
        out = np.zeros((len(t), 3))
        out[:, 2] = g
        for jump in self.jumps[-2:]:
            rel = t - jump.t_release
            m = (rel >= 0) & (rel < jump.profile.duration)
            if m.any():
                out[m] = jump.profile.specific_force(rel[m])
        return out

    def vibration(self, t: np.ndarray) -> np.ndarray:
        """Reel motor speed fraction (0..1) at true times t, for the winding vibration."""
        out = np.zeros(t.shape)
        for start, end, frac in self._winds[-3:]:
            out[(t >= start) & (t < end)] = frac
        return out

    def quiet(self, t0: float, t1: float) -> bool:
        """True if over [t0, t1] no jump is in progress and the reel is off (exactly the cases
        where specific_force is g along z and vibration 0), so the sensor sees a plant at rest."""
        for jump in self.jumps[-2:]:
            if jump.t_release <= t1 and t0 < jump.t_release + jump.profile.duration:
                return False
        for start, end, frac in self._winds[-3:]:
            if frac and start <= t1 and t0 < end:
                return False
        return True
