"""Natural frequencies of the beam: free cantilever and in contact (paper III-B, eqs. 1–3).

The paper's printed characteristic equation (3) does not reproduce its own frequency range
(docs/theory.md §3; :func:`printed_equation_3` keeps it for the record). The equation used
here is re-derived from the boundary conditions (2) with no tip mass (R_m = 0): clamped at
x = 0, a pin at x_c (w = 0, slope and moment continuous, shear jumps), free at x = L.

Derivation. With β⁴ = ρ ω² / EI, a = β x_c, b = β (L − x_c):

* on [0, x_c], φ₁ = A (cosh βx − cos βx) + B (sinh βx − sin βx) satisfies the clamp;
  A = sinh a − sin a, B = −(cosh a − cos a) gives φ₁(x_c) = 0, and then
  φ₁'(x_c) = 2β (cosh a cos a − 1), φ₁''(x_c) = 2β² (sinh a cos a − cosh a sin a);
* on [x_c, L], with η = β (L − x), φ₂ = C (cosh η + cos η) + D (sinh η + sin η) satisfies
  the free end; C = sinh b + sin b, D = −(cosh b + cos b) gives φ₂(x_c) = 0, and then
  φ₂'(x_c) = 2β (1 + cosh b cos b), φ₂''(x_c) = 2β² (sin b cosh b − sinh b cos b).

Slope and moment continuity, φ₁' = k φ₂' and φ₁'' = k φ₂'', have a non-trivial k only if

    Δ(β) = (cosh a cos a − 1)(sin b cosh b − sinh b cos b)
           − (sinh a cos a − cosh a sin a)(1 + cosh b cos b) = 0,

evaluated here divided by cosh a cosh b so it stays O(1). At λ = 1 (b = 0) it reduces to
tan βL = tanh βL (clamped–pinned, βL = 3.9266); as λ → 0 it tends to the cantilever of
length L − x_c. Adding the pin is one constraint, so the n-th contact root lies between the
n-th and (n+1)-th free-cantilever roots (eigenvalue interlacing): each root is bracketed.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq

from beaksense.config import SensorConfig
from beaksense.errors import ModelError

_SCAN_POINTS = 256


def _free_cantilever_residual(u: float) -> float:
    """(1 + cos u cosh u) / cosh u: zero at the free-cantilever roots u = βL."""
    return 1.0 / math.cosh(u) + math.cos(u)


def free_cantilever_roots(n_modes: int = 3) -> NDArray[np.float64]:
    """First ``n_modes`` roots βL of 1 + cos βL cosh βL = 0 (1.8751, 4.6941, 7.8548, …)."""
    if n_modes < 1:
        raise ModelError(f"n_modes must be >= 1, got {n_modes}")
    roots = [
        brentq(_free_cantilever_residual, (k - 1) * math.pi + 1e-9, k * math.pi, xtol=1e-15)
        for k in range(1, n_modes + 1)
    ]
    return np.array(roots)


def contact_residual(beta_l: float, contact_ratio: float) -> float:
    """Δ(βL; λ) / (cosh a cosh b): the re-derived characteristic function (see module doc)."""
    a = contact_ratio * beta_l
    b = (1.0 - contact_ratio) * beta_l
    ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
    ta, tb = math.tanh(a), math.tanh(b)
    ica, icb = 1.0 / math.cosh(a), 1.0 / math.cosh(b)
    return (ca - ica) * (sb - tb * cb) - (ta * ca - sa) * (icb + cb)


def _check_ratio(contact_ratio: float) -> None:
    if not (0.0 < contact_ratio <= 1.0) or not math.isfinite(contact_ratio):
        raise ModelError(f"contact ratio λ = x_c/L = {contact_ratio} must lie in (0, 1]")


def contact_mode_roots(contact_ratio: float, n_modes: int = 3) -> NDArray[np.float64]:
    """First ``n_modes`` roots βL of the contact-mode characteristic equation.

    Parameters
    ----------
    contact_ratio : float
        λ = x_c / L in (0, 1].
    n_modes : int
        Number of modes.

    Returns
    -------
    ndarray, shape (n_modes,)
        Dimensionless βL; ω = (βL / L)² √(EI/ρ).
    """
    _check_ratio(contact_ratio)
    free = free_cantilever_roots(n_modes + 1)
    roots = np.empty(n_modes)
    for n in range(n_modes):
        lo, hi = free[n], free[n + 1]
        grid = np.linspace(lo, hi, _SCAN_POINTS)
        values = np.array([contact_residual(u, contact_ratio) for u in grid])
        scale = float(np.max(np.abs(values))) or 1.0
        near_zero = np.abs(values) <= 1e-13 * scale
        sign_change = np.nonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0)[0]
        if sign_change.size:
            i = int(sign_change[0])
            roots[n] = brentq(
                contact_residual, grid[i], grid[i + 1], args=(contact_ratio,), xtol=1e-14
            )
        elif near_zero.any():
            # the pin sits on a node of a free mode: the root is a bracket end
            roots[n] = grid[int(np.argmax(near_zero))]
        else:  # pragma: no cover - interlacing guarantees a root in the bracket
            raise ModelError(f"no contact root found for mode {n + 1} at λ = {contact_ratio}")
    return roots


def frequency_scale_rad_s(cfg: SensorConfig) -> float:
    """√(EI / ρ) / L² [rad/s]: ω = (βL)² times this."""
    return math.sqrt(cfg.flexural_rigidity_nm2 / cfg.linear_density_kg_m) / cfg.length_m**2


def free_cantilever_frequencies(cfg: SensorConfig, n_modes: int = 3) -> NDArray[np.float64]:
    """Natural frequencies ω_j [rad/s] of the free (no-contact) clamped–free beam."""
    return free_cantilever_roots(n_modes) ** 2 * frequency_scale_rad_s(cfg)


def contact_frequencies(
    cfg: SensorConfig, contact_point_m: float, n_modes: int = 3
) -> NDArray[np.float64]:
    """Natural frequencies ω_j [rad/s] with the beam pinned at the contact point x_c."""
    ratio = contact_point_m / cfg.length_m
    return contact_mode_roots(ratio, n_modes) ** 2 * frequency_scale_rad_s(cfg)


def contact_frequency_table(
    cfg: SensorConfig, contact_ratios: ArrayLike, n_modes: int = 3
) -> NDArray[np.float64]:
    """ω [rad/s] for each λ, shape (len(contact_ratios), n_modes)."""
    ratios = np.atleast_1d(np.asarray(contact_ratios, dtype=float))
    scale = frequency_scale_rad_s(cfg)
    return np.array([contact_mode_roots(r, n_modes) ** 2 * scale for r in ratios])


def first_mode_range(
    cfg: SensorConfig, ratio_min: float, ratio_max: float = 1.0, points: int = 141
) -> tuple[float, float, float]:
    """(min ω1, max ω1, λ at the max) [rad/s] over λ in [ratio_min, ratio_max].

    ω1(λ) is not monotone, so the maximum is located by a grid followed by a bounded
    scalar maximisation.
    """
    from scipy.optimize import minimize_scalar

    ratios = np.linspace(ratio_min, ratio_max, points)
    w1 = contact_frequency_table(cfg, ratios, 1)[:, 0]
    i = int(np.argmax(w1))
    lo, hi = ratios[max(i - 1, 0)], ratios[min(i + 1, points - 1)]
    scale = frequency_scale_rad_s(cfg)
    res = minimize_scalar(
        lambda r: -(contact_mode_roots(r, 1)[0] ** 2) * scale,
        bounds=(lo, hi),
        method="bounded",
        options={"xatol": 1e-9},
    )
    w_max = max(float(-res.fun), float(w1[i]))
    lam_max = float(res.x) if -res.fun >= w1[i] else float(ratios[i])
    return float(np.min(w1)), w_max, lam_max


def recommended_cutoff_rad_s(cfg: SensorConfig, factor: float = 7.0) -> float:
    """Low-pass cut-off: the lowest first contact frequency in the grasp zone / ``factor``.

    The paper (V) picks ωc = 15 rad/s, "about seven times lower" than the bottom of the
    first-mode range, so that the filter removes the contact vibration everywhere.
    """
    x2, L = cfg.grasp_zone_m
    w_min, _, _ = first_mode_range(cfg, x2 / L, 1.0)
    return w_min / factor


def printed_equation_3(beta_l: float, contact_ratio: float) -> float:
    """Left side of the paper's eq. (3) exactly as printed, in βL and λ (for the record).

    Its roots do **not** give the paper's frequencies (≈215 rad/s instead of 116 rad/s at
    λ = 0.3 for the prototype); use :func:`contact_mode_roots`.
    """
    a = contact_ratio * beta_l
    b = (1.0 - contact_ratio) * beta_l
    return (
        math.cosh(b) * (math.sin(a) * math.cosh(a) - math.sin(b))
        + math.cos(b) * (math.sinh(b) - math.sinh(a) * math.cos(a))
        + math.cos(a) * (math.sin(a) - math.cos(a) * math.sinh(a))
    )
