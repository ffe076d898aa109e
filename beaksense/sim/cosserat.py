"""An independent simulator of the beak: a Cosserat rod in PyElastica.

The project's own simulators (the linear FE beam of :mod:`beaksense.sim.simulator` and the
co-rotational beam of :mod:`beaksense.sim.corotational`) share their authors' choices:
Euler–Bernoulli kinematics, implicit generalised-α time stepping, an exact complementarity
contact, stiffness-proportional damping. An estimator tuned on them is checked here on
physics written by others: PyElastica's geometrically exact Cosserat rod (Gazzola,
Dudte, McCormick & Mahadevan, "Forward and inverse problems in the mechanics of soft
filaments", R. Soc. Open Sci. 2018), which bends, shears and stretches, carries rotary
inertia and is integrated explicitly (position Verlet). Only the beak's own parts are
written here, as PyElastica features attached to the rod
(:mod:`beaksense.sim.cosserat_features`; the object and the body's motion are plain data in
:mod:`beaksense.sim.cosserat_scene`):

* **Hub and servo** (:class:`Hub`). Node 0 sits on the hub axis. Rigid servo: the first
  element's orientation is the commanded absolute angle θl(t) + θ_cmd(t). Compliant servo:
  the first element turns freely on the pinned node with the hub inertia J_hub added to
  its own, driven by the servo spring and damper k_s (θl + θ_cmd − θ0) + c_s (θ̇l + θ̇_cmd
  − θ̇0) (:class:`~beaksense.sim.servo.ServoParams`). A rod held through its first element
  acts as if clamped half an element out; its first bending hinge is softened to 2/3 so
  that the beam is clamped at the hub axis (the hinge then stands for [0, 3Δl/2] of the
  beam instead of [Δl/2, 3Δl/2]).
* **Body motion** (:class:`BodyMotion`). The lower mandible, the body, may pitch
  sinusoidally about a pivot a distance behind the hub (a flapping robot's body), so the
  hub both turns and moves; gravity stays fixed in the world.
* **Object** (:class:`ObjectModel`). A point P below the beam pushes it up through a
  unilateral spring-damper along the normal of the closest segment of the centre line
  (frictionless: the contact slides); a stiffness of 10⁵ N/m acts rigid, hundreds of N/m
  is a soft object. The object is fixed in the world or moves with the lower mandible.
  It is placed where this rod, at rest and sagged under its weight, touches it when the
  motor-side opening angle is θ_c (the same rule as the project's simulators, found here
  by this rod's own static relaxation).
* **Damping** (:class:`Damping`), Rayleigh in form, ζ(ω) = ν/(2ω) + βω/2: the velocities
  relative to the hub's rigid motion decay as exp(−ν t) (a rigid motion of the beak is
  not damped), and a Kelvin–Voigt couple β EI κ̇ acts at every bending hinge, integrated
  implicitly. ν and β give ζ = 1 % at the first free-cantilever mode (the project's
  documented damping of the prototype) and 2 % at the second; the project's simulators
  are stiffness-proportional (6.3 % at the second mode), so the contact modes ring longer
  here (ζ ≈ 0.9–1.1 % on the first contact modes, ≈ 4 % at 940 rad/s).
* **Gauges**: the bending moment at the nodes is EI κ at the Voronoi points (the node
  j + 1 for Voronoi j), at node 0 that of node 1 plus the lever of the first element's
  internal force, at the tip 0; the gauges read it interpolated linearly at x1 and x2 (the
  moment is linear between nodal loads). Sign: positive when the object pushes the beam
  up (Γ(0) = −ρ g L²/2 at rest, horizontal).

**Explicit step.** A Cosserat rod's stiffest motions (shear against rotary inertia, axial
waves) set an explicit step of about a microsecond for the prototype, a hundred times what
its bending modes need. As is usual in explicit dynamics ("mass scaling"), three
parameters that do not enter Euler–Bernoulli bending are scaled to lengthen the step:
rotary inertia ×``rotary_inertia_scale``, shear and axial stiffness ×``shear_scale`` and
``axial_scale`` of the section's. Their effect on what the gauges see is a Rayleigh /
Timoshenko correction of order (k r_g)² and EI k²/(κGA) (k the wave number of a mode, r_g
the section's radius of gyration): with the defaults the first contact mode is 0.5–0.8 %
below the co-rotational beam's and the held moments within 0.25 % of its statics
(``tests/test_sim_cosserat.py``; docs/simulator.md gives the measured table).

Speed: about 30 µs per step, whatever the element count (PyElastica's per-step calls),
about 5 s of CPU per simulated second for the prototype (a 6.8 µs step) and 3–4 times
that for stiff metal rods. Long runs belong in scripts, not tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import numpy as np
from numpy.typing import NDArray

from beaksense.config import SensorConfig
from beaksense.errors import SimulationError
from beaksense.extras import require
from beaksense.model.modes import free_cantilever_frequencies
from beaksense.sim.cosserat_features import (
    BuiltRod,
    Contact,
    Damper,
    Damping,
    Hub,
    HubConstraint,
    Loads,
    RodSystem,
    Schedule,
    element_angle_rad,
    make_schedule,
    moment_at_nm,
    nodal_moments_nm,
    point_at_m,
)
from beaksense.sim.cosserat_scene import (
    OBJECT_FRAMES,
    RIGID_OBJECT_STIFFNESS_N_PER_M,
    BodyMotion,
    ObjectModel,
)
from beaksense.sim.servo import Trajectory
from beaksense.sim.simulator import Obstacle, RawSimulation, SimulationParams

ea = require("elastica", "the PyElastica engine")
numba = require("numba", "the PyElastica engine")

#: The explicit step as a fraction of the stability limit :meth:`CosseratBeak.stable_step_s`.
STEP_SAFETY = 0.6


@dataclass(frozen=True)
class CosseratParams:
    """Discretisation and numerics of the Cosserat rod.

    Attributes
    ----------
    n_elements : int
        Elements along the rod (default 40; ≥ 8).
    rotary_inertia_scale : float
        Factor on the sections' rotary inertia (default 10; module docstring).
    shear_scale : float
        Shear stiffness as a fraction of the section's κGA with G = E/(2(1 + ν)),
        ν = 0.4 (default 0.1).
    axial_scale : float
        Axial stiffness as a fraction of EA (default 0.1).
    step_s : float or None
        Explicit time step [s]; None: :data:`STEP_SAFETY` times the stability limit of the
        stiffest motion (:meth:`CosseratBeak.stable_step_s`), rounded down to divide the
        sample period.
    relaxation_s : float or None
        Length of each static relaxation (initial state, object placement) [s]; None:
        40/ω1 (ω1 the first free-cantilever mode).
    high_damping_ratio : float
        Damping ratio at the second free-cantilever mode (default 0.02); with
        ``SimulationParams.damping.ratio`` at the first it sets the Rayleigh damping
        (:meth:`CosseratBeak.damping_coefficients`).
    """

    n_elements: int = 40
    rotary_inertia_scale: float = 10.0
    shear_scale: float = 0.1
    axial_scale: float = 0.1
    step_s: float | None = None
    relaxation_s: float | None = None
    high_damping_ratio: float = 0.02

    def __post_init__(self) -> None:
        if not (math.isfinite(self.high_damping_ratio) and 0 <= self.high_damping_ratio < 1):
            raise SimulationError(
                f"CosseratParams.high_damping_ratio = {self.high_damping_ratio} must lie in [0, 1)"
            )
        if not (isinstance(self.n_elements, int) and self.n_elements >= 8):
            raise SimulationError(f"CosseratParams.n_elements = {self.n_elements} must be >= 8")
        for name in ("rotary_inertia_scale", "shear_scale", "axial_scale"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise SimulationError(f"CosseratParams.{name} = {value} must be finite and > 0")
        for name in ("step_s", "relaxation_s"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise SimulationError(f"CosseratParams.{name} = {value} must be > 0")


class CosseratBeak:
    """The beak as a PyElastica Cosserat rod (module docstring); :meth:`run` as the
    project's simulators (:meth:`beaksense.sim.simulator.BeakModel.run`).

    Parameters
    ----------
    cfg : SensorConfig
        Beam (L, ρ, EI, the section's diameter), gauges, sample period, gravity.
    params : SimulationParams, optional
        Servo, damping ratio (``params.damping.ratio`` at the first free-cantilever mode)
        and sensors; the FE's ``n_elements`` and integrator settings are not used.
    cosserat : CosseratParams, optional
    body : BodyMotion, optional
        Pitching of the body (default: still).
    obj : ObjectModel, optional
        The object's stiffness and frame (default: rigid, fixed in the world).
    """

    #: The label of this engine in a result (``SimulationResult.beam``).
    beam = "cosserat"

    def __init__(
        self,
        cfg: SensorConfig,
        params: SimulationParams | None = None,
        cosserat: CosseratParams | None = None,
        body: BodyMotion | None = None,
        obj: ObjectModel | None = None,
    ) -> None:
        self.cfg = cfg
        self.params = params or SimulationParams()
        self.cosserat = cosserat or CosseratParams()
        self.body = body or BodyMotion()
        self.obj = obj or ObjectModel()
        self.element_m = cfg.length_m / self.cosserat.n_elements
        self.gravity_m_s2 = cfg.environment.gravity_m_s2
        self.omega1_rad_s = float(free_cantilever_frequencies(cfg, 1)[0])
        self.radius_m = self._radius()
        Ts = cfg.estimator.sample_period_s
        h = self.cosserat.step_s or STEP_SAFETY * self.stable_step_s()
        self.substeps = max(1, math.ceil(Ts / h - 1e-9))
        self.step_s = Ts / self.substeps
        self.omega_low_rad_s = self._lowest_frequency_rad_s()
        relax = self.cosserat.relaxation_s
        self.relaxation_s = relax if relax is not None else 25.0 / self.omega_low_rad_s

    def _lowest_frequency_rad_s(self) -> float:
        """A lower bound of the beak's first mode [rad/s] (Dunkerley): the first
        free-cantilever mode and, with a compliant servo, the beam turning rigidly on the
        servo spring, combined as 1/ω² = 1/ω1² + 1/ω_s²."""
        servo = self.params.servo
        if servo.rigid:
            return self.omega1_rad_s
        inertia = self.cfg.linear_density_kg_m * self.cfg.length_m**3 / 3.0
        w_s2 = servo.stiffness_nm_rad / (inertia + servo.hub_inertia_kg_m2)
        return 1.0 / math.sqrt(1.0 / self.omega1_rad_s**2 + 1.0 / w_s2)

    def _radius(self) -> float:
        """The section's outer radius [m]: the configured diameter, or the solid circle of
        the configured second moment of area."""
        d = getattr(self.cfg.beam, "diameter_m", None)
        if d:
            return 0.5 * float(d)
        second = self.cfg.flexural_rigidity_nm2 / self.cfg.beam.youngs_modulus_pa
        return float((4.0 * second / math.pi) ** 0.25)

    def _section(self) -> dict[str, float]:
        """Per-length section properties of the rod [SI]: EI, ρA, the scaled κGA, EA and
        rotary inertia j."""
        cfg, cp = self.cfg, self.cosserat
        area = math.pi * self.radius_m**2
        E = cfg.beam.youngs_modulus_pa
        G = E / (2.0 * 1.4)
        rho_a = cfg.linear_density_kg_m
        ei = cfg.flexural_rigidity_nm2
        return {
            "area": area,
            "ei": ei,
            "rho_a": rho_a,
            "ga": cp.shear_scale * (27.0 / 28.0) * G * area,
            "ea": cp.axial_scale * E * area,
            "j": rho_a * ei / (E * area) * cp.rotary_inertia_scale,  # ρA r_g², r_g² = I/A
        }

    def damping_coefficients(self) -> tuple[float, float]:
        """(ν [1/s], β [s]) of the Rayleigh damping ζ(ω) = ν/(2ω) + β ω/2 that gives
        ``params.damping.ratio`` at the first free-cantilever mode ω1 and
        ``CosseratParams.high_damping_ratio`` at the second, ω2."""
        z1 = self.params.damping.ratio
        z2 = self.cosserat.high_damping_ratio
        w1, w2 = (float(w) for w in free_cantilever_frequencies(self.cfg, 2))
        # [1/(2ω1), ω1/2; 1/(2ω2), ω2/2] (ν, β) = (ζ1, ζ2)
        det = (w2 / w1 - w1 / w2) / 4.0
        nu = (z1 * w2 / 2.0 - z2 * w1 / 2.0) / det
        beta = (z2 / (2.0 * w1) - z1 / (2.0 * w2)) / det
        if nu < 0.0 or beta < 0.0:
            raise SimulationError(
                f"damping ratios {z1} at ω1 and {z2} at ω2 need a negative Rayleigh term"
            )
        return nu, beta

    def stable_step_s(self) -> float:
        """The position-Verlet stability limit 2/ω_max [s] of the rod's stiffest motion:
        axial waves 2c/Δl, shear against rotary inertia √(κGA/j), bending 4 √(EI/ρA)/Δl²
        bending against rotary inertia 2 √(EI/j)/Δl (j the rotary inertia per length) and
        the object's spring on one element's mass √(k/(ρA Δl))."""
        s = self._section()
        dl = self.element_m
        w_axial = 2.0 * math.sqrt(s["ea"] / s["rho_a"]) / dl
        w_shear = 2.0 * math.sqrt(s["ga"] / s["j"])
        w_bend = 4.0 * math.sqrt(s["ei"] / s["rho_a"]) / dl**2
        w_rot = 2.0 * math.sqrt(s["ei"] / s["j"]) / dl
        w_contact = math.sqrt(self.obj.stiffness_n_per_m / (s["rho_a"] * dl))
        return 2.0 / max(w_axial, w_shear, w_bend, w_rot, w_contact)

    def _build(self, schedule: Schedule, theta0_rad: float) -> BuiltRod:
        """The rod, straight at the absolute angle ``theta0_rad``, with its features."""
        cfg, cp = self.cfg, self.cosserat
        s = self._section()
        n = cp.n_elements
        rod = ea.CosseratRod.straight_rod(
            n,
            np.array([schedule.hub_position[0, 0], schedule.hub_position[1, 0], 0.0]),
            np.array([math.cos(theta0_rad), math.sin(theta0_rad), 0.0]),
            np.array([0.0, 0.0, 1.0]),
            cfg.length_m,
            self.radius_m,
            s["rho_a"] / s["area"],
            youngs_modulus=cfg.beam.youngs_modulus_pa,
            shear_modulus=cfg.beam.youngs_modulus_pa / 2.8,
        )
        # the beam's own EI (any section), the scaled shear, axial and rotary terms
        for a in (0, 1):
            rod.bend_matrix[a, a, :] = s["ei"]
            rod.bend_matrix[a, a, 0] *= 2.0 / 3.0  # clamp at the hub axis
            rod.shear_matrix[a, a, :] = s["ga"]
        rod.shear_matrix[2, 2, :] = s["ea"]
        j = s["j"] * self.element_m
        inertia = rod.mass_second_moment_of_inertia
        inertia[0, 0, :] = j
        inertia[1, 1, :] = j
        inertia[2, 2, :] = 2.0 * j
        servo = self.params.servo
        if not servo.rigid:
            inertia[0, 0, 0] += servo.hub_inertia_kg_m2
        for k in range(n):
            rod.inv_mass_second_moment_of_inertia[..., k] = np.linalg.inv(inertia[..., k])
        hub = Hub(schedule, servo.rigid, servo.stiffness_nm_rad, servo.damping_nms_rad)
        contact = Contact(schedule, self.obj, s["rho_a"] * self.element_m)
        nu, beta = self.damping_coefficients()
        damping = Damping(nu, beta, self.step_s, servo.rigid)
        system = RodSystem()
        system.append(rod)
        system.constrain(rod).using(HubConstraint, constrained_position_idx=(0,), hub=hub)
        system.add_forcing_to(rod).using(
            Loads, gravity_m_s2=self.gravity_m_s2, hub=hub, contact=contact
        )
        system.dampen(rod).using(Damper, damping=damping)
        system.finalize()
        return BuiltRod(system, rod, hub, contact, damping, ea.PositionVerlet())

    def _relax(
        self,
        built: BuiltRod,
        angle_rad: float,
        duration_s: float | None = None,
        from_rad: float | None = None,
    ) -> None:
        """Static relaxation at the absolute hub angle ``angle_rad``: heavy damping
        (critical on the lowest mode, every mode decaying at least as exp(−ω_low t)) for
        ``duration_s`` (default ``relaxation_s`` = 25/ω_low), the clock held at 0. With
        ``from_rad`` the hub turns there from that angle over the first half (a push into
        an object, in small increments)."""
        hub, damping = built.hub, built.damping
        nu = damping.nu_per_s
        damping.set_rate(nu + 2.0 * self.omega_low_rad_s)
        h = self.step_s
        step = built.stepper.step
        n = math.ceil((duration_s or self.relaxation_s) / h)
        start = angle_rad if from_rad is None else from_rad
        ramp = max(1, n // 2)
        for i in range(n):
            a = min(1.0, i / ramp)
            hub.hold_rad = start + (angle_rad - start) * (3 * a * a - 2 * a * a * a)
            step(built.system, 0.0, h)
        hub.hold_rad = None
        damping.set_rate(nu)
        rod = built.rod
        rod.velocity_collection[:] = 0.0
        rod.omega_collection[:] = 0.0

    def _placed(self, angle_rad: float) -> BuiltRod:
        """The rod at rest, sagged, its hub held at the absolute angle ``angle_rad``."""
        schedule = make_schedule(Trajectory.hold(0.0), 0.0, BodyMotion(), 0.0, self.step_s)
        built = self._build(schedule, angle_rad)
        self._relax(built, angle_rad)
        return built

    def object_point_m(self, obstacle: Obstacle, theta_l_rad: float) -> NDArray[np.float64]:
        """Where the object goes: the material point x_c of this rod at rest, sagged, with
        the motor at θ_c (absolute hub angle θl + θ_c) [m, world frame]."""
        built = self._placed(theta_l_rad + obstacle.contact_angle_rad)
        return point_at_m(built.rod, self.element_m, obstacle.contact_point_m)

    def static_grasp(
        self,
        contact_point_m: float,
        push_rad: float,
        attitude_rad: float = 0.0,
        contact_angle_rad: float = math.radians(10.0),
    ) -> dict[str, float]:
        """The held state of a grasp, by this rod's own static relaxation.

        The object is placed as in :meth:`run` (the material point x_c of the sagged rod
        with the motor at θ_c, upper mandible at ``attitude_rad``), then the motor is held
        ``push_rad`` further closed and the rod relaxes (the penalty spring's small
        indentation included).

        Returns
        -------
        dict
            ``gamma1_nm``, ``gamma2_nm`` [N·m], ``contact_force_n`` [N],
            ``contact_arc_length_m`` [m], ``tip_deflection_m`` [m], ``hub_angle_rad``
            (opening angle of the hub) [rad].
        """
        theta_l = attitude_rad - contact_angle_rad
        start = theta_l + contact_angle_rad
        built = self._placed(start)
        built.contact.point = point_at_m(built.rod, self.element_m, contact_point_m)
        built.contact.active = True
        self._relax(built, start - push_rad, self.relaxation_s * 2.0, from_rad=start)
        rod = built.rod
        m = nodal_moments_nm(rod)
        hub = element_angle_rad(rod, 0)
        tip = rod.position_collection[:2, -1] - rod.position_collection[:2, 0]
        return {
            "gamma1_nm": moment_at_nm(m, self.element_m, self.cfg.gauges.x1_m),
            "gamma2_nm": moment_at_nm(m, self.element_m, self.cfg.gauges.x2_m),
            "contact_force_n": built.contact.force,
            "contact_arc_length_m": built.contact.arc,
            "tip_deflection_m": math.cos(hub) * tip[1] - math.sin(hub) * tip[0],
            "hub_angle_rad": hub - theta_l,
        }

    def run(
        self,
        trajectory: Trajectory,
        theta_l_rad: float,
        duration_s: float,
        obstacle: Obstacle | None = None,
    ) -> RawSimulation:
        """Simulate ``duration_s`` seconds from static equilibrium at the initial command.

        Parameters
        ----------
        trajectory : Trajectory
            Commanded (motor-side) opening angle θ_cmd(t).
        theta_l_rad : float
            Lower-mandible attitude θl at time 0 [rad] (the body pitches about it).
        duration_s : float
            Simulated time [s]; rounded up to whole sample periods.
        obstacle : Obstacle or None
            The object (x_c, θ_c), or None for free motion.

        Returns
        -------
        RawSimulation
            As the FE simulator's; ``theta_l_rad`` is the array of θl at the samples;
            ``contact_arc_length_m`` the arc length of the contact point (nan out of it);
            ``contact_force_mean_n`` and ``contact_moment_mean_nm`` the contact force and
            its moment about the hub axis averaged over each sample interval (the truth of
            what a contact puts into the gauges between two samples).
        """
        if not (math.isfinite(duration_s) and duration_s > 0):
            raise SimulationError(f"duration {duration_s} s must be > 0")
        cfg = self.cfg
        L = cfg.length_m
        if obstacle is not None and not (0.0 < obstacle.contact_point_m <= L):
            raise SimulationError(f"x_c = {obstacle.contact_point_m} m must lie in (0, L = {L}] m")
        Ts = cfg.estimator.sample_period_s
        h, k_sub = self.step_s, self.substeps
        n_samples = max(1, math.ceil(duration_s / Ts - 1e-9))
        schedule = make_schedule(trajectory, theta_l_rad, self.body, n_samples * Ts, 0.5 * h)
        point = None if obstacle is None else self.object_point_m(obstacle, theta_l_rad)
        theta0 = theta_l_rad + trajectory.initial_rad
        built = self._build(schedule, theta0)
        self._relax(built, theta0)
        rod, contact = built.rod, built.contact
        if point is not None:
            contact.point = point
            contact.active = True
            contact.apply_forces(rod, 0.0)
            if contact.gap < 0.0:
                raise SimulationError(
                    "the beam starts inside the object (the start is closed past θ_c)"
                )
        dl = self.element_m
        x1, x2 = cfg.gauges.x1_m, cfg.gauges.x2_m
        out = {
            name: np.zeros(n_samples + 1)
            for name in (
                "g1",
                "g2",
                "hub",
                "force",
                "fraction",
                "tip",
                "arc",
                "tl",
                "tm",
                "fmean",
                "mmean",
            )
        }

        def sample(j: int, in_contact: int, force_sum: float, moment_sum: float) -> None:
            m = nodal_moments_nm(rod)
            out["g1"][j] = moment_at_nm(m, dl, x1)
            out["g2"][j] = moment_at_nm(m, dl, x2)
            theta_hub = element_angle_rad(rod, 0)
            i = schedule.index(j * Ts)
            out["tl"][j] = schedule.theta_l[i]
            out["tm"][j] = schedule.theta_cmd[i]
            out["hub"][j] = theta_hub - schedule.theta_l[i]
            tangent = (math.cos(theta_hub), math.sin(theta_hub))
            tip = rod.position_collection[:2, -1] - rod.position_collection[:2, 0]
            out["tip"][j] = tangent[0] * tip[1] - tangent[1] * tip[0]
            out["force"][j] = contact.force
            out["fraction"][j] = in_contact / k_sub
            out["fmean"][j] = force_sum / k_sub
            out["mmean"][j] = moment_sum / k_sub
            out["arc"][j] = contact.arc if contact.force > 0.0 else math.nan

        # the state at time 0 (the relaxed rod's last force evaluation)
        sample(0, 0, contact.force * k_sub, contact.moment * k_sub)
        step, system = built.stepper.step, built.system
        first: float | None = None
        t = 0.0
        gap_prev, t_prev = contact.gap, 0.0
        for j in range(1, n_samples + 1):
            hits = 0
            force_sum = moment_sum = 0.0
            for _ in range(k_sub):
                t = float(step(system, t, h))
                gap = contact.gap
                if contact.force > 0.0:
                    hits += 1
                    force_sum += contact.force
                    moment_sum += contact.moment
                if first is None and gap < 0.0:
                    # the gap is evaluated at the middle of the step: interpolate there
                    t_mid = t - 0.5 * h
                    first = (
                        t_mid
                        if not math.isfinite(gap_prev)
                        else (t_prev + (t_mid - t_prev) * gap_prev / (gap_prev - gap))
                    )
                gap_prev, t_prev = gap, t - 0.5 * h
            if not np.all(np.isfinite(rod.position_collection)):
                raise SimulationError(
                    f"the rod became unstable at t = {t:.4g} s (step {h:.3g} s too long?)"
                )
            sample(j, hits, force_sum, moment_sum)
        t_s = cast("NDArray[np.float64]", np.arange(n_samples + 1) * Ts)
        raw = RawSimulation(
            t_s=t_s,
            gamma1_nm=out["g1"],
            gamma2_nm=out["g2"],
            theta_motor_rad=out["tm"],
            theta_hub_rad=out["hub"],
            theta_l_rad=out["tl"],  # type: ignore[arg-type]
            tip_deflection_m=out["tip"],
            contact_force_n=out["force"],
            contact_fraction=out["fraction"],
            first_contact_time_s=first,
            step_s=h,
            reference_rad=trajectory.final_rad,
        )
        raw.contact_arc_length_m = out["arc"]  # type: ignore[attr-defined]
        raw.contact_force_mean_n = out["fmean"]  # type: ignore[attr-defined]
        raw.contact_moment_mean_nm = out["mmean"]  # type: ignore[attr-defined]
        raw.n_elements = self.cosserat.n_elements  # type: ignore[attr-defined]
        return raw


__all__ = [
    "OBJECT_FRAMES",
    "RIGID_OBJECT_STIFFNESS_N_PER_M",
    "BodyMotion",
    "CosseratBeak",
    "CosseratParams",
    "ObjectModel",
    "element_angle_rad",
    "moment_at_nm",
    "nodal_moments_nm",
    "point_at_m",
]
