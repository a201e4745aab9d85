"""The CLOVER paper's dynamical model as a pure library (numpy/scipy, no ROS).

All quantities are per dyad, as in the paper (one band, m_T = m1+..+m5 = one third of the
robot); whole-robot mass and energies are DYADS = 3 times larger, efficiency/v0/times equal.
"""
from .band import band_force, energy_at_stretch, stored_energy, stored_energy_numeric, stretch
from .dynamics import (MECHANICS, driving_torque, generalized_force, gravity_torque,
                       ground_reaction, h_ddot, h_dot, kinetic_energy, mass_groups,
                       momentum_mass, net_static_torque, potential_energy, theta_ddot, thrust,
                       total_mass)
from .equilibria import Equilibrium, find_equilibria, standing_angle, standing_height
from .errors import (FitError, IntegrationError, ModelError, NoDecompressionError, OutputError,
                     NoTakeoffError, ParameterError)
from .fit import FrictionFit, FrictionFitSummary, fit_friction, fit_friction_many
from .geometry import b, dh_dtheta, dl_dh, dl_dtheta, h, l, slack_angle, theta_of_h
from .jump import JumpCurves, JumpResult, check_release, jump_efficiency, simulate_jump
from .params import DYADS, Params, default_params_path, load_params, names, parse_assignment
from .portrait import Trajectory, trajectory
from .sweep import FIG7_PARAMETERS, SweepResult, proportional_sweep, sweep


def robot_mass(params: Params) -> float:
    """Mass of the whole robot, DYADS x m_T [kg] (paper: 75.3 g)."""
    return DYADS * total_mass(params)


__all__ = [
    'DYADS', 'FIG7_PARAMETERS', 'MECHANICS', 'Equilibrium', 'FitError', 'FrictionFit',
    'FrictionFitSummary', 'IntegrationError', 'JumpCurves', 'JumpResult', 'ModelError',
    'NoDecompressionError', 'NoTakeoffError', 'OutputError', 'ParameterError', 'Params', 'SweepResult',
    'Trajectory', 'b', 'band_force', 'check_release', 'default_params_path', 'dh_dtheta', 'dl_dh',
    'dl_dtheta', 'driving_torque', 'energy_at_stretch', 'find_equilibria', 'fit_friction',
    'fit_friction_many', 'generalized_force', 'gravity_torque', 'ground_reaction', 'h', 'h_ddot',
    'h_dot', 'jump_efficiency', 'kinetic_energy', 'l', 'load_params', 'mass_groups',
    'momentum_mass', 'names', 'net_static_torque', 'parse_assignment', 'potential_energy',
    'proportional_sweep', 'robot_mass', 'simulate_jump', 'slack_angle', 'standing_angle', 'standing_height',
    'stored_energy', 'stored_energy_numeric', 'stretch', 'sweep', 'theta_ddot', 'theta_of_h',
    'thrust', 'total_mass', 'trajectory',
]
