"""Grasp force control on the estimated contact force (docs/control.md).

Per-sample, dependency-free Python, like the streaming pipeline that feeds it::

    from beaksense.control import GraspController, ControlSettings
    ctrl = GraspController(ControlSettings.from_config(cfg), command_rad=theta_open)
    ctrl.start()
    for each sample: pipeline.update(...); command = ctrl.step_pipeline(pipeline, theta_m)
"""

from beaksense.control.grasp import ControlMode, ControlSettings, GraspController
from beaksense.control.schedule import deflection_limited_force_n, plant_gain_n_per_rad

__all__ = [
    "ControlMode",
    "ControlSettings",
    "GraspController",
    "deflection_limited_force_n",
    "plant_gain_n_per_rad",
]
