"""The beak stepped one sample period at a time, for closed loops, and its sensors.

:class:`SteppedBeak` carries the FE state (q, v, a) from sample to sample and calls
:func:`beaksense.sim.integrator.run_kernel` on one sample period per call, so a controller
can choose the next motor command from what the sensors read. With a command that never
changes it reproduces :meth:`beaksense.sim.simulator.BeakModel.run` (a test checks it).
:class:`SteppedExactBeak` is the geometrically exact beak stepped the same way;
:class:`SampleReader` the sensor model applied one sample at a time.

Motor. Over the sample interval [t_k, t_{k+1}] the motor side moves linearly from the
target it had reached to the new target.

The object. A point at x_c(t) whose transverse position lies on the statically sagged beam
at the contact angle θ_c (the same placement as :class:`beaksense.sim.simulator.Obstacle`);
moving it along the beak slides it along that curve. When a move puts the object inside the
beam, the surface is ramped from the beam's position to the object's over the sample period
(the object pushes the beam aside continuously, not in one step). On the linear beak the
object may be compliant: a massless spring (and damper) behind the surface
(:class:`ObjectModel`, stiffness 20 N/m to rigid), indented by C λ under the force λ; it
may be taken away (:meth:`SteppedBeak.remove_object`).

The contact force recorded is the integrator's multiplier λ at the last internal step of
each sample; ``force_peak_n`` is the largest λ over the internal steps of the interval,
which is what the force-limit target checks.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from beaksense.config import SensorConfig
from beaksense.errors import SimulationError
from beaksense.sim.integrator import KernelInputs, run_kernel
from beaksense.sim.simulator import BeakModel, SimulationParams


@dataclass(frozen=True)
class ObjectModel:
    """What the beak squeezes: a massless spring-damper behind the contact surface.

    Attributes
    ----------
    stiffness_n_per_m : float
        k [N/m], > 0; ``inf`` is a rigid object.
    damping_n_s_per_m : float
        c [N·s/m], >= 0, acting while the object is compressed (default 0: a spring). On
        the stepped beak a damper of a foam's size (c/k = 3 ms) sustains an oscillation of
        the held contact of 5–40 % of its force (the massless, unilateral element has no
        state of its own to relax), so the studies use springs.
    """

    stiffness_n_per_m: float = math.inf
    damping_n_s_per_m: float = 0.0

    def __post_init__(self) -> None:
        k = self.stiffness_n_per_m
        if not k > 0:
            raise SimulationError(f"object stiffness {k} N/m must be > 0 (inf: rigid)")
        c = self.damping_n_s_per_m
        if not (math.isfinite(c) and c >= 0):
            raise SimulationError(f"object damping {c} N·s/m must be finite and >= 0")

    @property
    def rigid(self) -> bool:
        """No compliance."""
        return self.stiffness_n_per_m == math.inf

    @property
    def compliance_m_per_n(self) -> float:
        """1/k [m/N] (0 for a rigid object)."""
        return 0.0 if self.rigid else 1.0 / self.stiffness_n_per_m

    @property
    def damping(self) -> float:
        """c [N·s/m] (0 for a rigid object)."""
        return 0.0 if self.rigid else self.damping_n_s_per_m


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
    obj : ObjectModel, optional
        The object's compliance (default rigid).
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
        obj: ObjectModel | None = None,
    ) -> None:
        self.cfg = cfg
        self.object = obj or ObjectModel()
        self.object_removed_s = math.inf
        self._last_force_n = 0.0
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

    def remove_object(self, t_s: float) -> None:
        """The object is gone from time t on (no contact after it)."""
        self.object_removed_s = min(self.object_removed_s, float(t_s))

    def _constraint(
        self, t_end_s: float, th_rel: NDArray[np.float64]
    ) -> tuple[int, NDArray[np.float64], NDArray[np.float64], float] | None:
        if self._surface_shape is None or t_end_s > self.object_removed_s + 1e-12:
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
        # a compliant object is indented by C λ under the force it carries: the beam may
        # sit that far inside its rest surface
        indent = self.object.compliance_m_per_n * self._last_force_n
        inside = beam_now - surface + indent
        if inside < -1e-9 * indent - 1e-15:  # the object moved into the beam: ramp it there
            frac = np.arange(1, k + 1) / k  # over the interval
            start_at = surface + inside
            surf_steps = start_at + frac * (surface - start_at) - w_phi * th_rel[1:]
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
            contact_compliance_m_per_n=self.object.compliance_m_per_n,
            contact_damping_n_s_per_m=self.object.damping,
            kernel=self.params.integrator.kernel,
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
        self._last_force_n = float(forces[-1])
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
        obj: ObjectModel | None = None,
    ) -> None:
        # start-up: the co-rotational kernels import numba when it is installed
        from beaksense.sim import corotational_kernel as ck
        from beaksense.sim.corotational import MAX_NEWTON_ITERATIONS, CorotationalBeak

        if obj is not None and not obj.rigid:
            raise SimulationError(
                "the geometrically exact beak has a rigid object only; a compliant object "
                "needs the linear FE beak (beam='linear')"
            )
        self.cfg = cfg
        self.object = ObjectModel()
        self.object_removed_s = math.inf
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

    def remove_object(self, t_s: float) -> None:
        """The object is gone from time t on (no contact after it)."""
        self.object_removed_s = min(self.object_removed_s, float(t_s))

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
        if self._sagged is not None and t_end <= self.object_removed_s + 1e-12:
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


__all__ = [
    "BeakSample",
    "ObjectModel",
    "SampleReader",
    "SteppedBeak",
    "SteppedExactBeak",
]
