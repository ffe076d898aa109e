"""Servo model and commanded motor-angle trajectories.

The beak's motor is position controlled. Its *motor side* (the geared output as seen by
the encoder) follows the commanded opening angle θ_cmd(t) exactly; the hub that carries
the beam is connected to it through the servo's output stiffness k_s and damping c_s
(motor + gearbox + position loop, lumped)::

    J_hub φ̈ = k_s (θ_cmd − φ) + c_s (θ̇_cmd − φ̇) − (moment of the beam on the hub).

k_s ≈ 0.6 N·m/rad reproduces the paper's Table II forces with a 10° push
(0.46–0.73 N·m/rad across the table; docs/theory.md §7). The ideal rigid servo
(``rigid=True``) imposes φ = θ_cmd. The encoder reads the motor-side angle θ_cmd,
quantised to 2π/(counts · n) when encoder quantisation is on (:mod:`beaksense.sim.sensors`).

Defaults and why
----------------
* ``stiffness_nm_rad = 0.6``: the stiffness Table II implies (docs/theory.md §7).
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

from beaksense.errors import SimulationError


@dataclass(frozen=True)
class ServoParams:
    """Servo between the commanded motor angle and the hub.

    Attributes
    ----------
    rigid : bool
        Ideal servo: the hub angle equals the command (default False).
    stiffness_nm_rad : float
        Output stiffness k_s [N·m/rad] (default 0.6, docs/theory.md §7).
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
class QuinticSegment:
    """Quintic move between two (angle, rate) states with zero acceleration at both ends.

    θ(τ) = θ0 + ω0 T τ + c3 τ³ + c4 τ⁴ + c5 τ⁵, τ = (t − t0)/T. With both rates zero it
    is the minimum-jerk move θ0 + Δ (10 τ³ − 15 τ⁴ + 6 τ⁵) (peak rate 1.875 Δ/T); with
    both rates equal to Δ/T it is a constant-rate cruise; from rest to ω (or ω to rest)
    over T = 2Δ/ω its rate is a cubic smoothstep (peak acceleration 1.5 ω/T).
    """

    start_time_s: float
    duration_s: float
    start_rad: float
    end_rad: float
    start_rate_rad_s: float = 0.0
    end_rate_rad_s: float = 0.0

    @property
    def end_time_s(self) -> float:
        """t0 + T [s]."""
        return self.start_time_s + self.duration_s

    def coefficients(self) -> tuple[float, float, float]:
        """(c3, c4, c5) of the quintic in τ."""
        T = self.duration_s
        a = self.end_rad - self.start_rad - self.start_rate_rad_s * T
        b = (self.end_rate_rad_s - self.start_rate_rad_s) * T
        # c3 + c4 + c5 = a; 3c3 + 4c4 + 5c5 = b; 6c3 + 12c4 + 20c5 = 0
        c3 = 10 * a - 4 * b
        c4 = -15 * a + 7 * b
        c5 = 6 * a - 3 * b
        return c3, c4, c5


class Trajectory:
    """Commanded opening angle θ_cmd(t): holds joined by quintic segments.

    Parameters
    ----------
    initial_rad : float
        θ_cmd before the first segment.
    segments : sequence of QuinticSegment
        In time order, each starting at the angle and rate where the previous one ended
        (gaps between segments are holds, allowed only at zero rate).
    """

    def __init__(self, initial_rad: float, segments: Sequence[QuinticSegment] = ()) -> None:
        self.initial_rad = float(initial_rad)
        self.segments = tuple(segments)
        angle, rate, t_prev = self.initial_rad, 0.0, -math.inf
        for seg in self.segments:
            if seg.duration_s <= 0 or not math.isfinite(seg.duration_s):
                raise SimulationError(f"trajectory segment duration {seg.duration_s} s must be > 0")
            if seg.start_time_s < t_prev - 1e-12:
                raise SimulationError("trajectory segments overlap or are out of time order")
            if not math.isclose(seg.start_rad, angle, abs_tol=1e-12):
                raise SimulationError(
                    f"trajectory segment starts at {seg.start_rad} rad, previous angle {angle} rad"
                )
            gap = seg.start_time_s - t_prev if math.isfinite(t_prev) else 0.0
            if not math.isclose(seg.start_rate_rad_s, rate, abs_tol=1e-12) or (
                gap > 1e-12 and rate != 0.0
            ):
                raise SimulationError("trajectory rate is discontinuous between segments")
            angle, rate, t_prev = seg.end_rad, seg.end_rate_rad_s, seg.end_time_s
        if rate != 0.0:
            raise SimulationError("trajectory must end at rest")

    @classmethod
    def hold(cls, angle_rad: float) -> Trajectory:
        """A constant command."""
        return cls(angle_rad)

    @classmethod
    def move(
        cls, start_rad: float, end_rad: float, start_time_s: float, peak_rate_rad_s: float
    ) -> Trajectory:
        """Hold ``start_rad``, then one minimum-jerk move to ``end_rad`` at the given peak rate."""
        _check_rate(peak_rate_rad_s)
        delta = abs(end_rad - start_rad)
        if delta == 0:
            return cls(start_rad)
        duration = 1.875 * delta / peak_rate_rad_s
        return cls(start_rad, [QuinticSegment(start_time_s, duration, start_rad, end_rad)])

    @classmethod
    def cruise(
        cls,
        start_rad: float,
        end_rad: float,
        start_time_s: float,
        rate_rad_s: float,
        ramp_rad: float,
        stop_rad: float | None = None,
    ) -> Trajectory:
        """Accelerate over ``ramp_rad``, cruise at ``rate_rad_s``, stop over ``stop_rad``.

        The speed-up and slow-down are smoothstep rate profiles (zero acceleration at
        their ends); ``stop_rad`` defaults to ``ramp_rad``. If the move is shorter than
        the two ramps they are scaled down to fit (no cruise).
        """
        _check_rate(rate_rad_s)
        total = abs(end_rad - start_rad)
        if total == 0:
            return cls(start_rad)
        sign = 1.0 if end_rad > start_rad else -1.0
        up = abs(ramp_rad)
        down = up if stop_rad is None else abs(stop_rad)
        if up <= 0 or down <= 0:
            raise SimulationError("ramp angles must be > 0")
        if up + down > total:
            scale = total / (up + down)
            up, down = up * scale, down * scale
        w = sign * rate_rad_s
        t = start_time_s
        a1 = start_rad + sign * up
        segs = [QuinticSegment(t, 2 * up / rate_rad_s, start_rad, a1, 0.0, w)]
        t = segs[-1].end_time_s
        a2 = end_rad - sign * down
        if abs(a2 - a1) > 1e-12:
            segs.append(QuinticSegment(t, abs(a2 - a1) / rate_rad_s, a1, a2, w, w))
            t = segs[-1].end_time_s
        segs.append(QuinticSegment(t, 2 * down / rate_rad_s, a2, end_rad, w, 0.0))
        return cls(start_rad, segs)

    @property
    def end_time_s(self) -> float:
        """Time of the end of the last segment (0 for a pure hold)."""
        return self.segments[-1].end_time_s if self.segments else 0.0

    @property
    def final_rad(self) -> float:
        """θ_cmd after the last segment."""
        return self.segments[-1].end_rad if self.segments else self.initial_rad

    def min_rad(self, samples: int = 64) -> float:
        """Smallest commanded angle (checked at the segment ends and inside them)."""
        values = [self.initial_rad]
        for seg in self.segments:
            tt = np.linspace(seg.start_time_s, seg.end_time_s, samples)
            values.append(float(np.min(self.evaluate(tt)[0])))
        return min(values)

    def time_at_angle(self, angle_rad: float) -> float | None:
        """First time the command passes ``angle_rad`` (None if never)."""
        for seg in self.segments:
            lo, hi = sorted((seg.start_rad, seg.end_rad))
            if lo <= angle_rad <= hi:
                tt = np.linspace(seg.start_time_s, seg.end_time_s, 4001)
                th = self.evaluate(tt)[0] - angle_rad
                cross = np.nonzero(np.sign(th[:-1]) * np.sign(th[1:]) <= 0)[0]
                if cross.size:
                    i = int(cross[0])
                    if th[i] == th[i + 1]:
                        return float(tt[i])
                    return float(tt[i] + (tt[i + 1] - tt[i]) * th[i] / (th[i] - th[i + 1]))
        return None

    def evaluate(self, t_s: ArrayLike) -> tuple[NDArray[np.float64], ...]:
        """(θ, θ̇, θ̈) [rad, rad/s, rad/s²] at the times ``t_s`` (vectorised)."""
        t = np.asarray(t_s, dtype=float)
        theta = np.full(t.shape, self.initial_rad)
        rate = np.zeros(t.shape)
        acc = np.zeros(t.shape)
        for seg in self.segments:
            T = seg.duration_s
            c3, c4, c5 = seg.coefficients()
            w0 = seg.start_rate_rad_s
            tau = np.clip((t - seg.start_time_s) / T, 0.0, 1.0)
            inside = (t >= seg.start_time_s) & (t < seg.end_time_s)
            after = t >= seg.end_time_s
            pos = seg.start_rad + w0 * T * tau + tau**3 * (c3 + tau * (c4 + tau * c5))
            vel = w0 + tau**2 * (3 * c3 + tau * (4 * c4 + 5 * c5 * tau)) / T
            ac = tau * (6 * c3 + tau * (12 * c4 + 20 * c5 * tau)) / T**2
            theta = np.where(inside, pos, np.where(after, seg.end_rad, theta))
            rate = np.where(inside, vel, np.where(after, seg.end_rate_rad_s, rate))
            acc = np.where(inside, ac, np.where(after, 0.0, acc))
        return theta, rate, acc


def _check_rate(rate: float) -> None:
    if not (rate > 0 and math.isfinite(rate)):
        raise SimulationError(f"rate {rate} rad/s must be > 0")


__all__ = ["QuinticSegment", "ServoParams", "Trajectory"]
