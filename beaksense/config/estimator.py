"""The ``[estimator]`` section: :class:`EstimatorConfig`, every key of the real-time
estimators (the paper's and the beaksense method) with its default, unit, meaning and bounds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from beaksense.config.keyspec import (
    _FILTER,
    _FILTER_REASON,
    _FORCE_RANGE,
    _FORCE_REASON,
    _LENGTH,
    _RANGE,
    _SPAN,
    DerivedBound,
    _choice,
    _key,
)

#: Values of ``[estimator] method``.
ESTIMATOR_METHODS: tuple[str, ...] = ("beaksense", "paper")
#: Values of ``[estimator] impact_method`` (:mod:`beaksense.estimation.detection`).
IMPACT_METHODS: tuple[str, ...] = ("innovations", "fixed")


@dataclass(frozen=True)
class EstimatorConfig:
    """Real-time estimator settings (paper IV, V, and the tracking estimator)."""

    method: str = _choice(
        "beaksense",
        ESTIMATOR_METHODS,
        "Contact estimator: 'beaksense' (tracks through the transient, auto-zero, 1σ) or "
        "'paper' (eqs. 10–12 on low-passed moments after settle_s).",
    )
    sample_period_s: float = _key(
        0.005,
        "s",
        "Sampling period of the recording/stream.",
        maximum=1.0,
        reason=(
            "sampled slower than 1 Hz, a contact (settle_s, release_s: tenths of a second) falls "
            "between samples"
        ),
    )
    cutoff_rad_s: float = _key(
        15.0,
        "rad/s",
        "Cut-off ωc of the first-order low-pass filters.",
        maximum=DerivedBound(
            "π / sample_period_s", lambda cfg: math.pi / cfg.estimator.sample_period_s
        ),
        reason=(
            "above the Nyquist frequency π/T the low-pass passes everything the samples can hold:"
            " no filter"
        ),
    )
    impact_threshold_nm: float = _key(
        0.01,
        "N·m",
        "Impact threshold γ on |Γ1^p − Γ1|.",
        maximum=_RANGE,
        reason=(
            "a residue beyond the gauges' full scale is a saturated, invalid sample: the impact "
            "is never detected"
        ),
    )
    settle_s: float = _key(
        0.3,
        "s",
        "Δt1: time from the detected impact to the first estimate.",
        maximum=_SPAN,
        reason="no grasp lasts an hour: the first estimate would never come",
    )
    release_force_n: float = _key(
        0.03,
        "N",
        "Filtered force below which a contact is released.",
        maximum=_FORCE_RANGE,
        reason=_FORCE_REASON,
    )
    steady_rate_per_s: float = _key(
        2.0,
        "1/s",
        "An estimate is valid only while the filtered force changes by at most this "
        "fraction per second (steady state).",
        maximum=DerivedBound(
            "1 / sample_period_s", lambda cfg: 1.0 / cfg.estimator.sample_period_s
        ),
        reason="a change of more than 100 % per sample passes any force: no steady-state test",
    )
    grasp_zone_tolerance_m: float = _key(
        0.002,
        "m",
        "Estimates up to this far outside [x2, L] still count as inside the grasp zone.",
        strictly_positive=False,
        maximum=DerivedBound("length_m − x2_m", lambda cfg: cfg.length_m - cfg.gauges.x2_m),
        reason="wider than the grasp zone itself, any estimate counts as inside it",
    )
    attitude_filter_rad_s: float = _key(
        20.0,
        "rad/s",
        "First-order low-pass on θl (IMU) before the free-motion model; 0 turns it off.",
        strictly_positive=False,
        maximum=_FILTER,
        reason=_FILTER_REASON,
    )
    rearm_s: float = _key(
        0.2,
        "s",
        "Time after a release before the impact detector re-arms.",
        maximum=_SPAN,
        reason="no grasp lasts an hour: the detector would never re-arm within a session",
    )
    acceleration_filter_rad_s: float = _key(
        50.0,
        "rad/s",
        "Bandwidth ω_a of the filter that gives θ̈u to the free-motion model.",
        maximum=_FILTER,
        reason=_FILTER_REASON,
    )
    modal_damping_ratio: float = _key(
        0.01,
        "1",
        "Damping ratio of the first free mode in the free-motion model.",
        strictly_positive=False,
        maximum=1.0,
        reason=(
            "a first mode damped at or beyond critical has no ring to model (the rule below asks "
            "< 1)"
        ),
    )
    impact_method: str = _choice(
        "innovations",
        IMPACT_METHODS,
        "beaksense method: impact detector; 'innovations' is a CUSUM on both gauges' "
        "free-motion innovations over the contact cone (impact_drift_sigmas, "
        "impact_alarm_sigmas), 'fixed' the paper's |residue| > impact_threshold_nm.",
    )
    force_model: str = _choice(
        "blend",
        ("blend", "modal", "static"),
        "beaksense method: force from the gauge weights the first contact mode does not "
        "disturb ('modal'), eq. 11 ('static'), or 'blend': modal while the contact mode "
        "rings, the least-noise mix of the two as the ring dies out.",
    )
    statics: str = _choice(
        "elastica",
        ("auto", "linear", "elastica"),
        "beaksense method: statics behind the contact point and force: 'linear' (eqs. "
        "10–12, tip deflection ≤ 10 % of L), 'elastica' (exact large-deflection statics, "
        "the default: linear statics lose up to 1 mm and 1 % even at small deflection on "
        "a tilted beam) or 'auto' (linear inside its validity map, 1 mm and 1 %, elastica "
        "beyond); the 'paper' method is always linear.",
    )
    point_memory_s: float = _key(
        0.25,
        "s",
        "beaksense method: memory (time constant) of the contact-point fit over the samples "
        "since the impact.",
        maximum=_SPAN,
        reason="no grasp lasts an hour: the fit would never forget the impact's samples",
    )
    release_s: float = _key(
        0.1,
        "s",
        "beaksense method: the force must stay below release_force_n this long for a release "
        "(a shorter dip, a bounce or a flapping body's pitch, is one contact).",
        maximum=_SPAN,
        reason="no grasp lasts an hour: a contact would never be released",
    )
    light_contact_s: float = _key(
        1.0,
        "s",
        "beaksense method: a contact whose force has not reached release_force_n this long "
        "after the impact is closed as too light (earlier, the force may still be rising).",
        maximum=_SPAN,
        reason="no grasp lasts an hour: a light contact would never be closed",
    )
    max_point_std_m: float = _key(
        0.007,
        "m",
        "beaksense method: an estimate is valid only while 1σ of x_c is below this.",
        maximum=DerivedBound("10 length_m", lambda cfg: 10.0 * cfg.length_m),
        reason="a 1σ of ten beam lengths accepts any estimate: no validity test",
    )
    model_point_std_m: float = _key(
        0.00007,
        "m",
        "beaksense method: 1σ of the contact point that no averaging removes (the statics "
        "model and the beam's parameters), added in quadrature to the noise's in the "
        "reported uncertainty.",
        strictly_positive=False,
        maximum=_LENGTH,
        reason="a 1σ wider than the beam says nothing about the contact point",
    )
    model_force_std_fraction: float = _key(
        0.0013,
        "1",
        "beaksense method: the same for the force, as a fraction of it.",
        strictly_positive=False,
        maximum=1.0,
        reason="a 1σ above 100 % of the force says nothing about it",
    )
    gauge_noise_std_nm: float = _key(
        0.0,
        "N·m",
        "beaksense method: 1σ gauge noise for the uncertainty; 0 estimates it online.",
        strictly_positive=False,
        maximum=_RANGE,
        reason="noise beyond the gauges' full scale leaves no reading",
    )
    offset_memory_s: float = _key(
        2.0,
        "s",
        "beaksense method: longest memory of the online gauge-offset estimate in free motion; "
        "0 turns auto-zero off.",
        strictly_positive=False,
        maximum=_SPAN,
        reason="no session lasts an hour in free motion: the offsets would never be learned",
    )
    servo_compliance_rad_per_nm: float = _key(
        0.0,
        "rad/(N·m)",
        "beaksense method: hub rotation per unit base moment (servo compliance, 1/k_s), for "
        "the clamp attitude in the gravity terms and the servo's dynamics in the free-motion "
        "model; 0 for a rigid servo.",
        strictly_positive=False,
        maximum=DerivedBound("2π / range_nm", lambda cfg: 2.0 * math.pi / cfg.gauges.range_nm),
        reason=(
            "more compliant, the gauges' full-scale moment would turn the hub more than a full turn"
        ),
    )
    servo_damping_nms_per_rad: float = _key(
        0.01,
        "N·m·s/rad",
        "beaksense method, compliant servo: the damping c_s between the command and the hub "
        "(the prototype's servo: 0.01).",
        strictly_positive=False,
        maximum=DerivedBound("range_nm · 1 s/rad", lambda cfg: cfg.gauges.range_nm * 1.0),
        reason=(
            "more, the drag at 1 rad/s alone would exceed the gauges' full-scale moment: the beak"
            " could not move"
        ),
    )
    hub_inertia_kg_m2: float = _key(
        2e-6,
        "kg·m^2",
        "beaksense method, compliant servo: moment of inertia of the hub and clamp about the "
        "joint (the prototype's: 2e-6).",
        strictly_positive=False,
        maximum=DerivedBound(
            "1000 × mass · length_m²", lambda cfg: 1000.0 * cfg.beam.mass * cfg.length_m**2
        ),
        reason=(
            "a hub a thousand times the beam's own inertia about the joint (m L²) is no beak's hub"
        ),
    )
    body_pivot_m: float = _key(
        0.0,
        "m",
        "beaksense method: the body (lower mandible) pitches about an axis this far behind "
        "the beak's joint (a flapping robot's centre of mass): the hub's translation in the "
        "free-motion model; 0 for an axis through the joint.",
        strictly_positive=False,
        maximum=DerivedBound("100 × length_m", lambda cfg: 100.0 * cfg.length_m),
        reason=(
            "a body pitching about an axis 100 beam lengths behind the beak is no flapping robot"
        ),
    )
    body_load: str = _choice(
        "rigid",
        ("rigid", "off"),
        "beaksense method: the d'Alembert load of a pitching body on the held beam, "
        "removed from the tracker's moments: 'rigid' (the rigid beam's A(x) θ̈l + B(x) p θ̈l, "
        "θ̈l from the body-motion observer, at the share the held samples show: 1 for an "
        "object that moves with the body, 0 for one fixed in the world) or 'off'.",
    )
    body_motion_memory_s: float = _key(
        0.1,
        "s",
        "beaksense method: time constant of the body-motion observer's attitude and "
        "flapping phasors (its resonator's bandwidth is about 2 / this).",
        maximum=_SPAN,
        reason="no flight lasts an hour at one flapping amplitude",
    )
    body_min_frequency_hz: float = _key(
        1.0,
        "Hz",
        "beaksense method: lowest flapping frequency the body-motion observer tracks (its "
        "DC block's corner).",
        maximum=DerivedBound(
            "body_max_frequency_hz", lambda cfg: cfg.estimator.body_max_frequency_hz
        ),
        reason="the band would be empty",
    )
    body_max_frequency_hz: float = _key(
        20.0,
        "Hz",
        "beaksense method: highest flapping frequency the body-motion observer tracks (its "
        "low-pass's corner).",
        maximum=DerivedBound(
            "1 / (2 sample_period_s)", lambda cfg: 0.5 / cfg.estimator.sample_period_s
        ),
        reason="above the Nyquist frequency no sample sees the flapping",
    )
    observer_filter_rad_s: float = _key(
        1000.0,
        "rad/s",
        "beaksense method: bandwidth of the filters that give the free-motion observer the "
        "derivatives of its input angles (a rigid servo's θ̈u, a compliant servo's command "
        "rate, a pitching body's θ̈l); the observer weighs their noise itself.",
        maximum=_FILTER,
        reason=_FILTER_REASON,
    )
    imu_noise_std_rad: float = _key(
        math.radians(0.05),
        "rad",
        "beaksense method: 1σ white noise of θl (the IMU) per sample, with the encoder's "
        "quantisation the input noise of the free-motion observer.",
        strictly_positive=False,
        maximum=math.pi,
        reason="a 1σ of half a turn gives no attitude",
    )
    impact_drift_sigmas: float = _key(
        1.0,
        "1",
        "beaksense method: drift κ of the impact detector's CUSUM, in σ of its whitened "
        "statistic (evidence below it per sample is forgotten).",
        maximum=DerivedBound("impact_alarm_sigmas", lambda cfg: cfg.estimator.impact_alarm_sigmas),
        reason=(
            "a drift above the alarm level forgets more per sample than an alarm needs: only a "
            "single huge sample could trip it"
        ),
    )
    impact_alarm_sigmas: float = _key(
        10.0,
        "1",
        "beaksense method: alarm level h of the impact detector's CUSUM, in σ of its "
        "whitened statistic (larger: fewer false alarms, later detection).",
        maximum=1e6,
        reason=(
            "beyond 10⁶ σ of the innovation noise only a reading far past the gauges' range could"
            " trip the alarm"
        ),
    )
    detection_memory_s: float = _key(
        2.0,
        "s",
        "beaksense method: memory of the impact detector's learned innovation covariance in "
        "free motion.",
        maximum=_SPAN,
        reason="no session lasts an hour in free motion: the covariance would never be learned",
    )
