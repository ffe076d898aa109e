"""The tracking estimator's formulas outside its per-sample loop, plain Python floats.

The modal force weights' lookup (:func:`weight_grid`, :func:`modal_weights`), the blended
force's mix (:func:`blend_weight`), the model's own 1σ in quadrature (:func:`with_model_std`)
and the share of a pitching body's load that the fit's samples show
(:func:`body_load_share`), which
:meth:`~beaksense.estimation.tracking.ContactTracker.step` calls per sample (the design
checks of :mod:`beaksense.design.accuracy` reuse the first four). The method is derived in
:mod:`beaksense.estimation.tracking`.
"""

from __future__ import annotations

import math

_NAN = math.nan


def weight_grid(
    force_weights: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]],
) -> tuple[float, float, int, tuple[float, ...], tuple[float, ...]]:
    """The tracker's lookup of the modal force weights (x_c, p, q) on their uniform grid:
    (first point [m], 1/step [1/m], last index, p, q), for :func:`modal_weights`."""
    xs, ps, qs = force_weights
    step = (xs[-1] - xs[0]) / (len(xs) - 1)
    return (xs[0], 1.0 / step, len(xs) - 1, ps, qs)


def modal_weights(
    grid: tuple[float, float, int, tuple[float, ...], tuple[float, ...]],
    point_m: float,
    x2_m: float,
) -> tuple[float, float]:
    """The modal force weights (p, q) [1/m] at a contact point x_c, interpolated linearly on
    the :func:`weight_grid` (clamped to its ends) and scaled so that statics stays exact
    at x_c between the grid's points, p x_c + q (x_c − x2) = 1; (nan, nan) where that
    scale is not positive."""
    x0, inv_step, last, ps, qs = grid
    u = (point_m - x0) * inv_step
    u = 0.0 if u < 0.0 else (last if u > last else u)
    i = int(u)
    if i == last:
        i -= 1
    f = u - i
    wp = ps[i] + f * (ps[i + 1] - ps[i])
    wq = qs[i] + f * (qs[i + 1] - qs[i])
    norm = wp * point_m + wq * (point_m - x2_m)
    if norm > 0.0:
        return wp / norm, wq / norm
    return _NAN, _NAN


def blend_weight(
    wp: float, wq: float, x2_m: float, noise2: float, via2: float, power: float
) -> float:
    """β of the blended force F = F_modal + β (F_static − F_modal), the least mean-square
    error mix: β = (σ_M² w_m·(w_m − w_s) + V) / P clipped to [0, 1], with the modal weights
    w_m = (p, q), eq. 11's w_s = (1, −1)/x2, σ_M² = ``noise2`` [N²·m²], V = ``via2`` [N²]
    the variance the fitted point's error gives the modal force and P = ``power`` [N²] the
    mean square of F_static − F_modal (0 for P ≤ 0)."""
    inv_x2 = 1.0 / x2_m
    ep, eq = wp - inv_x2, wq + inv_x2  # w_m − w_s
    beta = (noise2 * (wp * ep + wq * eq) + via2) / power if power > 0.0 else 0.0
    return 0.0 if not beta > 0.0 else (1.0 if beta > 1.0 else beta)


def with_model_std(
    point_std_m: float,
    force_std_n: float,
    force_n: float,
    model_point_std_m: float,
    model_force_std_fraction: float,
) -> tuple[float, float]:
    """The noise's 1σ of the contact point [m] and of the force [N] with the model's own
    (``model_point_std_m``, ``model_force_std_fraction`` of the force) in quadrature."""
    return (
        math.sqrt(point_std_m * point_std_m + model_point_std_m * model_point_std_m),
        math.sqrt(force_std_n * force_std_n + (model_force_std_fraction * force_n) ** 2),
    )


def body_load_share(
    sums: tuple[float, float, float, float, float, float],
    arms: tuple[float, float],
    x2_m: float,
    length_m: float,
    prior_nm2: float,
) -> float:
    """The share α in [0, 1] of the rigid beam's body load that leaves the fit's samples
    closest to one line.

    With the load α k θ̈ added to each sample's moments M (k = the arms A(x_i) + p B(x_i)),
    the scatter off a line of normal n̂ is E = Σ w (n̂·M + α (n̂·k) θ̈)². For a given n̂ it is
    least at α (n̂·k) = −(n̂·g)/h (g = Σ w θ̈ M, h = Σ w θ̈²), where E = n̂ᵀ(S − g gᵀ/h) n̂:
    the best line is the principal direction of the scatter S less its part that follows
    θ̈, and α = −(n̂·g)/((n̂·k) h) there — shrunk towards 1 with the weight ``prior_nm2`` of
    the noise (``PRIOR_SAMPLES`` σ_M²) and clipped to [0, 1]. 1 is an object that moves with the
    body (the beam turns with hub and object); 0 one fixed in the world, which the beam
    pinned on it does not follow. While that line is outside the grasp zone (the first
    samples' transient) the share is 1.

    Parameters
    ----------
    sums : tuple of float
        (Σ w M1², Σ w M1 M2, Σ w M2², Σ w θ̈ M1, Σ w θ̈ M2, Σ w θ̈²) without the load
        [N²·m², N·m·rad/s², rad²/s⁴].
    arms : tuple of float
        (k1, k2) [kg·m²].
    x2_m, length_m : float
        x2 and L [m].
    prior_nm2 : float
        The noise's weight [N²·m²].
    """
    a, b, d, g1, g2, hh = sums
    k1, k2 = arms
    if not hh > 0.0:
        return 1.0
    a -= g1 * g1 / hh
    b -= g1 * g2 / hh
    d -= g2 * g2 / hh
    h = 0.5 * (a - d)
    mu = 0.5 * (a + d) + math.sqrt(h * h + b * b)
    u1, u2 = (mu - d, b) if a >= d else (b, mu - a)
    if u1 - u2 == 0.0:
        return 1.0
    fitted = x2_m * u1 / (u1 - u2)
    if not x2_m < fitted < length_m:
        return 1.0
    norm = math.sqrt(u1 * u1 + u2 * u2)
    nk = (u1 * k2 - u2 * k1) / norm
    ng = (u1 * g2 - u2 * g1) / norm
    share = (prior_nm2 - nk * ng) / (nk * nk * hh + prior_nm2)
    return 1.0 if not share < 1.0 else (0.0 if share < 0.0 else share)
