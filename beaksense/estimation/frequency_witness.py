"""The contact-frequency witness's settings and results: the fit's and the check's
settings (:class:`FrequencySettings`), the damped-sinusoid fit of one event
(:class:`FrequencyFit`) and the witness it gives of the contact point, with its
consistency check against the static estimate (:class:`FrequencyWitness`). The estimator
that fits and maps is :class:`beaksense.estimation.frequency.FrequencyEstimator`; the
method is described in :mod:`beaksense.estimation.frequency`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

from beaksense.errors import ModelError

#: Length of the fitted window [s] (30 samples at T = 5 ms).
WINDOW_S = 0.15
#: Time skipped after the detected impact before the window starts [s] (one sample).
SKIP_S = 0.005
#: Degree of the polynomial that absorbs the slow part of the combined signal.
TREND_DEGREE = 2
#: Number of combined standard deviations of the consistency check.
K_SIGMA = 3.0
#: Relative 1σ error of the clamped-base ω1(λ) (servo compliance; see the module doc).
MODEL_REL_STD = 0.02


@dataclass(frozen=True)
class FrequencySettings:
    """Settings of the contact-frequency fit and check.

    Attributes
    ----------
    window_s : float
        Length of the fitted window [s] (``WINDOW_S``).
    skip_s : float
        Time skipped after the detected impact before the window [s] (``SKIP_S``).
    trend_degree : int
        Degree of the polynomial trend of the combined signal (``TREND_DEGREE``).
    band_low_margin, band_high_margin : float
        The damped frequency is bounded to the zone's ω1 range widened by these fractions
        below and above (the top capped at 0.95 of the Nyquist frequency). The margin above
        is small: a compliant base only lowers the frequencies (Rayleigh's principle), so it
        only covers the fit's scatter.
    grid_step_rad_s : float
        Spacing of the frequency grid [rad/s] (the main lobe of a 0.15 s window is
        ≈ 40 rad/s wide).
    decay_grid_per_s : tuple of float
        Decay rates σ [1/s] of the grid.
    max_damping_ratio : float
        Largest damping ratio ζ of the fitted mode: faster decays are impact transients, not
        a ringing mode (the simulated contact modes have ζ ≤ 0.2).
    max_decay_per_s : float
        Upper bound of σ [1/s].
    max_iterations : int
        Gauss–Newton iterations of the refinement.
    model_rel_std : float
        Relative 1σ error of the clamped-base ω1(λ) (``MODEL_REL_STD``).
    model_frequency_factor : float
        Factor on the tabulated ω1(λ) (1 = the clamped-base equation); for a beak whose
        servo measurably lowers the frequency, the ratio fitted/predicted at a known point.
    k_sigma : float
        Consistency threshold in combined standard deviations (``K_SIGMA``).
    min_quality : float
        Smallest fraction of the detrended variance explained for a reliable fit.
    table_points : int
        Points of the ω1(λ) table over the grasp zone.
    """

    window_s: float = WINDOW_S
    skip_s: float = SKIP_S
    trend_degree: int = TREND_DEGREE
    band_low_margin: float = 0.2
    band_high_margin: float = 0.05
    grid_step_rad_s: float = 8.0
    decay_grid_per_s: tuple[float, ...] = (4.0, 16.0, 48.0)
    max_damping_ratio: float = 0.3
    max_decay_per_s: float = 200.0
    max_iterations: int = 8
    model_rel_std: float = MODEL_REL_STD
    model_frequency_factor: float = 1.0
    k_sigma: float = K_SIGMA
    min_quality: float = 0.4
    table_points: int = 241

    def __post_init__(self) -> None:
        positive = (
            "window_s",
            "grid_step_rad_s",
            "max_decay_per_s",
            "k_sigma",
            "model_frequency_factor",
        )
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ModelError(f"FrequencySettings.{name} = {value} must be > 0")
        for name in ("skip_s", "band_low_margin", "band_high_margin", "model_rel_std"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ModelError(f"FrequencySettings.{name} = {value} must be >= 0")
        if not (0.0 < self.max_damping_ratio < 1.0 and 0.0 <= self.min_quality < 1.0):
            raise ModelError(
                "FrequencySettings: max_damping_ratio must lie in (0, 1), min_quality in [0, 1)"
            )
        if self.band_low_margin >= 1.0:
            raise ModelError("FrequencySettings.band_low_margin must be < 1")
        if self.trend_degree < 0 or self.max_iterations < 0 or self.table_points < 8:
            raise ModelError(
                "FrequencySettings: trend_degree and max_iterations must be >= 0, table_points >= 8"
            )
        if not self.decay_grid_per_s or min(self.decay_grid_per_s) < 0:
            raise ModelError("FrequencySettings.decay_grid_per_s must hold rates >= 0")


@dataclass(frozen=True)
class FrequencyWitness:
    """The contact-mode frequency of one event and what it says about the contact point.

    Attributes
    ----------
    omega_rad_s : float
        Fitted first contact-mode frequency ω = √(ω_d² + σ²) [rad/s] (nan if no fit).
    omega_std_rad_s : float
        1σ of ω from the fit alone [rad/s].
    damping_ratio : float
        σ / ω of the fitted mode.
    quality : float
        Fraction of the detrended variance of the combined signal explained by the mode.
    candidates_m : tuple of float
        Contact points [m] with ω1(x) = ω: rising branch first, then the falling one.
    candidates_std_m : tuple of float
        1σ of each candidate [m] (fit and model error).
    reliable : bool
        Finite ω, not on a bound of the band, ``quality`` ≥ ``min_quality``.
    consistent : bool or None
        Some candidate within k combined σ of the static estimate; None without a static
        estimate, with an unreliable fit, or with the static estimate in ``blind_span_m``.
    blind_span_m : (float, float) or None
        Contact points [m] whose contact-mode frequency (with its model error, k σ) lies
        above the fitted band, i.e. too close to the Nyquist frequency to be seen at this
        sampling rate: a static estimate there cannot be checked (``consistent`` None),
        since a fit can only find an alias or another component. None: every point of the
        grasp zone can be seen.
    """

    omega_rad_s: float
    omega_std_rad_s: float
    damping_ratio: float
    quality: float
    candidates_m: tuple[float, ...]
    candidates_std_m: tuple[float, ...]
    reliable: bool
    consistent: bool | None = None
    blind_span_m: tuple[float, float] | None = None

    def checked(
        self, static_point_m: float, static_std_m: float, k_sigma: float = K_SIGMA
    ) -> FrequencyWitness:
        """This witness with ``consistent`` set against the static estimate x̂_c.

        Parameters
        ----------
        static_point_m : float
            x̂_c from eqs. 10–12 [m].
        static_std_m : float
            Its 1σ [m].
        k_sigma : float
            Threshold in combined standard deviations.
        """
        verdict: bool | None = None
        blind = self.blind_span_m
        if blind is not None and blind[0] <= static_point_m <= blind[1]:
            return replace(self, consistent=None)
        if self.reliable and math.isfinite(static_point_m) and math.isfinite(static_std_m):
            verdict = any(
                abs(x - static_point_m) <= k_sigma * math.hypot(s, static_std_m)
                for x, s in zip(self.candidates_m, self.candidates_std_m, strict=True)
            )
        return replace(self, consistent=verdict)

    def nearest_candidate_m(self, point_m: float) -> float:
        """The candidate nearest ``point_m`` [m] (nan if there is none)."""
        if not self.candidates_m:
            return math.nan
        return min(self.candidates_m, key=lambda x: abs(x - point_m))

    def to_json(self) -> dict[str, Any]:
        """The witness as a JSON object (SI units; ``null`` for nan)."""

        def num(v: float) -> float | None:
            return v if math.isfinite(v) else None

        return {
            "omega_rad_s": num(self.omega_rad_s),
            "omega_std_rad_s": num(self.omega_std_rad_s),
            "damping_ratio": num(self.damping_ratio),
            "quality": num(self.quality),
            "candidates_m": list(self.candidates_m),
            "candidates_std_m": list(self.candidates_std_m),
            "reliable": self.reliable,
            "consistent": self.consistent,
        }


@dataclass(frozen=True)
class FrequencyFit:
    """Result of the damped-sinusoid fit (:meth:`FrequencyEstimator.fit`).

    Attributes
    ----------
    omega_rad_s, omega_std_rad_s : float
        Pole modulus ω = √(ω_d² + σ²) and its 1σ [rad/s].
    damped_omega_rad_s : float
        ω_d [rad/s].
    decay_per_s : float
        σ [1/s].
    quality : float
        Fraction of the detrended variance of the combined signal explained.
    amplitude_nm : float
        Oscillation amplitude √(A² + B²) of the combined signal at the window start [N·m].
    iterations : int
        Gauss–Newton iterations taken.
    at_bound : bool
        ω_d ended on a bound of the band (the data hold no mode inside it).
    """

    omega_rad_s: float
    omega_std_rad_s: float
    damped_omega_rad_s: float
    decay_per_s: float
    quality: float
    amplitude_nm: float
    iterations: int
    at_bound: bool = False


__all__ = [
    "K_SIGMA",
    "MODEL_REL_STD",
    "SKIP_S",
    "TREND_DEGREE",
    "WINDOW_S",
    "FrequencyFit",
    "FrequencySettings",
    "FrequencyWitness",
]
