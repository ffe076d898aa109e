"""The generalised-α scheme (Chung & Hulbert 1993) itself: the time stepping settings, the
coefficients αm, αf, β, γ of a spectral radius ρ∞, the scheme's amplification matrix and
period error on an undamped oscillator, and the internal step that keeps that error
within tolerance on the highest mode to resolve. The step loop with the contact
constraint is :func:`beaksense.sim.integrator.run_kernel`.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from beaksense.errors import SimulationError
from beaksense.sim.banded import LAPACK_PROVIDERS, unknown_provider_message
from beaksense.sim.kernel_choice import KERNELS


@dataclass(frozen=True)
class IntegratorParams:
    """Time stepping settings.

    Attributes
    ----------
    max_step_s : float or None
        Largest internal step [s]. The step is the sample period divided by the smallest
        integer that brings it to or below this value. ``None`` (default) picks the
        largest such step that meets ``period_tolerance`` (at most 1 ms).
    spectral_radius : float
        ρ∞ of generalised-α in [0, 1] (default 0.8; 1 = Newmark average acceleration).
    period_tolerance : float
        Largest accepted relative period error of the scheme on the highest mode that
        must be resolved (default 0.005, i.e. 0.5 %). A step that exceeds it is an error.
    resolved_modes : int
        Number of free-cantilever modes that must be resolved (default 2). The first
        contact-mode frequency never exceeds the second free one (interlacing), so two
        modes cover the free vibration and the contact vibration.
    kernel : {"auto", "python", "compiled"}
        Step loop of :func:`run_kernel`: ``"compiled"`` (numba, the ``fast`` extra),
        ``"python"`` (NumPy/LAPACK calls per step) or ``"auto"`` (default: compiled when
        numba is installed). Same results to round-off.
    lapack : {"auto", "scipy"}
        Provider of the banded LAPACK/BLAS routines (:mod:`beaksense.sim.banded`): both
        names give ``scipy.linalg``'s (the name is kept for configurations that set it).
    """

    max_step_s: float | None = None
    spectral_radius: float = 0.8
    period_tolerance: float = 0.005
    resolved_modes: int = 2
    kernel: str = "auto"
    lapack: str = "auto"

    def __post_init__(self) -> None:
        if self.max_step_s is not None and not (
            math.isfinite(self.max_step_s) and self.max_step_s > 0
        ):
            raise SimulationError(f"IntegratorParams.max_step_s = {self.max_step_s} must be > 0")
        if not (0.0 <= self.spectral_radius <= 1.0):
            raise SimulationError(
                f"IntegratorParams.spectral_radius = {self.spectral_radius} must lie in [0, 1]"
            )
        if not (0.0 < self.period_tolerance < 1.0):
            raise SimulationError(
                f"IntegratorParams.period_tolerance = {self.period_tolerance} must lie in (0, 1)"
            )
        if int(self.resolved_modes) != self.resolved_modes or self.resolved_modes < 1:
            raise SimulationError(
                f"IntegratorParams.resolved_modes = {self.resolved_modes} must be an integer >= 1"
            )
        if self.kernel not in KERNELS:
            raise SimulationError(
                f"IntegratorParams.kernel = {self.kernel!r} must be one of {', '.join(KERNELS)}"
            )
        if self.lapack not in LAPACK_PROVIDERS:
            raise SimulationError(
                unknown_provider_message("IntegratorParams.lapack =", self.lapack)
            )


@dataclass(frozen=True)
class AlphaCoefficients:
    """αm, αf, β, γ of generalised-α for a spectral radius ρ∞."""

    alpha_m: float
    alpha_f: float
    beta: float
    gamma: float

    @classmethod
    def from_spectral_radius(cls, rho_inf: float) -> AlphaCoefficients:
        """Chung–Hulbert optimal parameters."""
        am = (2.0 * rho_inf - 1.0) / (rho_inf + 1.0)
        af = rho_inf / (rho_inf + 1.0)
        gamma = 0.5 - am + af
        beta = 0.25 * (1.0 - am + af) ** 2
        return cls(am, af, beta, gamma)


def amplification_matrix(omega_h: float, coeffs: AlphaCoefficients) -> NDArray[np.float64]:
    """3×3 map (q, hv, h²a)_n → (q, hv, h²a)_{n+1} of the scheme on q̈ + ω² q = 0."""
    am, af, b, g = coeffs.alpha_m, coeffs.alpha_f, coeffs.beta, coeffs.gamma
    w2 = omega_h**2
    # unknowns X1 = (q1, v1, a1) in units h = 1; L X1 = R X0
    L = np.array([[1.0, 0.0, -b], [0.0, 1.0, -g], [(1 - af) * w2, 0.0, 1 - am]])
    R = np.array([[1.0, 1.0, 0.5 - b], [0.0, 1.0, 1 - g], [-af * w2, 0.0, -am]])
    return np.linalg.solve(L, R)


def relative_period_error(omega_h: float, rho_inf: float) -> float:
    """Relative period error T̄/T − 1 of generalised-α on an undamped oscillator at ωh."""
    if omega_h <= 0:
        return 0.0
    coeffs = AlphaCoefficients.from_spectral_radius(rho_inf)
    eig = np.linalg.eigvals(amplification_matrix(omega_h, coeffs))
    principal = max(eig, key=lambda z: abs(z.imag))
    phase = abs(cmath.phase(complex(principal)))
    if phase == 0.0:
        return math.inf
    return omega_h / phase - 1.0


def choose_step(
    sample_period_s: float, omega_max_rad_s: float, params: IntegratorParams
) -> tuple[float, int]:
    """(h, substeps) with h = T_s / substeps, checked against the period tolerance.

    Raises
    ------
    SimulationError
        ``params.max_step_s`` is so coarse that the period error on ``omega_max_rad_s``
        exceeds ``params.period_tolerance``.
    """
    rho = params.spectral_radius
    tol = params.period_tolerance
    if params.max_step_s is not None:
        k = max(1, math.ceil(sample_period_s / params.max_step_s - 1e-9))
        h = sample_period_s / k
        err = relative_period_error(omega_max_rad_s * h, rho)
        if err > tol:
            # the largest step that would meet the tolerance, for the message
            k_ok = k
            while relative_period_error(omega_max_rad_s * sample_period_s / k_ok, rho) > tol:
                k_ok += 1
            raise SimulationError(
                f"internal step {h * 1e3:.4g} ms is too coarse: the period error on the "
                f"highest mode to resolve ({omega_max_rad_s:.1f} rad/s) would be "
                f"{100 * err:.3g} % > {100 * tol:.3g} %; use max_step_s <= "
                f"{sample_period_s / k_ok * 1e3:.4g} ms"
            )
        return h, k
    k = max(1, math.ceil(sample_period_s / 1e-3 - 1e-9))
    while relative_period_error(omega_max_rad_s * sample_period_s / k, rho) > tol:
        k += 1
    return sample_period_s / k, k


__all__ = [
    "AlphaCoefficients",
    "IntegratorParams",
    "amplification_matrix",
    "choose_step",
    "relative_period_error",
]
