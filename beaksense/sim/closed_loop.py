"""Closed-loop simulation: the FE beak under the grasp controller, sample by sample.

The loop of :func:`simulate_force_control` per 5 ms sample, as on the live path but with
the commands handed over in memory:

* the board (:class:`beaksense.sim.faults.BoardMotor`): takes the commands that reached it
  by ``seq``, moves the motor toward the target at most ``[control] max_rate_rad_s``,
  opens on its own after ``command_timeout_s`` without one;
* the beak (:class:`beaksense.sim.stepped.SteppedBeak`, or the geometrically exact
  :class:`beaksense.sim.stepped.SteppedExactBeak`): one sample period with the motor
  moving linearly to its new angle;
* the sensors (:class:`beaksense.sim.stepped.SampleReader`) read the state;
* the host (:class:`beaksense.control.host.GraspHost`): the streaming pipeline and the
  grasp controller make the next command, which reaches the board at its next read.

So the command computed from the sample at t_k reaches the board at t_{k+1} (one sample of
transport delay) and the motor at t_{k+2}. The faults of :mod:`beaksense.sim.faults` act
on that loop where they belong (the command link, the board, the host's reader, the
sensors, the object); the FE board (:mod:`beaksense.sim.board`) injects the same ones on
the protocol's lines.

Everything the controller uses comes from the configuration, as live: the servo's
compliance is ``[estimator] servo_compliance_rad_per_nm`` whatever servo is simulated
(:func:`servo_from_config` is the servo a configuration describes,
:func:`servo_mismatch` says when the simulated one is another).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from beaksense.config import SensorConfig
from beaksense.control.grasp import ControlSettings, pipeline_config
from beaksense.control.host import GraspHost
from beaksense.errors import SimulationError
from beaksense.estimation.pipeline import StreamingPipeline
from beaksense.recording import Recording
from beaksense.sim.faults import (
    FAULT_KINDS,
    BoardMotor,
    CommandLink,
    Fault,
    FaultSchedule,
    object_point,
    sensor_faults,
)
from beaksense.sim.servo import ServoParams
from beaksense.sim.simulator import BeakModel, SimulationParams
from beaksense.sim.stepped import (
    BeakSample,
    ObjectModel,
    SampleReader,
    SteppedBeak,
    SteppedExactBeak,
)


@dataclass
class ClosedLoopResult:
    """A closed-loop force-control run, one row per sample.

    Attributes
    ----------
    t_s : ndarray
    force_true_n, force_peak_n : ndarray
        Ground-truth contact force at the sample and its peak over the interval [N].
    force_est_n, force_std_n, contact_point_est_m : ndarray
        The estimator's F̂, 1σ and x̂_c (nan when not estimating).
    contact_point_true_m : ndarray
        The object's x_c [m].
    command_rad, theta_motor_rad : ndarray
        The controller's command and the motor-side angle [rad].
    setpoint_n : ndarray
        The requested setpoint F_ref at the sample [N].
    mode, phase : ndarray
        Controller mode and pipeline phase codes.
    impact_time_s : float or None
        First contact of the beam with the object (ground truth).
    detect_time_s : float or None
        Sample at which the controller entered contact mode.
    gamma1_nm, gamma2_nm, theta_l_rad : ndarray
        What the sensors read.
    force_limit_n : float
    faults : list of str
        Every fault the host saw or the controller released on, in order.
    final_mode : int
        The controller's mode at the end.
    resyncs : int
        The controller's resynchronisations on the reported motor angle.
    setpoint_cap_n, cap_reason : float, str
        The largest setpoint at the contact and what capped the setpoint ("": nothing).
    events : list
        The pipeline's contact events (``ContactEvent``).
    board : dict
        What the board's motor side did with the commands (taken, stale, missing,
        ignored, watchdog trips, resets) and the link's counts.
    """

    t_s: NDArray[np.float64]
    force_true_n: NDArray[np.float64]
    force_peak_n: NDArray[np.float64]
    force_est_n: NDArray[np.float64]
    force_std_n: NDArray[np.float64]
    contact_point_est_m: NDArray[np.float64]
    contact_point_true_m: NDArray[np.float64]
    command_rad: NDArray[np.float64]
    theta_motor_rad: NDArray[np.float64]
    setpoint_n: NDArray[np.float64]
    mode: NDArray[np.int8]
    phase: NDArray[np.int8]
    impact_time_s: float | None
    detect_time_s: float | None
    gamma1_nm: NDArray[np.float64]
    gamma2_nm: NDArray[np.float64]
    theta_l_rad: NDArray[np.float64]
    force_limit_n: float
    faults: list[str] = field(default_factory=list)
    final_mode: int = 0
    resyncs: int = 0
    setpoint_cap_n: float = math.nan
    cap_reason: str = ""
    events: list[Any] = field(default_factory=list)
    board: dict[str, int] = field(default_factory=dict)

    def recording(self) -> Recording:
        """The run as a :class:`beaksense.recording.Recording` with the truth and the loop's
        signals as extra columns."""

        extras = {
            "true_force_n": self.force_true_n,
            "true_force_peak_n": self.force_peak_n,
            "true_contact_point_m": self.contact_point_true_m,
            "force_est_n": self.force_est_n,
            "contact_point_est_m": self.contact_point_est_m,
            "command_rad": self.command_rad,
            "setpoint_n": self.setpoint_n,
            "control_mode": self.mode.astype(float),
        }
        return Recording.from_arrays(
            self.t_s,
            self.gamma1_nm,
            self.gamma2_nm,
            self.theta_motor_rad,
            self.theta_l_rad,
            extras=extras,
            source="<beaksense closed-loop simulation>",
        )


def object_motion(
    contact_point_m: float, amplitude_m: float, start_s: float, period_s: float
) -> Callable[[float], float]:
    """x_c(t): at rest until ``start_s``, then x_c + A sin(2π (t − start)/period) for one
    period (smooth in position; out by A and back in by A), then at rest again."""

    def x_of_t(t_s: float) -> float:
        u = (t_s - start_s) / period_s
        if u <= 0.0 or u >= 1.0:
            return contact_point_m
        return contact_point_m + amplitude_m * math.sin(2.0 * math.pi * u)

    return x_of_t


def servo_from_config(cfg: SensorConfig, base: ServoParams | None = None) -> ServoParams:
    """The servo the configuration describes: rigid for ``[estimator]
    servo_compliance_rad_per_nm = 0``, else compliant with k_s = 1/c (the rest of ``base``
    kept, its damping among it)."""

    base = base or ServoParams()
    c = cfg.estimator.servo_compliance_rad_per_nm
    if c == 0:
        return dataclasses.replace(base, rigid=True)
    return dataclasses.replace(base, rigid=False, stiffness_nm_rad=1.0 / c)


def configured_for_servo(cfg: SensorConfig, servo: ServoParams) -> SensorConfig:
    """``cfg`` stating ``servo``'s compliance (1/k_s, 0 for a rigid one), as the
    configuration of a beak calibrated with that servo would."""
    c = 0.0 if servo.rigid else 1.0 / servo.stiffness_nm_rad
    return cfg.with_values(estimator__servo_compliance_rad_per_nm=c)


def servo_mismatch(cfg: SensorConfig, servo: ServoParams) -> str | None:
    """A sentence when the configured compliance differs from the simulated servo's by more
    than 5 % (the controller and the estimator use the configured one), else None."""
    c = cfg.estimator.servo_compliance_rad_per_nm
    true = 0.0 if servo.rigid else 1.0 / servo.stiffness_nm_rad
    if abs(c - true) <= 0.05 * max(c, true):
        return None
    what = (
        "a rigid servo" if servo.rigid else f"a servo of k_s = {servo.stiffness_nm_rad:g} N·m/rad"
    )
    return (
        f"the simulated beak has {what} (compliance {true:.4g} rad/(N·m)) but the configuration "
        f"says [estimator] servo_compliance_rad_per_nm = {c:.4g}: the controller and the "
        f"estimator use the configured value, as on a live board; set it to {true:.4g} for "
        "the simulated servo"
    )


#: Beak angle at which the simulated object is touched [rad] (θ of the contact surface).
DEFAULT_CONTACT_ANGLE_RAD = math.radians(10.0)
#: The faults :func:`simulate_force_control` takes: all of them.
SIM_FAULT_KINDS: tuple[str, ...] = FAULT_KINDS


@dataclass
class _Row:
    """The host's view of one sample, kept until the host takes it."""

    t_s: float
    gamma1_nm: float
    gamma2_nm: float
    theta_m_rad: float
    theta_l_rad: float
    reset: bool


def simulate_force_control(
    cfg: SensorConfig,
    contact_point_m: float | Callable[[float], float],
    force_n: float | None = None,
    *,
    params: SimulationParams | None = None,
    model: BeakModel | None = None,
    duration_s: float = 1.5,
    pre_hold_s: float = 0.1,
    open_angle_rad: float = math.radians(15.0),
    contact_angle_rad: float = DEFAULT_CONTACT_ANGLE_RAD,
    attitude_rad: float = 0.0,
    setpoint_steps: Sequence[tuple[float, float]] = (),
    release_at_s: float | None = None,
    hold_s: float = math.inf,
    beam: str = "linear",
    obj: ObjectModel | None = None,
    faults: Sequence[Fault] = (),
) -> ClosedLoopResult:
    """Close the force loop on the FE beak: sensors → streaming pipeline → controller →
    board → servo.

    The beak starts at rest open at ``open_angle_rad``; after ``pre_hold_s`` the
    controller approaches at ``[control] closing_rate_rad_s``, hits the object at x_c,
    regulates the estimated force to ``force_n`` and, at ``release_at_s`` (or ``hold_s``
    after the detected impact), releases.

    Parameters
    ----------
    cfg : SensorConfig
        ``[control]`` gives the controller, ``[estimator]`` the pipeline and the servo
        compliance the controller schedules on — never the simulated servo's own
        (:func:`servo_mismatch` says when they differ).
    contact_point_m : float or callable
        x_c [m], or x_c(t) for an object that moves along the beak (:func:`object_motion`).
    force_n : float, optional
        Setpoint F_ref [N] (default ``[control] force_n``).
    params : SimulationParams, optional
        Servo, damping, integrator and sensor noise (with its seed).
    model : BeakModel, optional
        A prebuilt model for ``cfg`` and ``params`` (saves the assembly in sweeps).
    duration_s : float
        Simulated time [s].
    setpoint_steps : sequence of (t [s], F [N])
        Setpoint changes during the run.
    release_at_s : float, optional
        Time of the release request.
    hold_s : float
        Release this long after the detected impact [s].
    beam : {"linear", "exact"}
        The linear FE beak (:class:`SteppedBeak`) or the geometrically exact one
        (:class:`SteppedExactBeak`, a frictionless sliding contact), for tip deflections
        beyond the linear beam's small-deflection hypothesis; ``model`` must then be a
        :class:`beaksense.sim.corotational.CorotationalBeak` (or None).
    obj : ObjectModel, optional
        The object's compliance (default rigid; compliant only on the linear beak).
    faults : sequence of Fault
        Faults to inject (:mod:`beaksense.sim.faults`).

    Raises
    ------
    SimulationError
        An x_c outside (0, L], a non-positive duration or setpoint, an unknown ``beam``;
        on the exact beam, an object that slides off the tip.
    """

    if not (math.isfinite(duration_s) and duration_s > 0):
        raise SimulationError(f"duration {duration_s} s must be > 0")
    params = params or (model.params if model is not None else SimulationParams())
    f_ref = cfg.control.force_n if force_n is None else float(force_n)
    if not (math.isfinite(f_ref) and f_ref > 0):
        raise SimulationError(f"force setpoint {f_ref} N must be > 0")
    if beam not in ("linear", "exact"):
        raise SimulationError(f"beam {beam!r} is not one of linear, exact")
    schedule = FaultSchedule(faults)
    base_point = contact_point_m

    def point_at(t_s: float) -> float:
        x = float(base_point(t_s)) if callable(base_point) else float(base_point)
        return object_point(schedule, t_s, x)

    theta_l = attitude_rad - contact_angle_rad
    stepped = SteppedBeak if beam == "linear" else SteppedExactBeak
    beak = stepped(
        cfg,
        params,
        theta_l_rad=theta_l,
        initial_command_rad=open_angle_rad,
        contact_angle_rad=contact_angle_rad,
        contact_point_m=point_at if schedule.kinds & {"object_moved"} else contact_point_m,
        model=model,  # type: ignore[arg-type]
        obj=obj,
    )
    reader = SampleReader(cfg, params)
    pipeline = StreamingPipeline(pipeline_config(cfg))
    settings = ControlSettings.from_config(cfg, force_n=f_ref, open_angle_rad=open_angle_rad)
    host = GraspHost(settings, hold_s=hold_s, approach_after_s=pre_hold_s)
    T = cfg.estimator.sample_period_s
    ctl = cfg.control
    board = BoardMotor(
        ctl.max_rate_rad_s,
        ctl.release_rate_rad_s,
        ctl.command_timeout_s,
        open_angle_rad,
        T,
        open_angle_rad,
    )
    link: CommandLink[tuple[int, float]] = CommandLink(schedule, T)
    range_nm = cfg.gauges.range_nm
    n = max(1, math.ceil(duration_s / T - 1e-9)) + 1
    cols = {
        name: np.full(n, np.nan)
        for name in ("t", "f", "fp", "fe", "fs", "xe", "xt", "cmd", "tm", "sp", "g1", "g2", "tl")
    }
    mode = np.zeros(n, dtype=np.int8)
    phase = np.zeros(n, dtype=np.int8)
    steps = sorted((float(t), float(f)) for t, f in setpoint_steps)
    backlog: list[_Row] = []
    seq = 0
    command = open_angle_rad
    sample = beak.initial_sample()
    removed = False
    for i in range(n):
        t = i * T
        schedule.note(t, board.motor_rad, sample.contact_fraction > 0.0)
        if not removed and schedule.fired("object_removed", t):
            beak.remove_object(t)
            removed = True
        # the board: its read of the commands, its motor, its sample
        stalled = schedule.active("stall", t)
        forced = schedule.active("watchdog", t)
        reset = schedule.active("reset", t, T)
        if reset:
            board.reset(t)
        if not stalled:
            for cmd_seq, target in link.receive(t):
                board.take(cmd_seq, target, t, forced)
        motor = board.advance(t, stalled, forced)
        g1 = g2 = tl = math.nan
        if not stalled:
            g1, g2, tm, tl = reader.read(sample, theta_l)
            g1, g2 = sensor_faults(schedule, t, T, g1, g2, range_nm)
            backlog.append(_Row(t, g1, g2, tm, tl, reset))
        # the host: every sample that reached it, unless its reader is stalled
        took = False
        if not schedule.active("reader_stall", t):
            for row in backlog:
                pipeline.update(
                    row.t_s, row.gamma1_nm, row.gamma2_nm, row.theta_m_rad, row.theta_l_rad
                )
                if row.reset:
                    host.board_reset(row.t_s)
                ctrl = host.controller
                if ctrl is not None:
                    while steps and steps[0][0] <= row.t_s + 1e-12:
                        ctrl.set_force(steps.pop(0)[1])
                    if release_at_s is not None and row.t_s >= release_at_s - 1e-12:
                        ctrl.release()
                command = host.sample(row.t_s, row.theta_m_rad, pipeline, t)
                link.send((seq, command), t)
                seq += 1
                took = True
            backlog.clear()
            if not took:
                blind = host.tick(t)
                if blind is not None:
                    command = blind
                    link.send((seq, command), t)
                    seq += 1
        ctrl = host.controller
        c = cols
        c["t"][i], c["f"][i], c["fp"][i] = t, sample.contact_force_n, sample.force_peak_n
        if took:
            c["fe"][i], c["fs"][i] = pipeline.force_n, pipeline.force_std_n
            c["xe"][i] = pipeline.contact_point_m
            phase[i] = int(pipeline.phase)
        c["xt"][i] = beak.contact_point_at(t)
        c["cmd"][i], c["tm"][i] = command, sample.theta_motor_rad
        c["sp"][i] = ctrl.reference_n if ctrl is not None else f_ref
        c["g1"][i], c["g2"][i], c["tl"][i] = g1, g2, tl
        mode[i] = int(ctrl.mode) if ctrl is not None else 0
        if i + 1 < n:
            sample = beak.advance(motor)  # the motor reaches its new angle at t_{i+1}
    ctrl = host.controller
    events = pipeline.finish()
    counters = vars(board.counters).copy()
    counters.update(
        dropped=link.dropped,
        delayed=link.delayed,
        duplicated=link.duplicated,
        reordered=link.reordered,
    )
    return ClosedLoopResult(
        t_s=cols["t"],
        force_true_n=cols["f"],
        force_peak_n=cols["fp"],
        force_est_n=cols["fe"],
        force_std_n=cols["fs"],
        contact_point_est_m=cols["xe"],
        contact_point_true_m=cols["xt"],
        command_rad=cols["cmd"],
        theta_motor_rad=cols["tm"],
        setpoint_n=cols["sp"],
        mode=mode,
        phase=phase,
        impact_time_s=beak.first_contact_time_s,
        detect_time_s=host.detect_t_s,
        gamma1_nm=cols["g1"],
        gamma2_nm=cols["g2"],
        theta_l_rad=cols["tl"],
        force_limit_n=settings.force_limit_n,
        faults=list(host.faults),
        final_mode=0 if ctrl is None else int(ctrl.mode),
        resyncs=0 if ctrl is None else ctrl.resyncs,
        setpoint_cap_n=host.cap_n,
        cap_reason=host.cap_reason,
        events=events,
        board=counters,
    )


__all__ = [
    "DEFAULT_CONTACT_ANGLE_RAD",
    "SIM_FAULT_KINDS",
    "BeakSample",
    "ClosedLoopResult",
    "ObjectModel",
    "SampleReader",
    "SteppedBeak",
    "SteppedExactBeak",
    "configured_for_servo",
    "object_motion",
    "servo_from_config",
    "servo_mismatch",
    "simulate_force_control",
]
