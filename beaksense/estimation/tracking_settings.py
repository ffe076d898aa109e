"""The tracking estimator's settings: :class:`TrackerSettings` from a configuration.

The constants of :class:`~beaksense.estimation.tracking.ContactTracker` (plain floats, SI
units) and what they are built from: the fit's memory factor (:func:`memory_factor`) and the
held beam's d'Alembert arms of a pitching body (:func:`body_load_arms`). The method itself
is derived in :mod:`beaksense.estimation.tracking`.
"""

from __future__ import annotations

from dataclasses import dataclass

from beaksense.config import SensorConfig
from beaksense.config.estimator import EstimatorConfig
from beaksense.estimation.large_deflection import LargeDeflectionTable
from beaksense.estimation.large_deflection_build import large_deflection_table
from beaksense.estimation.memory import memory_factor
from beaksense.model.free_motion import FreeMotionModel
from beaksense.model.modes import modal_force_weights


@dataclass(frozen=True)
class TrackerSettings:
    """Constants of the tracking estimator (plain floats, SI units).

    Attributes
    ----------
    length_m, x2_m : float
        L and the second gauge position [m].
    gravity_per_length_n_m : float
        ρ g [N/m].
    flexural_rigidity_nm2 : float
        EI [N·m²], for the deflection check.
    servo_compliance_rad_per_nm : float
        Hub rotation per unit base moment [rad/(N·m)].
    memory_factor : float
        exp(−T / ``point_memory_s``): the weight of a sample one period older.
    zone_tolerance_m : float
        Allowance on both ends of the grasp zone [m].
    max_point_std_m : float
        Largest 1σ of x_c for a valid estimate [m].
    force_weights : tuple of three tuples, optional
        (x_c [m], p [1/m], q [1/m]) on a uniform grid over the grasp zone, the modal force
        weights; ``None`` for eq. 11.
    force_blend : bool
        Blend the modal force towards the least-noise mix with eq. 11 as the contact mode's
        ring dies out (``force_model = "blend"``; :mod:`beaksense.estimation.tracking`).
    sample_period_s : float
        T [s], for the memory of the ring's power.
    model_point_std_m, model_force_std_fraction : float
        The model's own 1σ, in quadrature with the noise's: of the contact point [m] and,
        relative, of the force (``[estimator]`` keys of the same names).
    body_arm1_kg_m2, body_arm2_kg_m2 : float
        The held beam's d'Alembert moment at each gauge per unit body acceleration θ̈l,
        A(x_i) + p B(x_i) [kg·m²] (``[estimator] body_load = "rigid"``; 0 for ``"off"``).
    statics : str
        ``"linear"``, ``"elastica"`` or ``"auto"`` (``[estimator] statics``).
    large_deflection : LargeDeflectionTable, optional
        The inverse of the exact statics and the validity map; ``None`` keeps eqs. 10–12
        with the 10 %-of-L check.
    """

    length_m: float
    x2_m: float
    gravity_per_length_n_m: float
    flexural_rigidity_nm2: float
    servo_compliance_rad_per_nm: float
    memory_factor: float
    zone_tolerance_m: float
    max_point_std_m: float
    force_weights: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]] | None = None
    statics: str = "linear"
    large_deflection: LargeDeflectionTable | None = None
    force_blend: bool = False
    sample_period_s: float = EstimatorConfig().sample_period_s
    model_point_std_m: float = 0.0
    model_force_std_fraction: float = 0.0
    body_arm1_kg_m2: float = 0.0
    body_arm2_kg_m2: float = 0.0

    @classmethod
    def from_config(cls, cfg: SensorConfig, with_statics: bool = False) -> TrackerSettings:
        """The settings of ``cfg`` (``[estimator]`` keys of the beaksense method).

        With ``with_statics`` (as the pipeline builds it) the tracker follows
        ``[estimator] statics`` with the large-deflection table; without, it is the bare
        kernel: eqs. 10–12 and the 10 %-of-L check.
        """
        est = cfg.estimator
        arm1, arm2 = body_load_arms(cfg) if est.body_load == "rigid" else (0.0, 0.0)
        return cls(
            length_m=cfg.length_m,
            x2_m=cfg.gauges.x2_m,
            gravity_per_length_n_m=cfg.linear_density_kg_m * cfg.environment.gravity_m_s2,
            flexural_rigidity_nm2=cfg.flexural_rigidity_nm2,
            servo_compliance_rad_per_nm=est.servo_compliance_rad_per_nm,
            memory_factor=memory_factor(est.sample_period_s, est.point_memory_s),
            zone_tolerance_m=est.grasp_zone_tolerance_m,
            max_point_std_m=est.max_point_std_m,
            force_weights=(
                modal_force_weights(cfg) if est.force_model in ("modal", "blend") else None
            ),
            force_blend=est.force_model == "blend",
            sample_period_s=est.sample_period_s,
            statics=est.statics,
            large_deflection=(
                large_deflection_table(cfg) if with_statics and est.statics != "linear" else None
            ),
            model_point_std_m=est.model_point_std_m,
            model_force_std_fraction=est.model_force_std_fraction,
            body_arm1_kg_m2=arm1,
            body_arm2_kg_m2=arm2,
        )


def body_load_arms(cfg: SensorConfig) -> tuple[float, float]:
    """The held beam's d'Alembert moments at the two gauges per unit body acceleration θ̈l
    [kg·m²]: A(x_i) + p B(x_i), the rigid beam turning with the hub (A(x), B(x) of
    :class:`~beaksense.model.free_motion.FreeMotionModel`; p = ``body_pivot_m``, the hub's
    transverse acceleration p θ̈l)."""

    p = cfg.estimator.body_pivot_m
    arms = []
    for x in (0.0, cfg.gauges.x2_m):  # (the tracker's M1 is at the clamp)
        m = FreeMotionModel.from_config(cfg, x)
        arms.append(m.rigid_inertia_kg_m2 + p * m.gravity_arm_kg)
    return arms[0], arms[1]
