"""Per-jump reports: kinematics from the flight time, energies per dyad from the robot model."""
from __future__ import annotations

import math
from dataclasses import dataclass

from clover_msgs_py.contract.report import JumpReport

from ..errors import AnalysisInputError
from .jumps import JumpEvents


@dataclass(frozen=True)
class RobotFigures:
    """What the report needs from the model, per dyad (paper convention, docs/model.md)."""
    m_T: float     # kg, one dyad's moving mass (robot mass / 3)
    E_P: float     # J, one band's stored energy at theta0
    g: float       # m/s^2

    @classmethod
    def from_params(cls, params) -> RobotFigures:
        """m_T = total_mass(params) and E_P = stored_energy(params) at theta0."""
        from clover_sim import model
        return cls(m_T=float(model.total_mass(params)), E_P=float(model.stored_energy(params)),
                   g=float(params.g))

    @classmethod
    def load(cls, params_file: str | None = None) -> RobotFigures:
        """From a robot model YAML (None: the model's default demonstrator)."""
        from clover_sim import model
        try:
            return cls.from_params(model.load_params(params_file or None))
        except model.ModelError as exc:
            raise AnalysisInputError(f'robot parameters: {exc}') from None


def make_report(events: JumpEvents, figures: RobotFigures, index: int) -> JumpReport:
    """JumpReport: v0 = g t/2, apex = v0^2/2g, E_K = m_T v0^2/2, efficiency = E_K/E_P."""
    flight = float(events.t_landing - events.t_takeoff) if events.complete else math.nan
    v0 = figures.g * flight / 2.0
    E_K = 0.5 * figures.m_T * v0 * v0
    return JumpReport(t_release=float(events.t_release), t_takeoff=float(events.t_takeoff),
                      t_landing=float(events.t_landing), flight_time=flight, v0=v0,
                      apex=v0 * v0 / (2.0 * figures.g), E_K=E_K, E_P=figures.E_P,
                      efficiency=E_K / figures.E_P if figures.E_P > 0 else math.nan,
                      flags=events.flags, confidence=events.confidence, index=index)
