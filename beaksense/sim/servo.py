"""Servo model and commanded motor-angle trajectories (DESIGN §3, issue 3 item 2).

The beak's motor is position controlled. Its *motor side* (the geared output as seen by
the encoder) follows the commanded opening angle θ_cmd(t) exactly; the hub that carries
the beam is connected to it through the servo's output stiffness k_s and damping c_s
(motor + gearbox + position loop, lumped)::

    J_hub φ̈ = k_s (θ_cmd − φ) + c_s (θ̇_cmd − φ̇) − (moment of the beam on the hub).

DESIGN §3: k_s ≈ 0.6 N·m/rad reproduces the paper's Table II forces with a 10° push
(0.46–0.73 N·m/rad across the table). The ideal rigid servo (``rigid=True``) imposes
φ = θ_cmd. The encoder reads the motor-side angle θ_cmd, quantised to 2π/(counts · n)
when encoder quantisation is on (:mod:`beaksense.sim.sensors`).

Defaults and why
----------------
* ``stiffness_nm_rad = 0.6`` (DESIGN §3).
* ``damping_nms_rad = 0.01``: with the beam's rigid inertia ρL³/3 = 1.65e-4 kg·m² this
  gives the hub-on-spring mode (≈ 60 rad/s) a damping ratio of about 0.5, the order of a
  tuned position loop.
* ``hub_inertia_kg_m2 = 2e-6``: output shaft and clamp; the reflected motor inertia is on
  the motor side, which the position loop drives along the command.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from beaksense.sim.fem import SimulationError


@dataclass(frozen=True)
class ServoParams:
    """Servo between the commanded motor angle and the hub.

    Attributes
    ----------
    rigid : bool
        Ideal servo: the hub angle equals the command (default False).
    stiffness_nm_rad : float
        Output stiffness k_s [N·m/rad] (default 0.6, DESIGN §3).
    damping_nms_rad : float
        Output damping c_s [N·m·s/rad] (default 0.01).
    hub_inertia_kg_m2 : float
        Inertia of the hub and clamp about the joint [kg·m²] (default 2e-6).
    """

    rigid: bool = False
    stiffness_nm_rad: float = 0.6
    damping_nms_rad: float = 0.01
    hub_inertia_kg_m2: float = 2e-6

    def __post_init__(self) -> None:
        for name in ("stiffness_nm_rad", "hub_inertia_kg_m2"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise SimulationError(f"ServoParams.{name} = {value} must be > 0")
        if not (math.isfinite(self.damping_nms_rad) and self.damping_nms_rad >= 0):
            raise SimulationError(
                f"ServoParams.damping_nms_rad = {self.damping_nms_rad} must be >= 0"
            )


@dataclass(frozen=True)
class MinimumJerkSegment:
    """Quintic (minimum-jerk) move from ``start_rad`` to ``end_rad``.

    θ(τ) = θ0 + Δ (10 τ³ − 15 τ⁴ + 6 τ⁵), τ = (t − t0)/T: zero rate and acceleration at
    both ends; peak rate 1.875 Δ/T.
    """

    start_time_s: float
    duration_s: float
    start_rad: float
    end_rad: float

    @property
    def end_time_s(self) -> float:
        """t0 + T [s]."""
        return self.start_time_s + self.duration_s


class Trajectory:
    """Commanded opening angle θ_cmd(t): holds joined by minimum-jerk moves.

    Parameters
    ----------
    initial_rad : float
        θ_cmd before the first move.
    segments : sequence of MinimumJerkSegment
        Non-overlapping, in time order; each starts where the previous one ended.
    """

    def __init__(self, initial_rad: float, segments: Sequence[MinimumJerkSegment] = ()) -> None:
        self.initial_rad = float(initial_rad)
        self.segments = tuple(segments)
        angle, t_prev = self.initial_rad, -math.inf
        for seg in self.segments:
            if seg.duration_s <= 0 or not math.isfinite(seg.duration_s):
                raise SimulationError(f"trajectory segment duration {seg.duration_s} s must be > 0")
            if seg.start_time_s < t_prev:
                raise SimulationError("trajectory segments overlap or are out of time order")
            if not math.isclose(seg.start_rad, angle, abs_tol=1e-12):
                raise SimulationError(
                    f"trajectory segment starts at {seg.start_rad} rad, previous angle {angle} rad"
                )
            angle, t_prev = seg.end_rad, seg.end_time_s

    @classmethod
    def hold(cls, angle_rad: float) -> Trajectory:
        """A constant command."""
        return cls(angle_rad)

    @classmethod
    def move(
        cls, start_rad: float, end_rad: float, start_time_s: float, peak_rate_rad_s: float
    ) -> Trajectory:
        """Hold ``start_rad``, then one minimum-jerk move to ``end_rad`` at the given peak rate."""
        if not (peak_rate_rad_s > 0 and math.isfinite(peak_rate_rad_s)):
            raise SimulationError(f"peak rate {peak_rate_rad_s} rad/s must be > 0")
        delta = abs(end_rad - start_rad)
        if delta == 0:
            return cls(start_rad)
        duration = 1.875 * delta / peak_rate_rad_s
        return cls(start_rad, [MinimumJerkSegment(start_time_s, duration, start_rad, end_rad)])

    @property
    def end_time_s(self) -> float:
        """Time of the end of the last move (0 for a pure hold)."""
        return self.segments[-1].end_time_s if self.segments else 0.0

    @property
    def final_rad(self) -> float:
        """θ_cmd after the last move."""
        return self.segments[-1].end_rad if self.segments else self.initial_rad

    def min_rad(self) -> float:
        """Smallest commanded angle (moves are monotone)."""
        values = [self.initial_rad, *(s.end_rad for s in self.segments)]
        return min(values)

    def evaluate(self, t_s: ArrayLike) -> tuple[NDArray[np.float64], ...]:
        """(θ, θ̇, θ̈) [rad, rad/s, rad/s²] at the times ``t_s`` (vectorised)."""
        t = np.asarray(t_s, dtype=float)
        theta = np.full(t.shape, self.initial_rad)
        rate = np.zeros(t.shape)
        acc = np.zeros(t.shape)
        for seg in self.segments:
            T, d = seg.duration_s, seg.end_rad - seg.start_rad
            tau = np.clip((t - seg.start_time_s) / T, 0.0, 1.0)
            inside = (t > seg.start_time_s) & (t < seg.end_time_s)
            after = t >= seg.end_time_s
            pos = seg.start_rad + d * tau**3 * (10 - 15 * tau + 6 * tau**2)
            vel = d / T * 30 * tau**2 * (1 - tau) ** 2
            ac = d / T**2 * 60 * tau * (1 - tau) * (1 - 2 * tau)
            theta = np.where(inside, pos, np.where(after, seg.end_rad, theta))
            rate = np.where(inside, vel, rate)
            acc = np.where(inside, ac, acc)
        return theta, rate, acc


__all__ = ["MinimumJerkSegment", "ServoParams", "Trajectory"]
