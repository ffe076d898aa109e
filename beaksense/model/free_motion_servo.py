"""The free-motion model of both gauges with the servo that drives the hub: the servo as the
model sees it (:class:`ServoModel`, rigid or a spring and damper) and the continuous system
of every gauge's moment at once (:func:`free_motion_system`), with a body that pitches
about a pivot behind the hub; the observer is designed on it.

The modal constants are those of :class:`beaksense.model.free_motion.FreeMotionModel`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import cast

import numpy as np
from numpy.typing import NDArray

from beaksense.config import SensorConfig
from beaksense.model.free_motion import free_motion_model


@dataclass(frozen=True)
class ServoModel:
    """The servo that drives the hub, as the free-motion model sees it.

    A rigid servo (``stiffness_nm_rad = inf``) holds the hub at the commanded absolute angle
    θt = θm + θl. A compliant one is a spring and damper between the command and the hub,
    J φ̈ = k (θt − φ) + c (θ̇t − φ̇) + Γ1 (φ the hub's absolute angle, Γ1 the beam's base
    moment on it): the hub sags under the beam's weight by Γ1/k and rings with the beam.

    Attributes
    ----------
    stiffness_nm_rad : float
        k [N·m/rad] (``inf``: rigid).
    damping_nms_rad : float
        c [N·m·s/rad].
    hub_inertia_kg_m2 : float
        J [kg·m²] of the hub and clamp.
    rate_filter_rad_s : float
        Bandwidth of the state-variable filter that gives the damper θ̇t [rad/s].
    """

    stiffness_nm_rad: float = math.inf
    damping_nms_rad: float = 0.0
    hub_inertia_kg_m2: float = 0.0
    rate_filter_rad_s: float = 1000.0

    @property
    def rigid(self) -> bool:
        """The hub follows the command exactly."""
        return not math.isfinite(self.stiffness_nm_rad)

    @classmethod
    def from_config(cls, cfg: SensorConfig) -> ServoModel:
        """The servo of ``cfg``'s ``[estimator]`` keys: rigid when
        ``servo_compliance_rad_per_nm`` is 0."""
        est = cfg.estimator
        compliance = est.servo_compliance_rad_per_nm
        if compliance <= 0.0:
            return cls()
        return cls(
            stiffness_nm_rad=1.0 / compliance,
            damping_nms_rad=est.servo_damping_nms_per_rad,
            hub_inertia_kg_m2=est.hub_inertia_kg_m2,
            rate_filter_rad_s=est.observer_filter_rad_s,
        )


def free_motion_system(
    cfg: SensorConfig, positions_m: tuple[float, ...] | None = None
) -> tuple[NDArray[np.float64], ...]:
    """The free-motion model of every gauge at once, with the servo of ``cfg``.

    Returns the continuous system (A, B, C, D) whose inputs are the commanded absolute
    angle θt = θm + θl, g cos θu and the body's attitude θl, and whose outputs are the
    moments Γ^p at ``positions_m`` (default: both gauges), sharing one state. θl enters only
    through a body that pitches about a pivot behind the hub (``body_pivot_m`` > 0: two more
    states, :func:`_with_pivot`).

    * Rigid servo (``servo_compliance_rad_per_nm = 0``): θu = θt and the states are those of
      :meth:`FreeMotionModel.continuous_state_space` (θ_f, θ̇_f, m, ṁ), its acceleration
      filter at ``observer_filter_rad_s``.
    * Compliant servo (:class:`ServoModel`): the hub angle φ is a state. With q₁ = −P₁φ + m
      the first mode obeys m̈ + 2ζω ṁ + ω² m = ω² P₁ φ + 2ζω P₁ φ̇ − G₁ g cos θu; the base
      moment is Γ1 = −(A(0) − P₁²) φ̈ + M₀ with M₀ = P₁ (2ζω ṁ + ω² m) − ω² P₁² φ
      − 2ζω P₁² φ̇ − (B(0) − P₁G₁) g cos θu (the model's output at the clamp with φ for θu),
      and the hub equation J φ̈ = k (θt − φ) + c (θ̇_f − φ̇) + Γ1 gives
      (J + A(0) − P₁²) φ̈ = k (θt − φ) + c (θ̇_f − φ̇) + M₀, θ̇_f the command's rate from a
      critically damped filter of bandwidth ``observer_filter_rad_s``. States
      (θ_f, θ̇_f, φ, φ̇, m, ṁ); the moment at x is −(A(x) − R₁P₁) φ̈ + (R₁/P₁)(modal part)
      − (B(x) − R₁G₁) g cos θu. At rest φ = θt + Γ1/k: the static sag.
    """
    xs = (cfg.gauges.x1_m, cfg.gauges.x2_m) if positions_m is None else tuple(positions_m)
    A, B, C, D = _servo_system(cfg, xs)
    return _with_pivot(A, B, C, D, cfg.estimator.body_pivot_m, cfg.estimator.observer_filter_rad_s)


def _with_pivot(
    A: NDArray[np.float64],
    B: NDArray[np.float64],
    C: NDArray[np.float64],
    D: NDArray[np.float64],
    pivot_m: float,
    filter_rad_s: float,
) -> tuple[NDArray[np.float64], ...]:
    """Add the third input θl: a body pitching about a pivot ``pivot_m`` behind the hub
    moves the hub with the acceleration p θ̈l across the lower mandible, a transverse load
    on the beam that adds to g cos θu (its component across the upper mandible, p θ̈l cos θm,
    taken with cos θm ≈ 1: within 13 % over a 30° opening). θ̈l comes from a critically
    damped filter of θl with bandwidth ``filter_rad_s`` (two more states). Without a pivot
    the third input is there and unused."""
    n, m = A.shape[0], B.shape[1]
    if pivot_m <= 0.0:
        return A, np.hstack((B, np.zeros((n, 1)))), C, np.hstack((D, np.zeros((C.shape[0], 1))))
    w = filter_rad_s
    A2 = np.zeros((n + 2, n + 2))
    B2 = np.zeros((n + 2, m + 1))
    A2[:n, :n], B2[:n, :m] = A, B
    # θ̈l_f = w² (θl − θl_f) − 2 w θ̇l_f; states n (θl_f) and n + 1 (θ̇l_f)
    A2[n, n + 1] = 1.0
    A2[n + 1, n], A2[n + 1, n + 1], B2[n + 1, m] = -(w**2), -2.0 * w, w**2
    # a_p = p θ̈l_f enters wherever g cos θu does (column 1 of B and D)
    row = pivot_m * np.array([-(w**2), -2.0 * w])
    A2[:n, n:] += np.outer(B[:, 1], row)
    B2[:n, m] = B[:, 1] * pivot_m * w**2
    C2 = np.hstack((C, np.outer(D[:, 1], row)))
    D2 = np.hstack((D, (D[:, 1] * pivot_m * w**2)[:, None]))
    return A2, B2, C2, D2


def _servo_system(cfg: SensorConfig, xs: tuple[float, ...]) -> tuple[NDArray[np.float64], ...]:
    """(A, B, C, D) of the beam and the servo, inputs (θt, g cos θu), outputs at ``xs``."""
    wf = cfg.estimator.observer_filter_rad_s
    models = [
        dataclasses.replace(free_motion_model(cfg, position_m=x), accel_filter_rad_s=wf) for x in xs
    ]
    servo = ServoModel.from_config(cfg)
    if servo.rigid:
        systems = [m.continuous_state_space() for m in models]
        A, B = systems[0][0], systems[0][1]
        C = np.vstack([s[2] for s in systems])
        D = np.vstack([s[3] for s in systems])
        return A, B, C, D
    base = models[0] if xs[0] == 0.0 else free_motion_model(cfg)
    w, z = base.omega1_rad_s, base.damping_ratio
    p1, g1 = base.p1, base.g1
    wa = servo.rate_filter_rad_s
    k, c = servo.stiffness_nm_rad, servo.damping_nms_rad
    j_eff = servo.hub_inertia_kg_m2 + base.rigid_inertia_kg_m2 - base.mode_inertia_kg_m2
    # the modal part of the moment at the clamp, on (θ_f, θ̇_f, φ, φ̇, m, ṁ)
    modal = np.array([0.0, 0.0, -(w**2) * p1**2, -2.0 * z * w * p1**2, p1 * w**2, 2.0 * z * w * p1])
    # φ̈ = (k (θt − φ) + c (θ̇_f − φ̇) + M₀)/J_eff on states and inputs (θt, g cos θu)
    phi_dd_x = (np.array([0.0, c, -k, -c, 0.0, 0.0]) + modal) / j_eff
    phi_dd_u = np.array([k, -(base.gravity_arm_kg - p1 * g1)]) / j_eff
    A = np.zeros((6, 6))
    B = np.zeros((6, 2))
    A[0, 1] = 1.0  # θ̇_f
    A[1] = [-(wa**2), -2.0 * wa, 0.0, 0.0, 0.0, 0.0]  # θ̈_f = wa² (θt − θ_f) − 2 wa θ̇_f
    B[1] = [wa**2, 0.0]
    A[2, 3] = 1.0
    A[3], B[3] = phi_dd_x, phi_dd_u
    A[4, 5] = 1.0
    A[5] = [0.0, 0.0, w**2 * p1, 2.0 * z * w * p1, -(w**2), -2.0 * z * w]
    B[5] = [0.0, -g1]
    C = np.zeros((len(xs), 6))
    D = np.zeros((len(xs), 2))
    for i, m in enumerate(models):
        r1 = cast(float, m.r1)  # set by FreeMotionModel.__post_init__
        share = r1 / p1
        j_flex = m.rigid_inertia_kg_m2 - m.mode_inertia_kg_m2
        C[i] = -j_flex * phi_dd_x + share * modal
        D[i] = -j_flex * phi_dd_u + np.array([0.0, -(m.gravity_arm_kg - r1 * g1)])
    return A, B, C, D


__all__ = ["ServoModel", "free_motion_system"]
