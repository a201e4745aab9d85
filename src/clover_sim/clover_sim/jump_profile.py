"""The one adapter between the virtual robot and the dynamical model (clover_model).

The model gives the decompression (release to take-off: theta, h'' of the upper plate m5) and
the take-off figures (v0, energies); clover_sim.mechanics turns them into the two-body
mechanical jump (leg stopper, flight, compliant landing with bounces, structural ringing) whose
body-frame specific force the IMU model samples (docs/sim.md, 'Mechanical model').
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from clover_model import DYADS, Params, load_params, simulate_jump, standing_angle
from clover_model import h as model_h

from .mechanics import MechConfig, MechJump, build_mechanics

ContactModel = MechConfig      # the former name of the post-take-off parameters


@dataclass(frozen=True, eq=False)
class JumpProfile:
    """True kinematics of one jump as functions of time since latch release (s)."""
    params: Params
    mechanics: str
    contact: MechConfig
    theta_standing: float     # rad, standing (docked) leg angle
    push_time: float          # s, release to take-off (F_N = 0): the model's push_time
    t_landing: float          # s after release: the foot's first ground contact
    v0: float                 # m/s, centre-of-mass take-off velocity
    hdot_takeoff: float       # m/s, plate velocity at F_N = 0
    apex: float               # m
    E_P: float                # J, per dyad (one band) as in the paper
    E_K: float                # J, per dyad
    E_P_robot: float          # J, whole robot (DYADS bands)
    E_K_robot: float          # J, whole robot
    efficiency: float         # E_K / E_P
    mass_robot: float         # kg, whole robot
    mech: MechJump = field(repr=False, default=None)

    @property
    def flight_time(self) -> float:
        """Take-off (foot leaves) to landing (foot's first contact) [s]."""
        return self.t_landing - self.push_time

    @property
    def duration(self) -> float:
        """Time after release when the robot has settled [s]."""
        return self.mech.duration

    def specific_force(self, t) -> np.ndarray:
        """(len(t), 3) body-frame specific force of the upper plate (m/s^2; +g z at rest)."""
        return self.mech.specific_force(t)

    def summary(self) -> dict:
        """Scalar figures of the jump (SI units; unsuffixed energies per dyad, `_robot` whole robot)."""
        return {'push_time': self.push_time, 'flight_time': self.flight_time, 'v0': self.v0,
                'apex': self.apex, 'E_K': self.E_K, 'E_P': self.E_P, 'E_K_robot': self.E_K_robot,
                'E_P_robot': self.E_P_robot, 'efficiency': self.efficiency, 'mass_robot': self.mass_robot}


def load(path: str | Path | None = None, overrides: Mapping[str, float] | None = None) -> Params:
    """Model parameters from a YAML file (default: the demonstrator) with NAME=VALUE overrides."""
    return load_params(path, overrides)


def height(params: Params, theta: float) -> float:
    """Linkage height h(theta) from the model's geometry [m]."""
    return float(model_h(params, theta))


def standing(params: Params, mechanics: str = 'paper') -> float:
    """Standing (docked) leg angle from the model's equilibria [rad]."""
    return float(standing_angle(params, mechanics))


def build_profile(params: Params, mechanics: str = 'paper',
                  contact: MechConfig = MechConfig()) -> JumpProfile:
    """Run the model for `params` and the mechanical model for `contact` into a JumpProfile."""
    r = simulate_jump(params, mechanics)
    mech = build_mechanics(r, params, contact)
    return JumpProfile(
        params=params, mechanics=mechanics, contact=contact,
        theta_standing=standing(params, mechanics), push_time=float(mech.push_time),
        t_landing=float(mech.t_landing), v0=float(r.v0), hdot_takeoff=float(r.hdot_takeoff),
        apex=float(r.apex), E_P=float(r.E_P), E_K=float(r.E_K),
        E_P_robot=float(r.E_P_robot), E_K_robot=float(r.E_K_robot), efficiency=float(r.efficiency),
        mass_robot=DYADS * float(r.mass), mech=mech)
