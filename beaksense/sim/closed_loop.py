"""Closed-loop simulation: the FE beak stepped one sample period at a time under a controller.

:class:`SteppedBeak` carries the FE state (q, v, a) from sample to sample and calls
:func:`beaksense.sim.integrator.run_kernel` on one sample period per call, so a controller
can choose the next motor command from what the sensors read. With a command that never
changes it reproduces :meth:`beaksense.sim.simulator.BeakModel.run` (a test checks it).

Motor and delay. The motor side follows the command: over the sample interval
[t_k, t_{k+1}] it moves linearly from the target it had reached to the new target. The
command computed from the sample at t_k reaches the board at t_{k+1} (one sample of
transport delay) and is reached by the motor at t_{k+2}.

The object. A rigid point at x_c(t) whose transverse position lies on the statically sagged
beam at the contact angle θ_c (the same placement as :class:`beaksense.sim.simulator.
Obstacle`); moving it along the beak slides it along that curve. When a move puts the
object inside the beam, the surface is ramped from the beam's position to the object's
over the sample period (the object pushes the beam aside continuously, not in one step).

The contact force recorded is the integrator's multiplier λ at the last internal step of
each sample; ``force_peak_n`` is the largest λ over the internal steps of the interval,
which is what the force-limit target checks.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from beaksense.config import SensorConfig
from beaksense.errors import SimulationError
from beaksense.sim.integrator import KernelInputs, run_kernel
from beaksense.sim.servo import ServoParams
from beaksense.sim.simulator import BeakModel, SimulationParams


@dataclass
class BeakSample:
    """The true state of the beak at the end of one sample interval.

    Attributes
    ----------
    t_s : float
    gamma1_nm, gamma2_nm : float
        FE bending moments at x1, x2 [N·m] (noise-free).
    theta_motor_rad, theta_hub_rad : float
        Motor-side and hub opening angles [rad].
    contact_force_n : float
        λ at the last internal step [N].
    force_peak_n : float
        Largest λ over the internal steps of the interval [N].
    contact_fraction : float
        Fraction of the internal steps in contact.
    """

    t_s: float
    gamma1_nm: float
    gamma2_nm: float
    theta_motor_rad: float
    theta_hub_rad: float
    contact_force_n: float
    force_peak_n: float
    contact_fraction: float


class SteppedBeak:
    """The FE beak advanced one sample period per :meth:`advance`, state carried over.

    Parameters
    ----------
    cfg : SensorConfig
    params : SimulationParams, optional
    theta_l_rad : float
        Lower-mandible attitude (constant) [rad].
    initial_command_rad : float
        Motor angle at t = 0; the beak starts at rest in static equilibrium there.
    contact_angle_rad : float or None
        θ_c of the object (None: free motion, no object).
    contact_point_m : float or callable
        x_c [m], or a function of time t [s] → x_c (a moving object).
    model : BeakModel, optional
        A prebuilt model for ``cfg`` and ``params``.
    """

    def __init__(
        self,
        cfg: SensorConfig,
        params: SimulationParams | None = None,
        *,
        theta_l_rad: float = 0.0,
        initial_command_rad: float,
        contact_angle_rad: float | None = None,
        contact_point_m: float | Callable[[float], float] = 0.2,
        model: BeakModel | None = None,
    ) -> None:
        self.cfg = cfg
        self.model = m = model or BeakModel(cfg, params or SimulationParams())
        self.params = m.params
        self.theta_l_rad = float(theta_l_rad)
        self.sample_period_s = cfg.estimator.sample_period_s
        self.substeps = m.substeps
        h = m.step_s
        self.reference_rad = ref = (
            float(contact_angle_rad) if contact_angle_rad is not None else initial_command_rad
        )
        self._gamma = m.coeffs.gamma
        self._h = h
        q0 = m.static_state(initial_command_rad, theta_l_rad, ref)
        v0 = np.zeros(m.n)
        a0 = m._initial_acceleration(q0, v0, initial_command_rad - ref, 0.0, 0.0, theta_l_rad, ref)
        self.q, self.v, self.a = q0, v0, a0
        self.t_s = 0.0
        self.motor_rad = float(initial_command_rad)
        rows = [
            m.mesh.moment_row(cfg.gauges.x1_m),
            m.mesh.moment_row(cfg.gauges.x2_m),
        ]
        split = [m.split_row(r) for r in rows]
        hub_row = np.zeros(m.n)
        if not m.rigid:
            hub_row[0] = 1.0
        self._probe = np.vstack([s[0] for s in split] + [hub_row])
        self._probe_phi = np.array([s[1] for s in split] + [1.0 if m.rigid else 0.0])
        self.contact_angle_rad = contact_angle_rad
        self._point = contact_point_m
        self._surface_shape: NDArray[np.float64] | None = None
        if contact_angle_rad is not None:
            q_c = m.static_state(contact_angle_rad, theta_l_rad, ref)
            self._surface_shape = m.full_vector(q_c, contact_angle_rad - ref)
            x0 = self.contact_point_at(0.0)
            self._check_point(x0)
        self.first_contact_time_s: float | None = None
        self.n_samples = 0

    # --- the object -------------------------------------------------------------------
    def contact_point_at(self, t_s: float) -> float:
        """x_c [m] of the object at time t."""
        p = self._point
        return float(p(t_s)) if callable(p) else float(p)

    def _check_point(self, x: float) -> None:
        L = self.cfg.length_m
        if not (math.isfinite(x) and 0.0 < x <= L):
            raise SimulationError(f"contact point x_c = {x} m must lie in (0, L = {L}] m")

    def _constraint(
        self, t_end_s: float, th_rel: NDArray[np.float64]
    ) -> tuple[int, NDArray[np.float64], NDArray[np.float64], float] | None:
        if self._surface_shape is None:
            return None
        x = self.contact_point_at(t_end_s)
        self._check_point(x)
        m = self.model
        row = m.mesh.displacement_row(x)
        surface = float(row @ self._surface_shape)  # v of the sagged beam at θ_c, at x
        start, weights, w_phi = m.constraint(x)
        stop = start + weights.size
        beam_now = float(self.q[start:stop] @ weights) + w_phi * float(th_rel[0])
        k = th_rel.size - 1
        surf_steps = surface - w_phi * th_rel[1:]
        surface0 = surface - w_phi * float(th_rel[0])
        gap0 = beam_now - surface
        if gap0 < 0.0:  # the object moved into the beam: ramp it there over the interval
            frac = np.arange(1, k + 1) / k
            surf_steps = beam_now + frac * (surface - beam_now) - w_phi * th_rel[1:]
            surface0 = beam_now - w_phi * float(th_rel[0])
        return start, weights, surf_steps, surface0

    # --- one sample -------------------------------------------------------------------
    def advance(self, target_rad: float) -> BeakSample:
        """Move the motor linearly to ``target_rad`` over one sample period; return the
        state at the end of it."""
        if not math.isfinite(target_rad):
            raise SimulationError(f"motor command {target_rad} rad is not finite")
        m = self.model
        k = self.substeps
        T = self.sample_period_s
        ref = self.reference_rad
        af = m.coeffs.alpha_f
        frac = np.arange(k + 1) / k
        th = self.motor_rad + (target_rad - self.motor_rad) * frac
        th_rel = th - ref
        rate = (target_rad - self.motor_rad) / T
        thd = np.full(k + 1, rate)

        def alpha_avg(x: NDArray[np.float64], a: float) -> NDArray[np.float64]:
            return (1 - a) * x[1:] + a * x[:-1]

        g = m.gravity
        head = np.zeros((k, 2))
        if m.rigid:
            load_scale = alpha_avg(-g * np.cos(self.theta_l_rad + th), af)
            br = m.beta_rayleigh
            drive = alpha_avg(th_rel, af) + br * alpha_avg(thd, af)
            head[:, 0] = -m.k_phi[0] * drive  # (θ̈ = 0 inside the interval)
            head[:, 1] = -m.k_phi[1] * drive
            hub = None
        else:
            ks, cs = m.params.servo.stiffness_nm_rad, m.params.servo.damping_nms_rad
            head[:, 0] = ks * alpha_avg(th_rel, af) + cs * alpha_avg(thd, af)
            load_scale = None
            hub = (self.theta_l_rad + ref, g, m.first_moment_kg)
        inputs = KernelInputs(load_scale, m.load, head, hub)
        t_end = self.t_s + T
        constraint = self._constraint(t_end, th_rel)
        out = run_kernel(
            ops=m.ops,
            inputs=inputs,
            q0=self.q,
            v0=self.v,
            a0=self.a,
            n_steps=k,
            substeps=1,
            probe_matrix=self._probe,
            constraint=constraint,
            record_states=True,
        )
        assert out.states is not None
        qs, vs = out.states
        # the acceleration at the end, from v_{n+1} = v_n + h((1 − γ) a_n + γ a_{n+1})
        a = self.a
        gam, h = self._gamma, self._h
        for j in range(k):
            a = (vs[j + 1] - vs[j] - h * (1.0 - gam) * a) / (gam * h)
        self.q, self.v, self.a = qs[-1].copy(), vs[-1].copy(), a
        probes = out.probes[-1] + (float(th_rel[-1]) if m.rigid else 0.0) * self._probe_phi
        forces = out.contact_force_n[1:]
        fraction = float(np.mean(out.contact_fraction[1:]))
        if self.first_contact_time_s is None and out.first_contact_time_s is not None:
            self.first_contact_time_s = self.t_s + out.first_contact_time_s
        self.t_s = t_end
        self.motor_rad = float(target_rad)
        self.n_samples += 1
        return BeakSample(
            t_s=t_end,
            gamma1_nm=float(probes[0]),
            gamma2_nm=float(probes[1]),
            theta_motor_rad=float(target_rad),
            theta_hub_rad=float(probes[2]) + ref,
            contact_force_n=float(forces[-1]),
            force_peak_n=float(np.max(forces)),
            contact_fraction=fraction,
        )

    def initial_sample(self) -> BeakSample:
        """The state at t = 0 (static equilibrium, no contact)."""
        m = self.model
        phi = self.motor_rad - self.reference_rad
        p = self._probe @ self.q + (phi if m.rigid else 0.0) * self._probe_phi
        return BeakSample(
            0.0,
            float(p[0]),
            float(p[1]),
            self.motor_rad,
            float(p[2]) + self.reference_rad,
            0.0,
            0.0,
            0.0,
        )


class SteppedExactBeak:
    """The geometrically exact (co-rotational) beak advanced one sample period per
    :meth:`advance`, for the grasps whose deflection the linear FE beam cannot follow.

    Same interface as :class:`SteppedBeak`. The beam is :class:`beaksense.sim.corotational.
    CorotationalBeak` with a frictionless sliding contact on the object (the contact's arc
    length moves with the deflection, as on a real branch); its step kernel is run one
    integrator step at a time so that the peak force over the internal steps is recorded
    too. The object is the point x_c(t) of the beam statically sagged at θ_c; a moving
    object moves that point (no ramp: the exact contact takes the new position in the
    step's Newton iteration).

    Raises
    ------
    SimulationError
        From :meth:`advance` when the sliding contact reaches the free end of the beam (the
        object slid off the tip) or the Newton iteration fails.
    """

    def __init__(
        self,
        cfg: SensorConfig,
        params: SimulationParams | None = None,
        *,
        theta_l_rad: float = 0.0,
        initial_command_rad: float,
        contact_angle_rad: float | None = None,
        contact_point_m: float | Callable[[float], float] = 0.2,
        model: object | None = None,
    ) -> None:
        from beaksense.sim import corotational_kernel as ck
        from beaksense.sim.corotational import MAX_NEWTON_ITERATIONS, CorotationalBeak

        self.cfg = cfg
        beam = model if isinstance(model, CorotationalBeak) else None
        self.beam = b = beam or CorotationalBeak(cfg, params or SimulationParams())
        self.params = b.params
        self._ck = ck
        self._max_iter = MAX_NEWTON_ITERATIONS
        self.theta_l_rad = float(theta_l_rad)
        self.sample_period_s = cfg.estimator.sample_period_s
        self.substeps = b.substeps
        self.reference_rad = 0.0
        self.contact_angle_rad = contact_angle_rad
        self._point = contact_point_m
        self.u = b.static_state(initial_command_rad, theta_l_rad)
        self.v = np.zeros(b.n_dofs)
        self.a = np.zeros(b.n_dofs)  # at rest in static equilibrium
        self.t_s = 0.0
        self.motor_rad = float(initial_command_rad)
        self._sagged = None
        if contact_angle_rad is not None:
            self._sagged = b.static_state(contact_angle_rad, theta_l_rad)
            self._check_point(self.contact_point_at(0.0))
        c = np.zeros(ck.N_CONSTS)
        co = b.coeffs
        servo = b.params.servo
        c[ck.C_L0], c[ck.C_EA], c[ck.C_EI] = b.l0, b.ea, b.ei
        c[ck.C_BETA_R], c[ck.C_H] = b.beta_rayleigh, b.step_s
        c[ck.C_AM], c[ck.C_AF] = co.alpha_m, co.alpha_f
        c[ck.C_BETA], c[ck.C_GAMMA] = co.beta, co.gamma
        c[ck.C_KS] = 0.0 if b.rigid else servo.stiffness_nm_rad
        c[ck.C_CS] = 0.0 if b.rigid else servo.damping_nms_rad
        c[ck.C_THETA_L], c[ck.C_GRAV] = theta_l_rad, b.gravity
        c[ck.C_TOL], c[ck.C_XI_STICK] = b.tol, 0.0
        c[ck.C_S1], c[ck.C_S2] = cfg.gauges.x1_m, cfg.gauges.x2_m
        self._consts = c
        self._empty = np.zeros((0, b.n_dofs))
        self.first_contact_time_s: float | None = None
        self.contact_arc_length_m = math.nan
        self.n_samples = 0

    def contact_point_at(self, t_s: float) -> float:
        """x_c [m] of the object at time t (its place on the beam sagged at θ_c)."""
        p = self._point
        return float(p(t_s)) if callable(p) else float(p)

    def _check_point(self, x: float) -> None:
        L = self.cfg.length_m
        if not (math.isfinite(x) and 0.0 < x <= L):
            raise SimulationError(f"contact point x_c = {x} m must lie in (0, L = {L}] m")

    def advance(self, target_rad: float) -> BeakSample:
        """Move the motor linearly to ``target_rad`` over one sample period; return the
        state at the end of it."""
        if not math.isfinite(target_rad):
            raise SimulationError(f"motor command {target_rad} rad is not finite")
        b, ck, c = self.beam, self._ck, self._consts
        k = self.substeps
        T = self.sample_period_s
        t_end = self.t_s + T
        mode = 0
        if self._sagged is not None:
            x = self.contact_point_at(t_end)
            self._check_point(x)
            c[ck.C_PX], c[ck.C_PY] = b.point(self._sagged, x)
            mode = 1
        frac = np.arange(k + 1) / k
        cmd = np.zeros((k + 1, 3))
        cmd[:, 0] = self.motor_rad + (target_rad - self.motor_rad) * frac
        cmd[:, 1] = (target_rad - self.motor_rad) / T
        out = np.zeros((k + 1, 8))
        status, t_first = ck.run_steps(
            c,
            b.n_el,
            b.f0,
            1,
            mode,
            self._max_iter,
            b.mdiag,
            b.moff,
            b.massless,
            b.fgrav,
            cmd,
            self.u,
            self.v,
            self.a,
            out,
            self._empty,
            self._empty,
        )
        if status != 0:
            if status <= -2_000_000_000:
                raise SimulationError(
                    f"exact beam: the object slid off the tip of the beam at t = {t_end:.4g} s "
                    "(a frictionless contact slides towards the tip as the beam deflects)"
                )
            raise SimulationError(
                f"exact beam: the step's Newton iteration failed near t = {t_end:.4g} s"
            )
        if self.first_contact_time_s is None and t_first >= 0:
            self.first_contact_time_s = self.t_s + float(t_first)
        forces = out[1:, 4]
        self.contact_arc_length_m = float(out[-1, 6])
        self.t_s = t_end
        self.motor_rad = float(target_rad)
        self.n_samples += 1
        return BeakSample(
            t_s=t_end,
            gamma1_nm=float(out[-1, 0]),
            gamma2_nm=float(out[-1, 1]),
            theta_motor_rad=float(target_rad),
            theta_hub_rad=float(out[-1, 2]) - self.theta_l_rad,
            contact_force_n=float(forces[-1]),
            force_peak_n=float(np.max(forces)),
            contact_fraction=float(np.mean(out[1:, 5])),
        )

    def initial_sample(self) -> BeakSample:
        """The state at t = 0 (static equilibrium, no contact)."""
        b, g = self.beam, self.cfg.gauges
        u = self.u
        return BeakSample(
            0.0,
            b.moment(u, g.x1_m),
            b.moment(u, g.x2_m),
            self.motor_rad,
            float(u[2]) - self.theta_l_rad,
            0.0,
            0.0,
            0.0,
        )


class SampleReader:
    """The sensor model of :class:`beaksense.sim.sensors.SensorModel` applied one sample at
    a time, with one random generator for the whole run."""

    def __init__(self, cfg: SensorConfig, params: SimulationParams) -> None:
        self.cfg = cfg
        self.sensors = params.sensors
        self.rng = np.random.default_rng(params.sensors.seed)

    def read(self, sample: BeakSample, theta_l_rad: float) -> tuple[float, float, float, float]:
        """(Γ1, Γ2, θm, θl) as the sensors read them."""
        s, rng = self.sensors, self.rng
        g1 = float(s.gauge1.read(np.array([sample.gamma1_nm]), rng)[0])
        g2 = float(s.gauge2.read(np.array([sample.gamma2_nm]), rng)[0])
        tm = sample.theta_motor_rad
        if s.encoder_quantisation:
            q = self.cfg.calibration.rad_per_count
            zero = self.cfg.calibration.theta_m_zero_rad
            tm = zero + round((tm - zero) / q) * q
        tl = theta_l_rad
        if s.imu_noise_std_rad > 0:
            tl += float(rng.normal(0.0, s.imu_noise_std_rad))
        return g1, g2, tm, tl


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

    def recording(self) -> object:
        """The run as a :class:`beaksense.recording.Recording` with the truth and the loop's
        signals as extra columns."""
        from beaksense.recording import Recording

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


def with_servo_compliance(cfg: SensorConfig, servo: ServoParams) -> SensorConfig:
    """``cfg`` with the simulated compliant servo's compliance 1/k_s given to the estimator
    and the gain schedule, unless the servo is rigid or the configuration sets one."""
    if servo.rigid or cfg.estimator.servo_compliance_rad_per_nm != 0:
        return cfg
    return cfg.with_values(estimator__servo_compliance_rad_per_nm=1.0 / servo.stiffness_nm_rad)


#: Beak angle at which the simulated object is touched [rad] (θ of the contact surface).
DEFAULT_CONTACT_ANGLE_RAD = math.radians(10.0)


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
    match_compliance: bool = True,
    beam: str = "linear",
) -> ClosedLoopResult:
    """Close the force loop on the FE beak: sensors → streaming pipeline → controller → servo.

    The beak starts at rest open at ``open_angle_rad``; after ``pre_hold_s`` the
    controller approaches at ``[control] closing_rate_rad_s``, hits the object at x_c,
    regulates the estimated force to ``force_n`` and, at ``release_at_s``, releases.

    Parameters
    ----------
    cfg : SensorConfig
        ``[control]`` gives the controller; ``[estimator]`` the pipeline.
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
    beam : {"linear", "exact"}
        The linear FE beak (:class:`SteppedBeak`) or the geometrically exact one
        (:class:`SteppedExactBeak`, a frictionless sliding contact), for tip deflections
        beyond the linear beam's small-deflection hypothesis; ``model`` must then be a
        :class:`beaksense.sim.corotational.CorotationalBeak` (or None).
    match_compliance : bool
        With a compliant servo and ``[estimator] servo_compliance_rad_per_nm = 0``, give the
        estimator and the gain schedule the simulated servo's compliance 1/k_s (the
        calibrated value a real beak would be configured with).

    Raises
    ------
    SimulationError
        An x_c outside (0, L], a non-positive duration or setpoint, an unknown ``beam``;
        on the exact beam, an object that slides off the tip.
    """
    from beaksense.control.grasp import ControlSettings, GraspController, pipeline_config
    from beaksense.estimation.pipeline import StreamingPipeline

    if not (math.isfinite(duration_s) and duration_s > 0):
        raise SimulationError(f"duration {duration_s} s must be > 0")
    params = params or (model.params if model is not None else SimulationParams())
    servo = params.servo
    if match_compliance:
        cfg = with_servo_compliance(cfg, servo)
    f_ref = cfg.control.force_n if force_n is None else float(force_n)
    if not (math.isfinite(f_ref) and f_ref > 0):
        raise SimulationError(f"force setpoint {f_ref} N must be > 0")
    if beam not in ("linear", "exact"):
        raise SimulationError(f"beam {beam!r} is not one of linear, exact")
    theta_l = attitude_rad - contact_angle_rad
    stepped = SteppedBeak if beam == "linear" else SteppedExactBeak
    beak = stepped(
        cfg,
        params,
        theta_l_rad=theta_l,
        initial_command_rad=open_angle_rad,
        contact_angle_rad=contact_angle_rad,
        contact_point_m=contact_point_m,
        model=model,  # type: ignore[arg-type]
    )
    reader = SampleReader(cfg, params)
    pipeline = StreamingPipeline(pipeline_config(cfg))
    settings = ControlSettings.from_config(cfg, force_n=f_ref, open_angle_rad=open_angle_rad)
    ctrl = GraspController(settings, open_angle_rad)
    T = cfg.estimator.sample_period_s
    n = max(1, math.ceil(duration_s / T - 1e-9)) + 1
    cols = {
        name: np.full(n, np.nan)
        for name in (
            "t",
            "f",
            "fp",
            "fe",
            "fs",
            "xe",
            "xt",
            "cmd",
            "tm",
            "sp",
            "g1",
            "g2",
            "tl",
        )
    }
    mode = np.zeros(n, dtype=np.int8)
    phase = np.zeros(n, dtype=np.int8)
    steps = sorted((float(t), float(f)) for t, f in setpoint_steps)
    pending = open_angle_rad  # the command in transit (one sample of delay)
    sample = beak.initial_sample()
    detect: float | None = None
    started = False
    for i in range(n):
        t = i * T
        g1, g2, tm, tl = reader.read(sample, theta_l)
        pipeline.update(t, g1, g2, tm, tl)
        while steps and steps[0][0] <= t + 1e-12:
            ctrl.set_force(steps.pop(0)[1])
        if release_at_s is not None and t >= release_at_s - 1e-12:
            ctrl.release()
        elif not started and t >= pre_hold_s - 1e-12:
            ctrl.start()
            started = True
        was = ctrl.mode
        command = ctrl.step_pipeline(pipeline, tm)
        if detect is None and was == 1 and ctrl.mode == 2:
            detect = t
        c = cols
        c["t"][i], c["f"][i], c["fp"][i] = t, sample.contact_force_n, sample.force_peak_n
        c["fe"][i], c["fs"][i] = pipeline.force_n, pipeline.force_std_n
        c["xe"][i], c["xt"][i] = pipeline.contact_point_m, beak.contact_point_at(t)
        c["cmd"][i], c["tm"][i], c["sp"][i] = command, sample.theta_motor_rad, ctrl.reference_n
        c["g1"][i], c["g2"][i], c["tl"][i] = g1, g2, tl
        mode[i], phase[i] = int(ctrl.mode), int(pipeline.phase)
        if i + 1 < n:
            sample = beak.advance(pending)  # the previous command, reached at t_{i+1}
            pending = command
    faults = [ctrl.fault] if ctrl.fault else []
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
        detect_time_s=detect,
        gamma1_nm=cols["g1"],
        gamma2_nm=cols["g2"],
        theta_l_rad=cols["tl"],
        force_limit_n=settings.force_limit_n,
        faults=faults,
    )


__all__ = [
    "BeakSample",
    "ClosedLoopResult",
    "SampleReader",
    "SteppedBeak",
    "SteppedExactBeak",
    "object_motion",
    "simulate_force_control",
    "with_servo_compliance",
]
