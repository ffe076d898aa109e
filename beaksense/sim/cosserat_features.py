"""The beak's parts in PyElastica: hub and servo, object contact, damping, the gauges.

The features that :class:`beaksense.sim.cosserat.CosseratBeak` attaches to PyElastica's
Cosserat rod (the physics is in the docstring of :mod:`beaksense.sim.cosserat`): the
commanded schedule of the hub and body, the hub's constraint and servo, the unilateral
spring-damper contact, the Rayleigh-form damping, and the readouts of the rod's moments.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from numpy.typing import NDArray

from beaksense.extras import require
from beaksense.sim.cosserat_scene import BodyMotion, ObjectModel
from beaksense.sim.servo import Trajectory

if TYPE_CHECKING:  # the classes below derive from PyElastica's
    import elastica as ea
else:
    ea = require("elastica", "the PyElastica engine")
numba = require("numba", "the PyElastica engine")


def _rotation(theta: float) -> NDArray[np.float64]:
    """The directors (rows d1 = z, d2 = d3 × d1, d3 = tangent) of an element at angle θ."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[0.0, 0.0, 1.0], [s, -c, 0.0], [c, s, 0.0]])


@dataclass
class Schedule:
    """Motions of hub and body on the time grid of half steps (θ_cmd, body pitch, pivot)."""

    half_step_s: float
    theta_cmd: NDArray[np.float64]
    theta_cmd_rate: NDArray[np.float64]
    theta_l: NDArray[np.float64]
    theta_l_rate: NDArray[np.float64]
    hub_position: NDArray[np.float64]  # (2, n): the hub axis in the world [m]
    hub_velocity: NDArray[np.float64]

    def index(self, time_s: float) -> int:
        i = round(time_s / self.half_step_s)
        return min(max(i, 0), self.theta_cmd.size - 1)


def make_schedule(
    trajectory: Trajectory,
    theta_l0: float,
    body: BodyMotion,
    duration_s: float,
    half_step_s: float,
) -> Schedule:
    n = math.ceil(duration_s / half_step_s) + 3
    t = cast("NDArray[np.float64]", np.arange(n) * half_step_s)
    th, thd, _ = trajectory.evaluate(t)
    dl, dld, _ = body.pitch(t)
    theta_l = theta_l0 + dl
    # the hub axis sits pivot_distance_m ahead of the pivot along the lower mandible
    r = body.pivot_distance_m
    pos = np.vstack(
        (r * (np.cos(theta_l) - math.cos(theta_l0)), r * (np.sin(theta_l) - math.sin(theta_l0)))
    )
    vel = np.vstack((-r * np.sin(theta_l) * dld, r * np.cos(theta_l) * dld))
    return Schedule(half_step_s, th, thd, theta_l, dld, pos, vel)


class Hub:
    """Node 0 on the hub axis; the first element's angle prescribed (rigid servo) or driven
    by the servo spring and damper (compliant servo)."""

    def __init__(self, schedule: Schedule, rigid: bool, stiffness: float, damping: float):
        self.schedule = schedule
        self.rigid = rigid
        self.k_s, self.c_s = stiffness, damping
        self.hold_rad: float | None = None  # a fixed absolute angle (static relaxation)

    def target(self, i: int) -> tuple[float, float]:
        """The servo's target absolute angle θl + θ_cmd and its rate at grid index ``i``."""
        if self.hold_rad is not None:
            return self.hold_rad, 0.0
        s = self.schedule
        return s.theta_l[i] + s.theta_cmd[i], s.theta_l_rate[i] + s.theta_cmd_rate[i]

    def constrain_values(self, rod: Any, time: float) -> None:
        i = self.schedule.index(time)
        x = rod.position_collection
        x[0, 0] = self.schedule.hub_position[0, i]
        x[1, 0] = self.schedule.hub_position[1, i]
        x[2, 0] = 0.0
        if self.rigid:
            rod.director_collection[..., 0] = _rotation(self.target(i)[0])

    def constrain_rates(self, rod: Any, time: float) -> None:
        i = self.schedule.index(time)
        v = rod.velocity_collection
        v[0, 0] = self.schedule.hub_velocity[0, i]
        v[1, 0] = self.schedule.hub_velocity[1, i]
        v[2, 0] = 0.0
        if self.rigid:
            rod.omega_collection[:, 0] = (self.target(i)[1], 0.0, 0.0)

    def apply_torques(self, rod: Any, time: float) -> None:
        """The compliant servo's torque on the first element, about the plane's normal."""
        if self.rigid:
            return
        target, rate = self.target(self.schedule.index(time))
        error = target - element_angle_rad(rod, 0)
        rod.external_torques[0, 0] += self.k_s * error + self.c_s * (
            rate - rod.omega_collection[0, 0]
        )


def element_angle_rad(rod: Any, k: int) -> float:
    """Absolute angle of element ``k``'s tangent d3 in the plane [rad]."""
    d3 = rod.director_collection[2, :, k]
    return math.atan2(d3[1], d3[0])


class Contact:
    """The object: a unilateral spring-damper at the point P along the normal of the centre
    line's closest segment (frictionless); it keeps the state of its last evaluation."""

    def __init__(self, schedule: Schedule, obj: ObjectModel, element_mass_kg: float) -> None:
        self.schedule = schedule
        self.k = obj.stiffness_n_per_m
        self.c = 2.0 * obj.damping_ratio * math.sqrt(obj.stiffness_n_per_m * element_mass_kg)
        self.frame = obj.frame
        self.point = np.zeros(2)  # P at time 0 [m]
        self.active = False
        self.force = 0.0  # [N], last evaluation
        self.arc = math.nan  # arc length of the closest point [m]
        self.gap = math.inf  # signed distance beam − object along the normal [m]
        self.moment = 0.0  # the force's moment about the hub axis [N·m]

    def current_point(self, i: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """P and its velocity at grid index ``i`` [m, m/s]."""
        if self.frame == "world":
            return self.point, np.zeros(2)
        s = self.schedule
        a = s.theta_l[i] - s.theta_l[0]
        c, sn = math.cos(a), math.sin(a)
        hub = s.hub_position[:, i]
        rel = self.point - s.hub_position[:, 0]
        p = hub + np.array([c * rel[0] - sn * rel[1], sn * rel[0] + c * rel[1]])
        w = s.theta_l_rate[i]
        v = s.hub_velocity[:, i] + w * np.array([-(p[1] - hub[1]), p[0] - hub[0]])
        return p, v

    def apply_forces(self, rod: Any, time: float) -> None:
        if not self.active:
            self.force, self.gap = 0.0, math.inf
            return
        p, vp = self.current_point(self.schedule.index(time))
        self.force, self.gap, self.arc, self.moment = _contact_kernel(
            rod.position_collection,
            rod.velocity_collection,
            rod.external_forces,
            float(rod.rest_lengths[0]),
            p[0],
            p[1],
            vp[0],
            vp[1],
            self.k,
            self.c,
        )


@numba.njit(cache=True)
def _contact_kernel(
    x: NDArray[np.float64],
    v: NDArray[np.float64],
    f: NDArray[np.float64],
    element_m: float,
    px: float,
    py: float,
    vpx: float,
    vpy: float,
    k: float,
    c: float,
) -> tuple[float, float, float, float]:
    """The object's force on the rod (added to ``f``): (force [N], gap [m], arc [m], its
    moment about node 0 [N·m]).

    The closest segment of the centre line to P; the gap is the signed distance along its
    normal (the beam's upper side, towards which the object pushes); the force
    k·(−gap) − c·(rate of the gap), if positive, is shared by the segment's two nodes."""
    n = x.shape[1] - 1
    best, kb, ub = math.inf, 0, 0.0
    for j in range(n):
        ex = x[0, j + 1] - x[0, j]
        ey = x[1, j + 1] - x[1, j]
        u = ((px - x[0, j]) * ex + (py - x[1, j]) * ey) / (ex * ex + ey * ey)
        u = min(max(u, 0.0), 1.0)
        dx = x[0, j] + u * ex - px
        dy = x[1, j] + u * ey - py
        d2 = dx * dx + dy * dy
        if d2 < best:
            best, kb, ub = d2, j, u
    ex = x[0, kb + 1] - x[0, kb]
    ey = x[1, kb + 1] - x[1, kb]
    length = math.sqrt(ex * ex + ey * ey)
    nx, ny = -ey / length, ex / length
    dx = x[0, kb] + ub * ex - px
    dy = x[1, kb] + ub * ey - py
    gap = dx * nx + dy * ny
    arc = (kb + ub) * element_m
    if gap >= 0.0:
        return 0.0, gap, arc, 0.0
    vx = (1.0 - ub) * v[0, kb] + ub * v[0, kb + 1] - vpx
    vy = (1.0 - ub) * v[1, kb] + ub * v[1, kb + 1] - vpy
    force = -k * gap - c * (vx * nx + vy * ny)
    if force <= 0.0:
        return 0.0, gap, arc, 0.0
    f[0, kb] += (1.0 - ub) * force * nx
    f[1, kb] += (1.0 - ub) * force * ny
    f[0, kb + 1] += ub * force * nx
    f[1, kb + 1] += ub * force * ny
    rx = x[0, kb] + ub * ex - x[0, 0]
    ry = x[1, kb] + ub * ey - x[1, 0]
    return force, gap, arc, force * (rx * ny - ry * nx)


class Damping:
    """Structural damping, Rayleigh in form: ζ(ω) = ν/(2ω) + β ω/2.

    * ν: the velocities relative to the hub's rigid motion decay as exp(−ν Δt) every step
      (mass-proportional; a rigid motion of the beak is not damped);
    * β: Kelvin–Voigt bending damping, a couple β EI κ̇ at every Voronoi point with the
      curvature rate κ̇ = (ω_{j+1} − ω_j)/l_j of the elements' rates about the plane's
      normal, integrated implicitly (backward Euler: one tridiagonal solve per step), so
      that it is stable at any step and damps the element-scale motions strongly.
    """

    def __init__(self, nu_per_s: float, beta_s: float, step_s: float, rigid_hub: bool) -> None:
        self.step_s = step_s
        self.beta_s = beta_s
        self.rigid_hub = rigid_hub
        self.set_rate(nu_per_s)

    def set_rate(self, nu_per_s: float) -> None:
        """ν [1/s]."""
        self.nu_per_s = nu_per_s
        self.factor = 1.0 - math.exp(-nu_per_s * self.step_s)

    def dampen_rates(self, rod: Any, time: float) -> None:
        _damping_kernel(
            rod.position_collection,
            rod.velocity_collection,
            rod.omega_collection,
            rod.mass_second_moment_of_inertia,
            rod.bend_matrix,
            rod.rest_voronoi_lengths,
            self.factor,
            self.beta_s * self.step_s,
            self.rigid_hub,
        )


@numba.njit(cache=True)
def _damping_kernel(
    x: NDArray[np.float64],
    v: NDArray[np.float64],
    om: NDArray[np.float64],
    inertia: NDArray[np.float64],
    bend: NDArray[np.float64],
    voronoi: NDArray[np.float64],
    f: float,
    beta_dt: float,
    rigid_hub: bool,
) -> None:
    """One step of :class:`Damping`: remove the fraction ``f`` of every velocity relative
    to the hub's rigid motion, then the implicit Kelvin–Voigt step on the rates ω_z,
    (J/Δt + β Dᵀ W D) ω⁺ = J/Δt ω with W = EI/l at the Voronoi points (ω_0 held if the hub
    is prescribed)."""
    w = om[0, 0]
    x0, y0 = x[0, 0], x[1, 0]
    v0x, v0y = v[0, 0], v[1, 0]
    for i in range(x.shape[1]):
        vx = v[0, i] - (v0x - w * (x[1, i] - y0))
        vy = v[1, i] - (v0y + w * (x[0, i] - x0))
        v[0, i] -= f * vx
        v[1, i] -= f * vy
        v[2, i] -= f * v[2, i]
    n = om.shape[1]
    for k in range(n):
        if k > 0:
            om[0, k] -= f * (om[0, k] - w)
        om[1, k] -= f * om[1, k]
        om[2, k] -= f * om[2, k]
    if beta_dt <= 0.0:
        return
    # tridiagonal system on ω_z of the free elements (Thomas algorithm)
    first = 1 if rigid_hub else 0
    m = n - first
    diag = np.empty(m)
    upper = np.empty(m)
    rhs = np.empty(m)
    for i in range(m):
        k = first + i
        diag[i] = inertia[0, 0, k]
        rhs[i] = inertia[0, 0, k] * om[0, k]
        upper[i] = 0.0
    for j in range(n - 1):  # Voronoi j couples elements j and j + 1
        c = beta_dt * bend[0, 0, j] / voronoi[j]
        a, b = j - first, j + 1 - first
        if a >= 0:
            diag[a] += c
            upper[a] = -c
        else:  # the prescribed hub element: its rate goes to the right-hand side
            rhs[b] += c * om[0, j]
        diag[b] += c
    # forward elimination (the matrix is symmetric: lower = upper)
    for i in range(1, m):
        r = upper[i - 1] / diag[i - 1]
        diag[i] -= r * upper[i - 1]
        rhs[i] -= r * rhs[i - 1]
    sol = rhs[m - 1] / diag[m - 1]
    om[0, first + m - 1] = sol
    for i in range(m - 2, -1, -1):
        sol = (rhs[i] - upper[i] * sol) / diag[i]
        om[0, first + i] = sol


# --- thin PyElastica wrappers: PyElastica builds them, our objects hold the state ----------


class HubConstraint(ea.ConstraintBase):
    def __init__(self, *args: Any, hub: Hub, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.hub = hub

    def constrain_values(self, system: Any, time: Any) -> None:
        self.hub.constrain_values(system, float(time))

    def constrain_rates(self, system: Any, time: Any) -> None:
        self.hub.constrain_rates(system, float(time))


class Loads(ea.NoForces):
    def __init__(self, gravity_m_s2: float, hub: Hub, contact: Contact) -> None:
        super().__init__()
        self.g, self.hub, self.contact = gravity_m_s2, hub, contact

    def apply_forces(self, system: Any, time: Any = 0.0) -> None:
        system.external_forces[1] -= self.g * system.mass
        self.contact.apply_forces(system, float(time))

    def apply_torques(self, system: Any, time: Any = 0.0) -> None:
        self.hub.apply_torques(system, float(time))


class Damper(ea.DamperBase):
    def __init__(self, *args: Any, damping: Damping, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.damping = damping

    def dampen_rates(self, system: Any, time: Any) -> None:
        self.damping.dampen_rates(system, float(time))


class RodSystem(ea.BaseSystemCollection, ea.Constraints, ea.Forcing, ea.Damping):
    pass


@dataclass
class BuiltRod:
    """One assembled PyElastica system and our features on it."""

    system: Any
    rod: Any
    hub: Hub
    contact: Contact
    damping: Damping
    stepper: Any


def nodal_moments_nm(rod: Any) -> NDArray[np.float64]:
    """The bending moment Γ at the rod's nodes [N·m], positive when the beam is pushed up
    (module docstring): EI κ at the Voronoi points (node j + 1 for Voronoi j), at node 0
    that of node 1 plus the lever of the first element's internal force, 0 at the tip.

    It uses the internal couple and stress of the rod's last force evaluation."""
    n = rod.n_elems
    m = np.zeros(n + 1)
    m[1:n] = rod.internal_couple[0]
    # the force element 0 carries, in the world: Qᵀ n / e
    q0 = rod.director_collection[..., 0]
    force = q0.T @ rod.internal_stress[:, 0] / rod.dilatation[0]
    lever = rod.position_collection[:2, 1] - rod.position_collection[:2, 0]
    m[0] = m[1] + (lever[0] * force[1] - lever[1] * force[0])
    return m


def moment_at_nm(moments_nm: NDArray[np.float64], element_m: float, x_m: float) -> float:
    """Γ at arc length ``x_m``, linear between the nodal values ``moments_nm`` [N·m]."""
    u = x_m / element_m
    k = min(int(u), moments_nm.size - 2)
    a = u - k
    return float((1.0 - a) * moments_nm[k] + a * moments_nm[k + 1])


def point_at_m(rod: Any, element_m: float, s_m: float) -> NDArray[np.float64]:
    """The centre line's position at arc length ``s_m`` (linear between nodes) [m]."""
    x = rod.position_collection
    u = s_m / element_m
    k = min(int(u), x.shape[1] - 2)
    a = u - k
    return (1.0 - a) * x[:2, k] + a * x[:2, k + 1]


__all__ = [
    "BuiltRod",
    "Contact",
    "Damper",
    "Damping",
    "Hub",
    "HubConstraint",
    "Loads",
    "RodSystem",
    "Schedule",
    "element_angle_rad",
    "make_schedule",
    "moment_at_nm",
    "nodal_moments_nm",
    "point_at_m",
]
