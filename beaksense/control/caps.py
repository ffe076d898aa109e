"""What caps a grasp's setpoint: the largest force the controller regulates at a contact
point, and which limit sets it (:func:`setpoint_cap_at`, :data:`CAP_REASONS`).

:meth:`beaksense.control.grasp.GraspController.setpoint_cap` asks it at every regulated
sample, with the motor angle of the grasp's impact and the object's compliance the gain
schedule uses (docs/control.md "Safety layer").
"""

from __future__ import annotations

from beaksense.control.schedule import deflection_limited_force_n, motor_limited_force_n
from beaksense.control.settings import ControlSettings

#: Largest setpoint, as a fraction of ``force_limit_n``.
SETPOINT_FRACTION = 0.8
#: Largest setpoint, as a fraction of the deflection-limited force at x̂_c.
DEFLECTION_SETPOINT_FRACTION = 0.9
#: Largest base moment F x̂_c of a setpoint, as a fraction of the gauges' range (a
#: saturated gauge reads a wrong force that the estimate cannot tell from a right one).
MOMENT_RANGE_FRACTION = 0.9
#: Largest setpoint, as a fraction of the force the motor's travel from the impact to
#: ``min_angle_rad`` can reach (G(x̂_c) times that travel, the servo's compliance in G).
MOTOR_RANGE_FRACTION = 0.95
#: What caps a setpoint (``GraspController.cap_reason``): 80 % of ``force_limit_n``, the
#: estimator's validity (tip deflection), the gauges' full scale, the motor's travel.
CAP_FORCE_LIMIT = "force_limit"
CAP_VALIDITY = "validity"
CAP_FULL_SCALE = "full_scale"
CAP_MOTOR_TRAVEL = "motor_travel"
CAP_REASONS: tuple[str, ...] = (CAP_FORCE_LIMIT, CAP_VALIDITY, CAP_FULL_SCALE, CAP_MOTOR_TRAVEL)


def setpoint_cap_at(
    settings: ControlSettings,
    contact_point_m: float,
    start_command_rad: float,
    object_compliance_m_per_n: float,
) -> tuple[float, str]:
    """The largest setpoint [N] at ``contact_point_m`` and what sets it
    (:data:`CAP_REASONS`): ≤ 80 % of the force limit, ≤ 90 % of the force whose linear
    tip deflection reaches the estimator's validity limit (``deflection_limit_fraction``
    of L), F x_c ≤ 90 % of the gauges' range, and ≤ 95 % of what the motor's travel from
    ``start_command_rad`` [rad] (nan: no travel cap) to ``min_angle_rad`` can push, with
    the object's compliance ``object_compliance_m_per_n`` [m/N] in series."""
    s = settings
    cap, why = SETPOINT_FRACTION * s.force_limit_n, CAP_FORCE_LIMIT
    f_defl = DEFLECTION_SETPOINT_FRACTION * deflection_limited_force_n(
        contact_point_m, s.length_m, s.flexural_rigidity_nm2, s.deflection_limit_fraction
    )
    f_range = MOMENT_RANGE_FRACTION * s.moment_range_nm / contact_point_m
    if f_defl < cap:
        cap, why = f_defl, CAP_VALIDITY
    if f_range < cap:
        cap, why = f_range, CAP_FULL_SCALE
    start = start_command_rad
    if start == start:  # the servo cannot turn past min_angle_rad
        x = contact_point_m
        f_motor = MOTOR_RANGE_FRACTION * motor_limited_force_n(
            x,
            start - s.min_angle_rad,
            s.flexural_rigidity_nm2,
            s.compliance_rad_per_nm + object_compliance_m_per_n / (x * x),
        )
        if f_motor < cap:
            cap, why = f_motor, CAP_MOTOR_TRAVEL
    return cap, why
