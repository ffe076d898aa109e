"""Finite-element simulator of the beak: FE beam, servo, contact, sensors.

See ``docs/simulator.md``. Main entry points::

    from beaksense.sim import simulate_grasp, simulate_free_motion, SimulationParams
"""

from beaksense.errors import SimulationError
from beaksense.sim.integrator import IntegratorParams
from beaksense.sim.scenarios import (
    GraspManoeuvre,
    SimulationResult,
    free_motion_set,
    simulate_free_motion,
    simulate_grasp,
)
from beaksense.sim.sensors import GaugeModel, SensorModel
from beaksense.sim.servo import ServoParams, Trajectory
from beaksense.sim.simulator import BeakModel, DampingParams, Obstacle, SimulationParams

__all__ = [
    "BeakModel",
    "DampingParams",
    "GaugeModel",
    "GraspManoeuvre",
    "IntegratorParams",
    "Obstacle",
    "SensorModel",
    "ServoParams",
    "SimulationError",
    "SimulationParams",
    "SimulationResult",
    "Trajectory",
    "free_motion_set",
    "simulate_free_motion",
    "simulate_grasp",
]
