"""Grasp force control on the estimated contact force (docs/control.md).

Per-sample, dependency-free Python, like the streaming pipeline that feeds it::

    from beaksense.control import GraspController, ControlSettings
    ctrl = GraspController(ControlSettings.from_config(cfg), command_rad=theta_open)
    ctrl.start()
    for each sample: pipeline.update(...); command = ctrl.step_pipeline(pipeline, theta_m)

For control design, :func:`plant_model` is the linearised beak + servo + object + sampling
delay as a python-control ``StateSpace`` (extra ``[control]``), :func:`loop_margins` the
scheduled loop's margins (:mod:`beaksense.control.plant`).
"""

from beaksense.control.grasp import ControlMode, ControlSettings, GraspController
from beaksense.control.plant import loop_margins, plant_model
from beaksense.control.safety import force_bound_n
from beaksense.control.schedule import deflection_limited_force_n, plant_gain_n_per_rad

__all__ = [
    "ControlMode",
    "ControlSettings",
    "GraspController",
    "deflection_limited_force_n",
    "force_bound_n",
    "loop_margins",
    "plant_gain_n_per_rad",
    "plant_model",
]
