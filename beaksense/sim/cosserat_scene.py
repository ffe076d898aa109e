"""The scene of the Cosserat simulator: the object under the beam and the body's motion.

Plain data, without PyElastica: a validation scenario names its object and body motion
through these, and :mod:`beaksense.sim.cosserat` simulates them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from beaksense.errors import SimulationError

#: Stiffness [N/m] of an object that acts rigid (its contact mode far above the beam's).
RIGID_OBJECT_STIFFNESS_N_PER_M = 1.0e5
#: Where an object may be held.
OBJECT_FRAMES = ("world", "body")


@dataclass(frozen=True)
class ObjectModel:
    """The object under the beam: a unilateral spring-damper at a point.

    Attributes
    ----------
    stiffness_n_per_m : float
        Contact stiffness k [N/m] (default: rigid, 10⁵ N/m).
    damping_ratio : float
        ζ of the contact spring on the mass of one element (default 0.05).
    frame : {"world", "body"}
        The object is fixed in the world, or held by the lower mandible and moves with it.
    """

    stiffness_n_per_m: float = RIGID_OBJECT_STIFFNESS_N_PER_M
    damping_ratio: float = 0.05
    frame: str = "world"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.stiffness_n_per_m) and self.stiffness_n_per_m > 0):
            raise SimulationError(
                f"ObjectModel.stiffness_n_per_m = {self.stiffness_n_per_m} must be finite and > 0"
            )
        if not (math.isfinite(self.damping_ratio) and self.damping_ratio >= 0):
            raise SimulationError(f"ObjectModel.damping_ratio = {self.damping_ratio} must be >= 0")
        if self.frame not in OBJECT_FRAMES:
            raise SimulationError(
                f"ObjectModel.frame {self.frame!r} is not one of {', '.join(OBJECT_FRAMES)}"
            )


@dataclass(frozen=True)
class BodyMotion:
    """Pitching of the body (the lower mandible): θl(t) = θl0 + A sin(2π f t + φ).

    Attributes
    ----------
    pitch_amplitude_rad : float
        A [rad] (0: the body is still).
    pitch_frequency_hz : float
        f [Hz].
    pitch_phase_rad : float
        φ [rad].
    pivot_distance_m : float
        The body pitches about a point this far behind the hub axis, along the lower
        mandible [m] (0: about the hub axis; a flapping robot's body turns about its centre
        of mass, behind the beak, so the hub also moves).
    start_s : float
        The pitching starts smoothly at this time (a cosine ramp over one period) [s].
    """

    pitch_amplitude_rad: float = 0.0
    pitch_frequency_hz: float = 0.0
    pitch_phase_rad: float = 0.0
    pivot_distance_m: float = 0.0
    start_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("pitch_amplitude_rad", "pitch_frequency_hz", "pivot_distance_m", "start_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise SimulationError(f"BodyMotion.{name} = {value} must be finite and >= 0")
        if self.pitch_amplitude_rad > 0 and self.pitch_frequency_hz <= 0:
            raise SimulationError("BodyMotion: a pitching body needs pitch_frequency_hz > 0")

    @property
    def moving(self) -> bool:
        """The body moves at all."""
        return self.pitch_amplitude_rad > 0

    def pitch(self, t_s: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
        """(Δθl, Δθ̇l, Δθ̈l) [rad, rad/s, rad/s²] at the times ``t_s``."""
        t = np.asarray(t_s, dtype=float)
        if not self.moving:
            z = np.zeros_like(t)
            return z, z.copy(), z.copy()
        w = 2.0 * math.pi * self.pitch_frequency_hz
        a = self.pitch_amplitude_rad
        period = 1.0 / self.pitch_frequency_hz
        # a smooth start: the amplitude rises as (1 − cos)/2 over one period
        u = np.clip((t - self.start_s) / period, 0.0, 1.0)
        env = 0.5 - 0.5 * np.cos(math.pi * u)
        denv = np.where((u > 0) & (u < 1), 0.5 * math.pi / period * np.sin(math.pi * u), 0.0)
        ddenv = np.where(
            (u > 0) & (u < 1), 0.5 * (math.pi / period) ** 2 * np.cos(math.pi * u), 0.0
        )
        ph = w * (t - self.start_s) + self.pitch_phase_rad
        s, c = np.sin(ph), np.cos(ph)
        s0 = math.sin(self.pitch_phase_rad)
        # centred so that Δθl = 0 before the start whatever the phase
        x = a * (env * s + (1.0 - env) * s0) - a * s0
        v = a * (denv * (s - s0) + env * w * c)
        acc = a * (ddenv * (s - s0) + 2.0 * denv * w * c - env * w * w * s)
        return x, v, acc


__all__ = ["OBJECT_FRAMES", "RIGID_OBJECT_STIFFNESS_N_PER_M", "BodyMotion", "ObjectModel"]
