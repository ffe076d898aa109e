"""Monte Carlo of the estimator: the check of :mod:`beaksense.design.accuracy`.

Two levels, both independent of the propagation formulas (they share only the noise
model):

* **The closed forms alone** (:func:`monte_carlo_errors`). For a held contact (a, F) the
  true moments are the static ones of paper eq. 8
  (:func:`beaksense.model.statics.gauge_moments`). Each seed draws a record of readings
  through the simulator's own gauge and IMU models (:class:`beaksense.sim.sensors.SensorModel`:
  white noise, then ADC quantisation), runs it through the estimator's own code — the
  low-pass filters and :class:`~beaksense.estimation.contact.ContactEstimator`
  (``paper``), or :class:`~beaksense.estimation.tracking.ContactTracker` (``beaksense``)
  — and keeps the estimate at the last sample.
* **The whole estimator on FE grasps** (:func:`grasp_monte_carlo`, :func:`check_design`).
  The FE simulator runs the paper's grasp once per contact (free motion, impact, push,
  hold) and the configured pipeline (:func:`beaksense.estimation.pipeline.run_batch`:
  impact detection, auto-zero, tracker) reads it with many noise draws; the settled
  estimates' spread is compared with ``beaksense design``'s prediction, and the events
  before the first contact (false impacts) and after the grasp's first are counted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from beaksense.config import SensorConfig
from beaksense.design.accuracy import (
    NoiseLevels,
    PushForce,
    design_errors,
    predicted_bias,
    reported_errors,
)
from beaksense.errors import UsageError
from beaksense.estimation.contact import ContactEstimator
from beaksense.estimation.lowpass import lowpass_batch
from beaksense.estimation.pipeline import run_batch
from beaksense.estimation.tracking import ContactTracker, GaugeZero, TrackerSettings
from beaksense.model.statics import gauge_moments
from beaksense.recording import Recording
from beaksense.sim.scenarios import GraspManoeuvre, SimulationResult, simulate_grasp
from beaksense.sim.sensors import SensorModel
from beaksense.sim.servo import ServoParams
from beaksense.sim.simulator import RawSimulation, SimulationParams

#: Time constants of the averaging the records last, so the estimate reaches steady state.
SETTLE_TIME_CONSTANTS = 8.0


@dataclass(frozen=True)
class MonteCarloResult:
    """Spread of the estimates over the seeds at one contact.

    Attributes
    ----------
    point_m, force_n : float
        True contact point [m] and force [N].
    point_std_m, force_std_n : float
        Sample standard deviations of the estimates over the seeds.
    point_bias_m, force_bias_n : float
        Mean estimate minus the truth.
    seeds : int
    """

    point_m: float
    force_n: float
    point_std_m: float
    force_std_n: float
    point_bias_m: float
    force_bias_n: float
    seeds: int


def _readings(
    cfg: SensorConfig, sensors: SensorModel, a: float, F: float, n: int, seed: int, att: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    g1, g2 = gauge_moments(cfg, a, F, att)
    model = replace(sensors, seed=seed)
    ones = np.ones(n)
    r1, r2, _, theta_l = model.read(cfg, g1 * ones, g2 * ones, 0.0 * ones, att * ones)
    return r1, r2, theta_l


def monte_carlo_errors(
    cfg: SensorConfig,
    sensors: SensorModel,
    point_m: float,
    force_n: float,
    *,
    seeds: int = 400,
    first_seed: int = 0,
    method: str | None = None,
    attitude_rad: float = 0.0,
    free_motion_s: float | None = None,
) -> MonteCarloResult:
    """Spread of the settled estimate over ``seeds`` noise draws at one held contact.

    Parameters
    ----------
    cfg : SensorConfig
    sensors : SensorModel
        The noise model (its own seed is replaced by ``first_seed + i``).
    point_m, force_n : float
        The true contact (a in (x2, L], F > 0).
    seeds, first_seed : int
        Number of draws and the first seed.
    method : str, optional
        ``"paper"`` or ``"beaksense"``; default ``cfg.estimator.method``.
    attitude_rad : float
        θu of the held grasp [rad].
    free_motion_s : float, optional
        ``beaksense`` with auto-zero: a rest of this long before the contact feeds the
        estimator's own :class:`~beaksense.estimation.tracking.GaugeZero`, whose offsets
        are removed from the contact's readings (None: offsets known, none removed).
    """

    method = method or cfg.estimator.method
    est = cfg.estimator
    T = est.sample_period_s
    if method == "paper":
        tau = 1.0 / est.cutoff_rad_s
    elif method == "beaksense":
        tau = est.point_memory_s
    else:
        raise UsageError(f"unknown estimator method {method!r}")
    n = math.ceil(SETTLE_TIME_CONSTANTS * tau / T) + 1
    xs = np.empty(seeds)
    fs = np.empty(seeds)
    if method == "paper":
        estimator = ContactEstimator.from_config(cfg)
        wc = est.cutoff_rad_s
        for i in range(seeds):
            r1, r2, th = _readings(cfg, sensors, point_m, force_n, n, first_seed + i, attitude_rad)
            f1 = lowpass_batch(r1, wc, T)[-1:]
            f2 = lowpass_batch(r2, wc, T)[-1:]
            ft = lowpass_batch(th, wc, T)[-1:]
            x_m, f_n, _ = estimator.evaluate_arrays(f1, f2, ft)
            xs[i], fs[i] = x_m[0], f_n[0]
    else:
        settings = TrackerSettings.from_config(cfg)
        sigma = math.hypot(sensors.gauge1.noise_std_nm, sensors.gauge2.noise_std_nm) / math.sqrt(2)

        auto_zero = free_motion_s is not None and est.offset_memory_s > 0
        n_free = round(free_motion_s / T) if free_motion_s is not None and auto_zero else 0
        rest = gauge_moments(cfg, cfg.length_m, 0.0, attitude_rad)  # no contact force
        for i in range(seeds):
            r1, r2, th = _readings(cfg, sensors, point_m, force_n, n, first_seed + i, attitude_rad)
            if auto_zero:
                ones = np.ones(n_free)
                model = replace(sensors, seed=first_seed + seeds + i)
                f1, f2, _, _ = model.read(cfg, rest[0] * ones, rest[1] * ones, 0 * ones, ones)
                zero = GaugeZero(T, est.offset_memory_s, est.gauge_noise_std_nm)
                for g1, g2 in zip(f1.tolist(), f2.tolist(), strict=True):
                    zero.step(g1 - rest[0], g2 - rest[1], g1, g2)
                r1 = r1 - zero.offset1_nm
                r2 = r2 - zero.offset2_nm
            tracker = ContactTracker(settings)
            x = math.nan
            for g1, g2, t in zip(r1.tolist(), r2.tolist(), th.tolist(), strict=True):
                x = tracker.step(g1, g2, t, sigma)[0]
            xs[i], fs[i] = x, tracker.mean_force_n
    return MonteCarloResult(
        point_m,
        force_n,
        float(np.std(xs, ddof=1)),
        float(np.std(fs, ddof=1)),
        float(np.mean(xs) - point_m),
        float(np.mean(fs) - force_n),
        seeds,
    )


#: Residual gauge offsets drawn per grasp [N·m] (what a zeroing at start-up leaves; the
#: auto-zero learns them in free motion).
RESIDUAL_OFFSET_NM = 1e-4
#: An event detected more than this before the first contact is a false impact [s].
FALSE_IMPACT_MARGIN_S = 0.02


def estimator_config_for_servo(cfg: SensorConfig, servo: ServoParams | None) -> SensorConfig:
    """``cfg`` with the estimator configured for the simulated servo, as a user of that
    sensor would: a compliant servo's 1/k_s, c_s and hub inertia
    (``servo_compliance_rad_per_nm``, ``servo_damping_nms_per_rad``,
    ``hub_inertia_kg_m2``); a rigid servo (``servo.rigid`` or None) is compliance 0."""
    if servo is None or servo.rigid:
        return cfg.with_values(estimator__servo_compliance_rad_per_nm=0.0)
    return cfg.with_values(
        estimator__servo_compliance_rad_per_nm=1.0 / servo.stiffness_nm_rad,
        estimator__servo_damping_nms_per_rad=servo.damping_nms_rad,
        estimator__hub_inertia_kg_m2=servo.hub_inertia_kg_m2,
    )


def grasp_manoeuvre(free_motion_s: float) -> GraspManoeuvre:
    """The paper's grasp (:class:`~beaksense.sim.scenarios.GraspManoeuvre` defaults) with
    the rest before the move lengthened so that the first contact comes after
    ``free_motion_s`` of free motion (the auto-zero's learning time that
    ``beaksense design --free-motion-s`` assumes).

    Raises
    ------
    UsageError
        ``free_motion_s`` shorter than the move to the object itself.
    """
    man = GraspManoeuvre()
    ramp = min(man.ramp_rad, man.open_angle_rad - man.contact_angle_rad)
    # speed-up over the ramp (a cubic smoothstep of the rate: 2 ramp / rate), then cruise
    move_s = 2.0 * ramp / man.closing_rate_rad_s
    move_s += (man.open_angle_rad - man.contact_angle_rad - ramp) / man.closing_rate_rad_s
    if not free_motion_s > move_s:
        raise UsageError(
            f"free motion {free_motion_s:g} s is shorter than the move to the object "
            f"({move_s:.3g} s)"
        )
    return replace(man, pre_hold_s=free_motion_s - move_s)


@dataclass(frozen=True)
class GraspMonteCarloResult:
    """The estimator's events over noisy readings of one simulated grasp.

    Attributes
    ----------
    point_m, force_n : float
        The true contact point [m] and held force at the end [N].
    first_contact_s : float
        The simulated first contact [s].
    grasps : int
        Noise draws (each a full record: free motion, impact, push, hold).
    estimates : int
        Grasps whose contact event ended with a valid settled estimate.
    point_std_m, force_std_n : float
        Sample standard deviations of the settled estimates over those grasps.
    point_bias_m, force_bias_n : float
        Mean settled estimate minus the truth.
    reported_point_std_m, reported_force_std_n : float
        The mean of the 1σ the estimator reported with its settled estimates (the noise's
        and the model's own, ``model_point_std_m``, ``model_force_std_fraction``).
    false_impacts : tuple of (int, float)
        (seed, time [s]) of every event detected before the first contact (less
        :data:`FALSE_IMPACT_MARGIN_S`).
    extra_events : tuple of (int, float)
        (seed, time [s]) of every event after the grasp's first one (a release and a new
        impact while the object is held).
    points_m, forces_n : ndarray
        The settled estimates, per valid grasp.
    """

    point_m: float
    force_n: float
    first_contact_s: float
    grasps: int
    estimates: int
    point_std_m: float
    force_std_n: float
    point_bias_m: float
    force_bias_n: float
    reported_point_std_m: float
    reported_force_std_n: float
    false_impacts: tuple[tuple[int, float], ...]
    extra_events: tuple[tuple[int, float], ...]
    points_m: np.ndarray
    forces_n: np.ndarray


def grasp_readings(
    cfg: SensorConfig,
    sensors: SensorModel,
    raw: RawSimulation,
    seed: int,
    residual_offset_std_nm: float = RESIDUAL_OFFSET_NM,
) -> Recording:
    """One noisy reading of a simulated run: ``sensors`` seeded with ``seed``, the gauges
    saturating at ``[gauges] range_nm``, plus residual offsets of 1σ
    ``residual_offset_std_nm`` drawn from the seed."""
    rng = np.random.default_rng(10_000 + seed)
    b1, b2 = (float(v) for v in rng.normal(0.0, residual_offset_std_nm, 2))
    full = cfg.gauges.range_nm
    model = replace(
        sensors,
        seed=seed,
        gauge1=replace(sensors.gauge1, offset_nm=sensors.gauge1.offset_nm + b1, full_scale_nm=full),
        gauge2=replace(sensors.gauge2, offset_nm=sensors.gauge2.offset_nm + b2, full_scale_nm=full),
    )
    theta_l = np.full(raw.t_s.size, raw.theta_l_rad)
    g1, g2, tm, tl = model.read(cfg, raw.gamma1_nm, raw.gamma2_nm, raw.theta_motor_rad, theta_l)
    return Recording.from_arrays(raw.t_s, g1, g2, tm, tl, source="<grasp Monte Carlo>")


def grasp_monte_carlo(
    cfg: SensorConfig,
    sensors: SensorModel,
    point_m: float,
    push_rad: float,
    *,
    grasps: int = 100,
    first_seed: int = 0,
    servo: ServoParams | None = None,
    free_motion_s: float = 1.0,
    residual_offset_std_nm: float = RESIDUAL_OFFSET_NM,
    beam: str = "linear",
    simulation: SimulationResult | None = None,
    configure_servo: bool = True,
) -> GraspMonteCarloResult:
    """The configured estimator (:func:`beaksense.estimation.pipeline.run_batch`) on
    ``grasps`` noisy readings of one FE grasp.

    The FE simulator (:func:`beaksense.sim.scenarios.simulate_grasp`, compiled kernel
    when numba is installed) runs the paper's manoeuvre once — free motion for
    ``free_motion_s``, the impact at ``point_m`` at 1 rad/s, the push of ``push_rad``, a
    2 s hold — and each grasp reads it through ``sensors`` with its own seed and
    residual offsets (:func:`grasp_readings`): the estimator's response to the noise, its
    impact detection and auto-zero included. The settled estimate of the grasp's event
    (the first from the first contact on) is compared with the truth at the end.

    Parameters
    ----------
    cfg : SensorConfig
        The sensor; its estimator is configured for ``servo``
        (:func:`estimator_config_for_servo`) before it runs.
    sensors : SensorModel
        Noise model (its seed and full scale are replaced per grasp).
    point_m, push_rad : float
        Contact point x_c [m] and the motor's push past first contact [rad].
    grasps, first_seed : int
        Noise draws, seeded ``first_seed`` … ``first_seed + grasps − 1``.
    servo : ServoParams, optional
        The simulated servo (default :class:`~beaksense.sim.servo.ServoParams`: compliant).
    free_motion_s : float
        Free motion before the first contact [s] (:func:`grasp_manoeuvre`).
    residual_offset_std_nm : float
        1σ of the residual gauge offsets per grasp [N·m].
    beam : str
        The simulator's beam, ``"linear"`` or ``"nonlinear"`` (geometrically exact).
    simulation : SimulationResult, optional
        A run to read instead of simulating one (same ``cfg``, servo and point).
    configure_servo : bool
        Configure the estimator for ``servo`` (default); False runs ``cfg``'s estimator as
        it is (a servo it does not know of).
    """

    servo = ServoParams() if servo is None else servo
    if configure_servo:
        cfg = estimator_config_for_servo(cfg, servo)
    if simulation is None:
        params = SimulationParams(servo=servo)
        simulation = simulate_grasp(
            cfg,
            point_m,
            push_rad,
            params=params,
            manoeuvre=grasp_manoeuvre(free_motion_s),
            beam=beam,
        )
    t_contact = simulation.first_contact_time_s
    assert t_contact is not None  # simulate_grasp raises without a contact
    xs: list[float | None] = []
    fs: list[float | None] = []
    sx: list[float] = []
    sf: list[float] = []
    false: list[tuple[int, float]] = []
    extra: list[tuple[int, float]] = []
    for seed in range(first_seed, first_seed + grasps):
        rec = grasp_readings(cfg, sensors, simulation.raw, seed, residual_offset_std_nm)
        events = run_batch(cfg, rec).events
        early = [e for e in events if e.impact_time_s < t_contact - FALSE_IMPACT_MARGIN_S]
        grasp = [e for e in events if e.impact_time_s >= t_contact - FALSE_IMPACT_MARGIN_S]
        false.extend((seed, e.impact_time_s) for e in early)
        extra.extend((seed, e.impact_time_s) for e in grasp[1:])
        if grasp and grasp[0].valid:
            e = grasp[0]
            xs.append(e.contact_point_m)
            fs.append(e.force_n)
            # the paper method reports no uncertainty: NaN, as in its per-sample outputs
            sx.append(math.nan if e.contact_point_std_m is None else e.contact_point_std_m)
            sf.append(math.nan if e.force_std_n is None else e.force_std_n)
    x, f = np.array(xs, dtype=float), np.array(fs, dtype=float)
    truth_point = point_m
    if beam != "linear":  # the contact slides: its arc length at the end is the truth
        truth_point = float(simulation.contact_arc_length_m[-1])
    force = simulation.final_force_n
    n = x.size
    return GraspMonteCarloResult(
        point_m=truth_point,
        force_n=force,
        first_contact_s=t_contact,
        grasps=grasps,
        estimates=n,
        point_std_m=float(np.std(x, ddof=1)) if n > 1 else math.nan,
        force_std_n=float(np.std(f, ddof=1)) if n > 1 else math.nan,
        point_bias_m=float(np.mean(x) - truth_point) if n else math.nan,
        force_bias_n=float(np.mean(f) - force) if n else math.nan,
        reported_point_std_m=float(np.mean(sx)) if n else math.nan,
        reported_force_std_n=float(np.mean(sf)) if n else math.nan,
        false_impacts=tuple(false),
        extra_events=tuple(extra),
        points_m=x,
        forces_n=f,
    )


def std_relative_error(samples: np.ndarray) -> float:
    """The relative standard error of a sample standard deviation, from the sample's own
    kurtosis κ: √((κ − 1)/(4 n)) (1/√(2n) for Gaussian samples)."""
    x = np.asarray(samples, dtype=float)
    n = x.size
    if n < 4:
        return math.inf
    d = x - x.mean()
    m2 = float(np.mean(d * d))
    kurt = float(np.mean(d**4)) / (m2 * m2) if m2 > 0.0 else 3.0
    return math.sqrt(max(kurt - 1.0, 0.0) / (4.0 * n))


@dataclass(frozen=True)
class DesignCheck:
    """``beaksense design``'s prediction at one contact beside the grasp Monte Carlo.

    Attributes
    ----------
    point_m, force_n : float
        The contact point [m] and the push model's force there [N].
    point_std_m, force_std_n : float
        Predicted 1σ of the settled estimate (noise only,
        :func:`~beaksense.design.accuracy.design_errors`).
    reported_point_std_m, reported_force_std_n : float
        The same with the model's own 1σ, as the estimator reports it.
    point_bias_m, force_bias_n : float
        Predicted systematic error of the statics
        (:func:`~beaksense.design.accuracy.predicted_bias`).
    mc : GraspMonteCarloResult
    """

    point_m: float
    force_n: float
    point_std_m: float
    force_std_n: float
    reported_point_std_m: float
    reported_force_std_n: float
    point_bias_m: float
    force_bias_n: float
    mc: GraspMonteCarloResult

    @property
    def point_ratio(self) -> float:
        """Monte Carlo σ of x_c over the predicted one."""
        return self.mc.point_std_m / self.point_std_m

    @property
    def force_ratio(self) -> float:
        """Monte Carlo σ of F over the predicted one."""
        return self.mc.force_std_n / self.force_std_n

    @property
    def point_ratio_error(self) -> float:
        """The Monte Carlo's relative sampling error of its σ of x_c (1σ)."""
        return std_relative_error(self.mc.points_m)

    @property
    def force_ratio_error(self) -> float:
        """The Monte Carlo's relative sampling error of its σ of F (1σ)."""
        return std_relative_error(self.mc.forces_n)

    @property
    def predicted_total_m(self) -> float:
        """√(bias² + σ²) of x_c predicted [m]."""
        return math.hypot(self.point_bias_m, self.point_std_m)

    @property
    def total_m(self) -> float:
        """The Monte Carlo's RMS error of x_c, √(bias² + σ²) [m]."""
        return math.hypot(self.mc.point_bias_m, self.mc.point_std_m)


def check_design(
    cfg: SensorConfig,
    sensors: SensorModel,
    points_m: list[float] | tuple[float, ...],
    push_rad: float,
    *,
    servo: ServoParams | None = None,
    grasps: int = 100,
    first_seed: int = 0,
    free_motion_s: float = 1.0,
    beam: str = "linear",
    configure_servo: bool = True,
) -> list[DesignCheck]:
    """``beaksense design``'s predicted 1σ and bias against :func:`grasp_monte_carlo` at
    each contact point, for the servo ``servo`` (default compliant): the estimator is
    configured for it (:func:`estimator_config_for_servo`) and the prediction's push force
    uses its stiffness (∞ for a rigid servo). Each point draws its own seeds
    (``first_seed + i · grasps`` on), so that the points are independent samples. With
    ``configure_servo`` False the estimator runs ``cfg`` as it is, and so does the
    prediction (the servo's stiffness still sets the push force).
    """

    servo = ServoParams() if servo is None else servo
    configured = estimator_config_for_servo(cfg, servo) if configure_servo else cfg
    push = PushForce(push_rad, math.inf if servo.rigid else servo.stiffness_nm_rad)
    noise = NoiseLevels.from_sensor_model(sensors)
    a = np.asarray(points_m, dtype=float)
    force, sx, sf = design_errors(configured, noise, a, push, free_motion_s=free_motion_s)
    rx, rf = reported_errors(configured, sx, sf, force)
    bx, bf = predicted_bias(configured, a, force)
    out = []
    for i, point in enumerate(a.tolist()):
        mc = grasp_monte_carlo(
            cfg,
            sensors,
            point,
            push_rad,
            grasps=grasps,
            first_seed=first_seed + i * grasps,
            servo=servo,
            free_motion_s=free_motion_s,
            beam=beam,
            configure_servo=configure_servo,
        )
        out.append(
            DesignCheck(
                point,
                float(force[i]),
                float(sx[i]),
                float(sf[i]),
                float(rx[i]),
                float(rf[i]),
                float(bx[i]),
                float(bf[i]),
                mc,
            )
        )
    return out


__all__ = [
    "FALSE_IMPACT_MARGIN_S",
    "RESIDUAL_OFFSET_NM",
    "DesignCheck",
    "GraspMonteCarloResult",
    "MonteCarloResult",
    "check_design",
    "estimator_config_for_servo",
    "grasp_manoeuvre",
    "grasp_monte_carlo",
    "grasp_readings",
    "monte_carlo_errors",
    "std_relative_error",
]
