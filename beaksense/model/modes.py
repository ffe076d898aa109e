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

import functools
import math
from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from beaksense.cache import cached, float_array
from beaksense.config import SensorConfig
from beaksense.errors import ModelError

_SCAN_POINTS = 256

#: Format version of the cached tables of this module (bump it when their computation
#: changes; :mod:`beaksense.cache`).
_TABLE_VERSION = 1


def _free_cantilever_residual(u: float) -> float:
    """(1 + cos u cosh u) / cosh u: zero at the free-cantilever roots u = βL."""
    return 1.0 / math.cosh(u) + math.cos(u)


def free_cantilever_roots(n_modes: int = 3) -> NDArray[np.float64]:
    """First ``n_modes`` roots βL of 1 + cos βL cosh βL = 0 (1.8751, 4.6941, 7.8548, …)."""
    if n_modes < 1:
        raise ModelError(f"n_modes must be >= 1, got {n_modes}")
    roots = [
        _bisect(_free_cantilever_residual, (k - 1) * math.pi + 1e-9, k * math.pi)
        for k in range(1, n_modes + 1)
    ]
    return np.array(roots)


def _bisect(f, lo: float, hi: float) -> float:
    """Root of ``f`` in [lo, hi] (a sign change) by bisection down to adjacent floats.

    Pure Python on purpose: the simulator needs the free-cantilever roots at start-up,
    and this keeps ``scipy.optimize`` (a large import) out of it.
    """
    f_lo = f(lo)
    while True:
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            return mid
        f_mid = f(mid)
        if f_mid == 0.0:
            return mid
        if (f_mid < 0.0) == (f_lo < 0.0):
            lo, f_lo = mid, f_mid
        else:
            hi = mid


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
    from scipy.optimize import brentq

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


def _root_rows(ratios: NDArray[np.float64], n_modes: int) -> NDArray[np.float64]:
    """:func:`contact_mode_roots` of each λ, shape (len(ratios), n_modes) (not cached)."""
    out = np.empty((ratios.size, n_modes))
    for i, r in enumerate(ratios.tolist()):
        out[i] = contact_mode_roots(r, n_modes)
    return out


def contact_root_table(contact_ratios: ArrayLike, n_modes: int = 3) -> NDArray[np.float64]:
    """:func:`contact_mode_roots` βL for each λ, shape (len(contact_ratios), n_modes).

    Computed once per set of λ (SciPy root finding, ≈ 2 ms a point) and then read from the
    disk cache (:mod:`beaksense.cache`), bit for bit.
    """
    ratios = np.atleast_1d(np.asarray(contact_ratios, dtype=float))
    for r in ratios.tolist():
        _check_ratio(r)
    return cached(
        "contact-roots",
        _TABLE_VERSION,
        (ratios, int(n_modes)),
        lambda: {"roots": _root_rows(ratios, n_modes)},
        lambda z: float_array(z["roots"], (ratios.size, n_modes)),
    )


def contact_frequency_table(
    cfg: SensorConfig, contact_ratios: ArrayLike, n_modes: int = 3
) -> NDArray[np.float64]:
    """ω [rad/s] for each λ, shape (len(contact_ratios), n_modes) (from
    :func:`contact_root_table`)."""
    return contact_root_table(contact_ratios, n_modes) ** 2 * frequency_scale_rad_s(cfg)


def first_mode_range(
    cfg: SensorConfig, ratio_min: float, ratio_max: float = 1.0, points: int = 141
) -> tuple[float, float, float]:
    """(min ω1, max ω1, λ at the max) [rad/s] over λ in [ratio_min, ratio_max].

    ω1(λ) is not monotone, so the maximum is located by a grid followed by a bounded
    scalar maximisation (SciPy; computed once per range and frequency scale, then read
    from the disk cache).
    """
    scale = frequency_scale_rad_s(cfg)
    inputs = (float(ratio_min), float(ratio_max), int(points), scale)
    return cached(
        "first-mode-range",
        _TABLE_VERSION,
        inputs,
        lambda: {"range": np.array(_first_mode_range(*inputs))},
        lambda z: tuple(float_array(z["range"], (3,)).tolist()),
    )


def _first_mode_range(
    ratio_min: float, ratio_max: float, points: int, scale: float
) -> tuple[float, float, float]:
    """:func:`first_mode_range` for the frequency scale ``scale`` [rad/s] (not cached)."""
    from scipy.optimize import minimize_scalar

    ratios = np.linspace(ratio_min, ratio_max, points)
    w1 = (_root_rows(ratios, 1) ** 2 * scale)[:, 0]
    i = int(np.argmax(w1))
    lo, hi = ratios[max(i - 1, 0)], ratios[min(i + 1, points - 1)]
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


def _segment_basis(beta: float, x: float, order: int) -> tuple[float, float]:
    """d^order/dx^order of (cosh βx − cos βx, sinh βx − sin βx) (the clamp's basis)."""
    bx = beta * x
    ch, sh, c, s = math.cosh(bx), math.sinh(bx), math.cos(bx), math.sin(bx)
    f1 = (ch - c, sh + s, ch + c, sh - s)[order]
    f2 = (sh - s, ch - c, sh + s, ch + c)[order]
    return beta**order * f1, beta**order * f2


def _overhang_basis(beta: float, s: float, order: int) -> tuple[float, ...]:
    """d^order/ds^order of (cosh βs, sinh βs, cos βs, sin βs), s measured from the pin."""
    bs = beta * s
    ch, sh, c, sn = math.cosh(bs), math.sinh(bs), math.cos(bs), math.sin(bs)
    rows = (
        (ch, sh, c, sn),
        (sh, ch, -sn, c),
        (ch, sh, -c, -sn),
        (sh, ch, sn, -c),
    )
    return tuple(beta**order * v for v in rows[order])


def contact_mode_loads(cfg: SensorConfig, contact_point_m: float) -> tuple[float, float, float]:
    """Moments at the gauges and pin reaction of the first contact mode, (m1, m2, f).

    The mode shape ψ of the clamped–pinned–free beam (module docstring) is solved for its
    six coefficients from the pin on both segments, slope and moment continuity and the
    free end; then m1 = EI ψ''(0), m2 = EI ψ''(x2) and f = EI (ψ'''(x_c+) − ψ'''(x_c−)),
    the jump of the shear at the pin, i.e. the contact force the mode carries. The common
    scale is arbitrary: m1 = 1.
    """
    L, x2, ei = cfg.length_m, cfg.gauges.x2_m, cfg.flexural_rigidity_nm2
    a = contact_point_m
    _check_ratio(a / L)
    beta = float(contact_mode_roots(a / L, 1)[0]) / L
    M = np.zeros((6, 6))
    M[0, :2] = _segment_basis(beta, a, 0)
    M[1, 2:] = _overhang_basis(beta, 0.0, 0)
    for row, order in ((2, 1), (3, 2)):  # slope and moment continuous at the pin
        M[row, :2] = _segment_basis(beta, a, order)
        M[row, 2:] = -np.array(_overhang_basis(beta, 0.0, order))
    M[4, 2:] = _overhang_basis(beta, L - a, 2)  # free end: no moment, no shear
    M[5, 2:] = _overhang_basis(beta, L - a, 3)
    v = np.linalg.svd(M)[2][-1]
    m1 = ei * float(np.dot(_segment_basis(beta, 0.0, 2), v[:2]))
    if x2 < a:
        m2 = ei * float(np.dot(_segment_basis(beta, x2, 2), v[:2]))
    else:
        m2 = ei * float(np.dot(_overhang_basis(beta, x2 - a, 2), v[2:]))
    jump = np.dot(_overhang_basis(beta, 0.0, 3), v[2:]) - np.dot(_segment_basis(beta, a, 3), v[:2])
    return 1.0, m2 / m1, ei * float(jump) / m1


#: Contact points of the table of :func:`modal_force_weights`, across the grasp zone.
MODAL_WEIGHT_POINTS = 141


@functools.lru_cache(maxsize=8)
def modal_force_weights(
    cfg: SensorConfig,
) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
    """Weights (p, q) of the force estimate F = p M1 + q M2 that the first contact mode
    does not disturb, tabulated over the grasp zone.

    M1 = F x_c and M2 = F (x_c − x2) are the gravity-free gauge moments in static contact;
    the first contact mode adds (m1, m2) to them while it carries the contact force f
    (:func:`contact_mode_loads`). The two conditions p x_c + q (x_c − x2) = 1 (exact in
    statics) and p m1 + q m2 = f (exact for the mode) fix p and q. Eq. 11 is p = −q = 1/x2,
    which meets the first only: while the contact mode rings, the inertia of the beam
    beyond x2 then enters its force.

    Returns
    -------
    tuple of three tuples of float
        Contact points x_c [m] from x2 to L, and p [1/m], q [1/m] at each (plain Python
        floats, for the per-sample interpolation).
    """
    # contact_mode_loads reads L, x2 and EI of the configuration, nothing else
    inputs = (cfg.length_m, cfg.gauges.x2_m, cfg.flexural_rigidity_nm2)

    def build() -> dict[str, NDArray[np.float64]]:
        L, x2 = cfg.length_m, cfg.gauges.x2_m
        points = np.linspace(x2 + 1e-6 * L, L, MODAL_WEIGHT_POINTS)
        ps, qs = [], []
        for a in points.tolist():
            m1, m2, f = contact_mode_loads(cfg, a)
            p, q = np.linalg.solve(np.array([[a, a - x2], [m1, m2]]), np.array([1.0, f]))
            ps.append(float(p))
            qs.append(float(q))
        return {"weights": np.array([points.tolist(), ps, qs])}

    def decode(
        z: Mapping[str, NDArray[np.float64]],
    ) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
        xs, ps, qs = float_array(z["weights"], (3, MODAL_WEIGHT_POINTS)).tolist()
        return tuple(xs), tuple(ps), tuple(qs)

    return cached("modal-force-weights", _TABLE_VERSION, inputs, build, decode)
