"""Simulation: plant, unmodeled dynamics, sampled-data scheduler, integrators, results."""

from .certified import VoidCause, certified_ticks, void_causes
from .integrators import rk4, solve_ivp_interval
from .io import SimulatedIO
from .mujoco_io import ControlCallback, MujocoIO, run_mujoco
from .mujoco_plant import MujocoPlant
from .nth_order import InputMode, NthOrderPlant
from .pickup import PayloadChange
from .plant import Plant, StructuralMode
from .protocol import Integration, ODEPlant, SimulatedPlant
from .results import Metrics, SimulationResult, metrics
from .simulator import simulate
from .undeclared import Undeclared, resolving_integration, resolving_timestep, undeclared, undeclared_in_file
from ..timing import is_due, n_ticks, tick_ratios, tick_times, whole_ratio

__all__ = [
    "ControlCallback",
    "InputMode",
    "VoidCause",
    "certified_ticks",
    "void_causes",
    "Integration",
    "ODEPlant",
    "PayloadChange",
    "SimulatedIO",
    "SimulatedPlant",
    "Metrics",
    "MujocoIO",
    "MujocoPlant",
    "NthOrderPlant",
    "Plant",
    "SimulationResult",
    "Undeclared",
    "StructuralMode",
    "is_due",
    "metrics",
    "n_ticks",
    "rk4",
    "run_mujoco",
    "simulate",
    "solve_ivp_interval",
    "tick_ratios",
    "tick_times",
    "resolving_integration",
    "resolving_timestep",
    "undeclared",
    "undeclared_in_file",
    "whole_ratio",
]
