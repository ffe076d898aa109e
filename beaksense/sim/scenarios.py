"""Scenarios: the paper's grasp manoeuvre and free motions.

Grasp (paper IV-B stages 1–4, V): the beak starts open at rest, speeds up smoothly to
the closing rate, closes at that rate until it hits the object at x_c, and the motor
then pushes a further angle Δθ past the contact angle (slowing down smoothly over
exactly that angle) and holds. The object is placed where the statically sagged beam
would touch it when the motor-side opening angle is θ_c, so the impact happens at the
closing rate, as in the paper's manoeuvre ("the system is moved until it hits the
object; once the impact is detected, the motor continues pushing").

Attitude: ``attitude_rad`` is θu = θl + θ_c, the upper mandible's absolute angle at first
contact (0 = horizontal); the lower mandible is held at θl = attitude − θ_c.

Free motion: the same kind of move (speed-up, cruise, slow-down) with no object, for the
impact detector's threshold calibration (paper IV-A: max free-motion residue + 50 %).

The nominal closing rate is 1 rad/s with 10° speed-up ramps (the paper does not state
its own); "twice the paper's closing speed" in the tests means 2 rad/s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from beaksense.config import SensorConfig
from beaksense.errors import SimulationError
from beaksense.recording import Recording
from beaksense.sim.servo import Trajectory
from beaksense.sim.simulator import (
    BeakModel,
    Obstacle,
    RawSimulation,
    SimulationParams,
)

if TYPE_CHECKING:
    from beaksense.sim.corotational import CorotationalBeak
    from beaksense.sim.cosserat import CosseratBeak


def model_beam(model: object) -> str:
    """The label of a model's beam: "linear", "nonlinear" or "cosserat" (PyElastica)."""
    if isinstance(model, BeakModel):
        return "linear"
    return str(getattr(model, "beam", "nonlinear"))


NOMINAL_PEAK_RATE_RAD_S = 1.0

#: Ground-truth columns added to the log (docs/log-format.md; ignored by the estimator).
TRUTH_COLUMNS: dict[str, str] = {
    "true_gamma1": "noise-free FE moment at x1 [N·m]",
    "true_gamma2": "noise-free FE moment at x2 [N·m]",
    "true_theta_m": "motor-side opening angle, unquantised [rad]",
    "theta_hub": "hub (beam clamp) opening angle [rad]",
    "true_theta_l": "lower-mandible angle without IMU noise [rad]",
    "true_force_n": "contact force at the sample [N]",
    "true_contact": "1 if the beam touched the object during the sample interval",
    "true_tip_deflection_m": "tip deflection w(L) from the rotating rigid line [m]",
    "true_contact_point_m": "x_c [m] (nan in free motion)",
    "true_first_contact_s": "first-contact instant [s] (nan if none)",
}

#: Extra ground truth of the geometrically exact beam (``beam="nonlinear"``).
NONLINEAR_TRUTH_COLUMNS: dict[str, str] = {
    "true_contact_arc_length_m": "arc length s_c of the contact point [m] (nan out of contact)",
}

#: Extra ground truth of the PyElastica engine (``engine="pyelastica"``).
COSSERAT_TRUTH_COLUMNS: dict[str, str] = {
    "true_force_mean_n": "contact force averaged over the sample interval [N]",
    "true_contact_moment_nm": "the contact force's moment about the hub axis, averaged over "
    "the sample interval [N·m]",
}

#: Beam models of the simulator: the linear FE beam and the geometrically exact one.
BEAMS = ("linear", "nonlinear")
#: Simulation engines: the project's own beams (``beam`` chooses which) and PyElastica's
#: Cosserat rod (:mod:`beaksense.sim.cosserat`, the extra ``[elastica]``), an independent
#: simulator for validation.
ENGINES = ("beaksense", "pyelastica")


def _make_model(
    cfg: SensorConfig, params: SimulationParams, beam: str, contact: str, engine: str = "beaksense"
) -> BeakModel | CorotationalBeak | CosseratBeak:
    """The model for ``engine`` and ``beam`` ("linear" or "nonlinear")."""
    if engine == "pyelastica":
        if contact != "slide":
            raise SimulationError("the PyElastica engine's contact slides (contact='slide')")
        from beaksense.sim.cosserat import CosseratBeak  # optional extra: PyElastica

        return CosseratBeak(cfg, params)
    if engine != "beaksense":
        raise SimulationError(f"engine {engine!r} is not one of {', '.join(ENGINES)}")
    if beam == "linear":
        if contact != "slide":
            raise SimulationError(
                f"contact {contact!r} needs beam='nonlinear' (the linear beam holds the point x_c)"
            )
        return BeakModel(cfg, params)
    if beam == "nonlinear":
        # start-up: the co-rotational kernels import numba when it is installed
        from beaksense.sim.corotational import CorotationalBeak

        return CorotationalBeak(cfg, params, contact=contact)
    raise SimulationError(f"beam {beam!r} is not one of {', '.join(BEAMS)}")


@dataclass(frozen=True)
class GraspManoeuvre:
    """Shape of the grasp trajectory.

    Attributes
    ----------
    open_angle_rad : float
        Initial opening angle θ_open (default 30°).
    contact_angle_rad : float
        Motor-side opening angle θ_c at static first contact (default 10°).
    closing_rate_rad_s : float
        Closing rate at impact (default 1 rad/s, nominal).
    ramp_rad : float
        Angle over which the beak speeds up from rest (default 10°).
    pre_hold_s : float
        Rest before the move starts (default 0.1 s).
    hold_s : float
        Hold after the push ends (default 2 s: the 15 rad/s filter settles and the
        lightly damped contact vibration, ζ ≈ 1.7 % at λ = 0.3, decays).
    """

    open_angle_rad: float = math.radians(30.0)
    contact_angle_rad: float = math.radians(10.0)
    closing_rate_rad_s: float = NOMINAL_PEAK_RATE_RAD_S
    ramp_rad: float = math.radians(10.0)
    pre_hold_s: float = 0.1
    hold_s: float = 2.0

    def __post_init__(self) -> None:
        if self.open_angle_rad <= self.contact_angle_rad:
            raise SimulationError(
                f"open angle {math.degrees(self.open_angle_rad):.3g}° must exceed the contact "
                f"angle {math.degrees(self.contact_angle_rad):.3g}° (the beak closes onto the "
                "object)"
            )
        for name in ("closing_rate_rad_s", "ramp_rad", "hold_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise SimulationError(f"GraspManoeuvre.{name} = {value} must be > 0")
        if not (math.isfinite(self.pre_hold_s) and self.pre_hold_s >= 0):
            raise SimulationError(f"GraspManoeuvre.pre_hold_s = {self.pre_hold_s} must be >= 0")

    def trajectory(self, push_rad: float) -> Trajectory:
        """The motor's cruise from the open angle to ``push_rad`` [rad] past the contact
        angle (the grasp's, and its object-free twin's)."""
        theta_c = self.contact_angle_rad
        ramp = min(self.ramp_rad, self.open_angle_rad - theta_c)
        return Trajectory.cruise(
            self.open_angle_rad,
            theta_c - push_rad,
            self.pre_hold_s,
            self.closing_rate_rad_s,
            ramp,
            push_rad,
        )


@dataclass
class SimulationResult:
    """A simulated run: the log as the sensors see it, plus the ground truth.

    Attributes
    ----------
    recording : Recording
        The log-format columns (with the sensor model applied) and the ground-truth extras of
        :data:`TRUTH_COLUMNS`.
    contact_point_m : float or None
        x_c (None in free motion).
    first_contact_time_s : float or None
        Instant the beam first touched the object (interpolated inside the internal step).
    push_rad : float or None
        Commanded push past the contact angle.
    raw : RawSimulation
        Noise-free samples and the internal step.
    cfg : SensorConfig
    params : SimulationParams
    beam : str
        "linear" (FE, small deflection) or "nonlinear" (geometrically exact).
    """

    recording: Recording
    contact_point_m: float | None
    first_contact_time_s: float | None
    push_rad: float | None
    raw: RawSimulation
    cfg: SensorConfig
    params: SimulationParams = field(default_factory=SimulationParams)
    beam: str = "linear"

    @property
    def contact_arc_length_m(self) -> np.ndarray:
        """Arc length of the contact point at each sample [m] (nan out of contact).

        The geometrically exact beam records where the contact slides to; the linear beam
        holds the material point x_c.
        """
        s_c = getattr(self.raw, "contact_arc_length_m", None)
        if s_c is not None:
            return s_c
        xc = math.nan if self.contact_point_m is None else self.contact_point_m
        return np.where(self.raw.contact_fraction > 0, xc, math.nan)

    @property
    def final_force_n(self) -> float:
        """Contact force at the last sample [N] (the held steady state)."""
        return float(self.raw.contact_force_n[-1])

    @property
    def first_contact_index(self) -> int | None:
        """Index of the first sample at or after the first contact."""
        if self.first_contact_time_s is None:
            return None
        return int(np.searchsorted(self.recording.t, self.first_contact_time_s - 1e-12))

    def comments(self) -> list[str]:
        """Header comment lines for the CSV log."""
        p = self.params
        lines = [
            "beaksense simulation (FE beak); extra columns are ground truth",
            f"elements = {p.n_elements}, internal step = {self.raw.step_s * 1e3:.6g} ms, "
            f"servo = {'rigid' if p.servo.rigid else f'k_s = {p.servo.stiffness_nm_rad} N·m/rad'}",
        ]
        if self.beam == "cosserat":
            lines[0] = (
                "beaksense simulation (PyElastica Cosserat rod); extra columns are ground truth"
            )
            lines[1] = (
                f"elements = {getattr(self.raw, 'n_elements', '?')}, internal step = "
                f"{self.raw.step_s * 1e6:.6g} µs (explicit), servo = "
                f"{'rigid' if p.servo.rigid else f'k_s = {p.servo.stiffness_nm_rad} N·m/rad'}"
            )
        elif self.beam != "linear":
            lines.append(f"beam = {self.beam} (geometrically exact, co-rotational)")
        if self.contact_point_m is not None:
            lines.append(
                f"contact_point_m = {self.contact_point_m!r}, push_rad = {self.push_rad!r}, "
                f"first_contact_time_s = {self.first_contact_time_s!r}, "
                f"final_force_n = {self.final_force_n!r}"
            )
        return lines


def _build_result(
    cfg: SensorConfig,
    params: SimulationParams,
    raw: RawSimulation,
    contact_point_m: float | None,
    push_rad: float | None,
    beam: str = "linear",
) -> SimulationResult:
    n = raw.t_s.size
    theta_l_true = np.full(n, raw.theta_l_rad)
    g1, g2, th_m, th_l = params.sensors.read(
        cfg, raw.gamma1_nm, raw.gamma2_nm, raw.theta_motor_rad, theta_l_true
    )
    t_first = raw.first_contact_time_s
    extras = {
        "true_gamma1": raw.gamma1_nm,
        "true_gamma2": raw.gamma2_nm,
        "true_theta_m": raw.theta_motor_rad,
        "theta_hub": raw.theta_hub_rad,
        "true_theta_l": theta_l_true,
        "true_force_n": raw.contact_force_n,
        "true_contact": (raw.contact_fraction > 0).astype(float),
        "true_tip_deflection_m": raw.tip_deflection_m,
        "true_contact_point_m": np.full(
            n, math.nan if contact_point_m is None else contact_point_m
        ),
        "true_first_contact_s": np.full(n, math.nan if t_first is None else t_first),
    }
    s_c = getattr(raw, "contact_arc_length_m", None)
    if s_c is not None:
        extras["true_contact_arc_length_m"] = s_c
    for column, attribute in (
        ("true_force_mean_n", "contact_force_mean_n"),
        ("true_contact_moment_nm", "contact_moment_mean_nm"),
    ):
        values = getattr(raw, attribute, None)
        if values is not None:
            extras[column] = values
    rec = Recording.from_arrays(
        raw.t_s, g1, g2, th_m, th_l, extras=extras, source="<beaksense simulation>"
    )
    return SimulationResult(rec, contact_point_m, t_first, push_rad, raw, cfg, params, beam)


def _check_contact_point(cfg: SensorConfig, contact_point_m: float) -> None:
    L = cfg.length_m
    if not (math.isfinite(contact_point_m) and 0.0 < contact_point_m <= L):
        raise SimulationError(f"contact point x_c = {contact_point_m} m must lie in (0, L = {L}] m")


def simulate_grasp(
    cfg: SensorConfig,
    contact_point_m: float,
    push_rad: float,
    *,
    attitude_rad: float = 0.0,
    params: SimulationParams | None = None,
    manoeuvre: GraspManoeuvre | None = None,
    trajectory: Trajectory | None = None,
    duration_s: float | None = None,
    model: BeakModel | CorotationalBeak | CosseratBeak | None = None,
    beam: str = "linear",
    contact: str = "slide",
    engine: str = "beaksense",
) -> SimulationResult:
    """Simulate the paper's grasp: close, hit the object at x_c, push Δθ, hold.

    Parameters
    ----------
    cfg : SensorConfig
    contact_point_m : float
        x_c in (0, L] [m].
    push_rad : float
        Motor push Δθ > 0 past the contact angle [rad] (≈ 3° gives Table I's forces
        with a rigid servo, 10° Table II's with the compliant one).
    attitude_rad : float
        θu at first contact [rad] (0 = horizontal).
    params : SimulationParams, optional
    manoeuvre : GraspManoeuvre, optional
    trajectory : Trajectory, optional
        A custom command instead of the manoeuvre's move (``push_rad`` then only labels
        the result).
    duration_s : float, optional
        Default: end of the move + ``manoeuvre.hold_s``.
    model : BeakModel or CorotationalBeak, optional
        A prebuilt model for ``cfg`` and ``params`` (saves the assembly in sweeps).
    beam : {"linear", "nonlinear"}
        The linear FE beam (default) or the geometrically exact co-rotational beam
        (:mod:`beaksense.sim.corotational`: finite rotations, the contact slides).
    contact : {"slide", "stick"}
        Nonlinear beam only: frictionless sliding contact (default) or a sticking
        material point.
    engine : {"beaksense", "pyelastica"}
        The project's beams (default) or PyElastica's Cosserat rod
        (:class:`~beaksense.sim.cosserat.CosseratBeak`; pass one as ``model`` for a soft
        object or a pitching body).

    Raises
    ------
    SimulationError
        x_c outside (0, L], push ≤ 0, a trajectory that never reaches the object, no
        contact in the simulated time, or a too coarse internal step.
    """
    _check_contact_point(cfg, contact_point_m)
    if not (math.isfinite(push_rad) and push_rad > 0):
        raise SimulationError(
            f"push {push_rad} rad must be > 0 (the motor pushes further closed after contact)"
        )
    man = manoeuvre or GraspManoeuvre()
    params = params or (model.params if model is not None else SimulationParams())
    model = model or _make_model(cfg, params, beam, contact, engine)
    beam = model_beam(model)
    theta_c = man.contact_angle_rad
    if trajectory is None:
        trajectory = man.trajectory(push_rad)
    if trajectory.min_rad() >= theta_c:
        raise SimulationError(
            f"the trajectory never reaches the object: its smallest opening angle "
            f"{math.degrees(trajectory.min_rad()):.4g}° does not pass the contact angle "
            f"{math.degrees(theta_c):.4g}°"
        )
    if trajectory.initial_rad <= theta_c:
        raise SimulationError("the trajectory starts at or past the contact angle (beak closed)")
    duration = duration_s if duration_s is not None else trajectory.end_time_s + man.hold_s
    theta_l = attitude_rad - theta_c
    raw = model.run(trajectory, theta_l, duration, Obstacle(contact_point_m, theta_c))
    if raw.first_contact_time_s is None:
        raise SimulationError(
            f"the beam never touched the object within {duration:.3g} s; lengthen the "
            "simulation or the push"
        )
    return _build_result(cfg, params, raw, contact_point_m, push_rad, beam)


def simulate_free_motion(
    cfg: SensorConfig,
    start_rad: float,
    end_rad: float,
    *,
    peak_rate_rad_s: float = NOMINAL_PEAK_RATE_RAD_S,
    ramp_rad: float | None = math.radians(10.0),
    theta_l_rad: float = 0.0,
    pre_hold_s: float = 0.1,
    hold_s: float = 0.5,
    params: SimulationParams | None = None,
    model: BeakModel | CorotationalBeak | CosseratBeak | None = None,
    beam: str = "linear",
    engine: str = "beaksense",
) -> SimulationResult:
    """Simulate a free move of the beak (no object) from ``start_rad`` to ``end_rad``.

    Parameters
    ----------
    cfg : SensorConfig
    start_rad, end_rad : float
        Initial and final commanded opening angles θm [rad].
    peak_rate_rad_s : float
        Cruise rate [rad/s] (peak rate of the move).
    ramp_rad : float or None
        Speed-up and slow-down angle of the cruise profile (default 10°, as the grasp);
        None gives one minimum-jerk move.
    theta_l_rad : float
        Lower-mandible attitude [rad].
    pre_hold_s, hold_s : float
        Rest before and after the move [s].
    params, model : optional
    beam : {"linear", "nonlinear"}
        The linear FE beam (default) or the geometrically exact one.
    engine : {"beaksense", "pyelastica"}
        The project's beams (default) or PyElastica's Cosserat rod.
    """
    params = params or (model.params if model is not None else SimulationParams())
    model = model or _make_model(cfg, params, beam, "slide", engine)
    beam = model_beam(model)
    if ramp_rad is None:
        traj = Trajectory.move(start_rad, end_rad, pre_hold_s, peak_rate_rad_s)
    else:
        traj = Trajectory.cruise(start_rad, end_rad, pre_hold_s, peak_rate_rad_s, ramp_rad)
    duration = max(traj.end_time_s, pre_hold_s) + hold_s
    raw = model.run(traj, theta_l_rad, duration, None)
    return _build_result(cfg, params, raw, None, None, beam)


def simulate_trajectory(
    cfg: SensorConfig,
    trajectory: Trajectory,
    duration_s: float,
    *,
    theta_l_rad: float = 0.0,
    params: SimulationParams | None = None,
    model: BeakModel | CorotationalBeak | CosseratBeak | None = None,
    beam: str = "linear",
    engine: str = "beaksense",
) -> SimulationResult:
    """Simulate any commanded opening angle θ_cmd(t) with no object (e.g. random moves).

    Parameters
    ----------
    cfg : SensorConfig
    trajectory : Trajectory
        The command, from static equilibrium at its initial angle.
    duration_s : float
        Simulated time [s].
    theta_l_rad : float
        Lower-mandible attitude [rad] (a PyElastica model's body may pitch about it).
    params, model, beam, engine : optional
        As :func:`simulate_free_motion`.
    """
    params = params or (model.params if model is not None else SimulationParams())
    model = model or _make_model(cfg, params, beam, "slide", engine)
    raw = model.run(trajectory, theta_l_rad, duration_s, None)
    return _build_result(cfg, params, raw, None, None, model_beam(model))


def free_motion_set(
    cfg: SensorConfig,
    peak_rates_rad_s: Sequence[float] = (0.5, 1.0, 2.0),
    attitudes_rad: Sequence[float] = (0.0, math.radians(-30.0), math.radians(30.0)),
    amplitude_rad: float = math.radians(25.0),
    params: SimulationParams | None = None,
) -> list[SimulationResult]:
    """Free closing and opening moves over speeds and attitudes (threshold calibration)."""
    model = BeakModel(cfg, params or SimulationParams())
    out = []
    for rate in peak_rates_rad_s:
        for att in attitudes_rad:
            for a, b in ((amplitude_rad, 0.0), (0.0, amplitude_rad)):
                out.append(
                    simulate_free_motion(
                        cfg, a, b, peak_rate_rad_s=rate, theta_l_rad=att, model=model
                    )
                )
    return out


__all__ = [
    "BEAMS",
    "COSSERAT_TRUTH_COLUMNS",
    "ENGINES",
    "NOMINAL_PEAK_RATE_RAD_S",
    "NONLINEAR_TRUTH_COLUMNS",
    "TRUTH_COLUMNS",
    "GraspManoeuvre",
    "SimulationResult",
    "free_motion_set",
    "model_beam",
    "simulate_free_motion",
    "simulate_grasp",
    "simulate_trajectory",
]
