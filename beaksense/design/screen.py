"""The optimiser's figures of candidate rods: the vectorised screen of a whole grid and
the exact evaluation of one candidate.

The screen (:func:`screen_figures`) evaluates every candidate's mass, first contact mode
over its grasp zone, tip deflection and worst predicted total error of x_c over the band
with the closed forms vectorised: σ with the offsets' white share (the gauges' noise,
Σ h² σ², scaled by E Z from the reference section: :func:`section_scale`) and the linear
statics' bias from a dimensionless table (:func:`linear_bias_table`, the elastica without
weight). The first contact mode's βL(λ) is tabulated once (:func:`first_mode_table`),
since ω1 = (βL)² √(EI/ρ)/L² for every rod. :func:`exact_figures` evaluates one candidate
as its own sensor configuration, as ``beaksense design`` predicts it. The search that uses
them is :func:`beaksense.design.optimise.optimise_design`.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from beaksense.config import SensorConfig
from beaksense.design.accuracy import (
    NoiseLevels,
    PushForce,
    auto_zero_offset_covariance,
    auto_zero_weights,
    averaging_fraction,
    point_variance,
    predicted_bias,
)
from beaksense.estimation.contact import point_and_force
from beaksense.estimation.large_deflection import (
    BOUNDARY_MARGIN,
    FORCE_TOLERANCE,
    POINT_TOLERANCE_M,
)
from beaksense.estimation.linear_deflection import tip_deflection_fraction
from beaksense.model.elastica import ElasticaBeam
from beaksense.model.modes import contact_mode_roots

_LAMBDA_TABLE_POINTS = 400
#: Points of the grasp band at which each candidate's error is evaluated.
BAND_POINTS = 25


def first_mode_table() -> tuple[NDArray[np.float64], NDArray[np.float64]]:

    lam = np.linspace(0.01, 1.0, _LAMBDA_TABLE_POINTS)
    return lam, np.array([contact_mode_roots(x, 1)[0] ** 2 for x in lam])


def section_scale(cfg: SensorConfig, reference: SensorConfig) -> float:
    """(E Z)/(E Z)_ref: the factor from the reference rod's gauge noise in N·m to this one's
    for the same strain noise (Z = π d³/32 of the section)."""
    return (cfg.beam.youngs_modulus_pa * section_modulus(cfg)) / (
        reference.beam.youngs_modulus_pa * section_modulus(reference)
    )


def section_modulus(cfg: SensorConfig) -> float:
    d = cfg.beam.diameter_m
    if cfg.beam.second_moment_m4 is not None or d is None:
        d = (64.0 * cfg.beam.second_moment / math.pi) ** 0.25
    return math.pi * d**3 / 32.0


@functools.lru_cache(maxsize=1)
def linear_bias_table() -> tuple[Any, Any]:
    """The linear statics' error against the exact statics, dimensionless, for the screen.

    A rod without weight (ρ g L³/EI → 0) is the same in units of L and EI: at the gauge
    ratio ξ = x2/L, the contact μ = (a − x2)/(L − x2) of the zone and the linear tip
    deflection v = F a² (3L − a)/(6 EI L), eqs. 10–12 on the elastica's moments miss the
    point by L δ(ξ, μ, v) and the force by F ρ(ξ, μ, v), both of second order in v: the
    table holds δ and ρ at v = 0.05 and 0.1 and (bilinear in ξ, μ) gives A v² + B v⁴.
    Returns two interpolators (ξ, μ) → (A, B), for δ and ρ.
    """

    xis = np.linspace(0.02, 0.95, 16)
    mus = np.linspace(0.0, 1.0, 17)
    vs = np.array([0.05, 0.1])
    coef_d = np.zeros((xis.size, mus.size, 2))
    coef_r = np.zeros((xis.size, mus.size, 2))
    basis = np.column_stack([vs**2, vs**4])
    for i, xi in enumerate(xis.tolist()):
        beam = ElasticaBeam(
            length_m=1.0, x2_m=xi, flexural_rigidity_nm2=1.0, gravity_per_length_n_m=0.0
        )
        lam = xi + (1.0 - xi) * np.maximum(mus, 1e-3)
        M, V = np.meshgrid(lam, vs, indexing="ij")
        force = V * 6.0 / (M * M * (3.0 - M))
        sol = beam.solve(M, force, 0.0, strict=False)
        m1, m2 = sol.gamma1_nm, sol.gamma2_nm
        x_lin, f_lin = point_and_force(m1, m2, xi)  # eqs. 11–12 without weight
        d = x_lin - M
        r = f_lin / force - 1.0
        coef_d[i] = np.linalg.solve(basis, d.T).T
        coef_r[i] = np.linalg.solve(basis, r.T).T
    return functools.partial(_bilinear, xis, mus, coef_d), functools.partial(
        _bilinear, xis, mus, coef_r
    )


def _bilinear(xs: NDArray, ys: NDArray, values: NDArray, x: NDArray, y: NDArray) -> NDArray:
    """Bilinear interpolation on the regular grid (xs, ys) of ``values`` (…, k), clamped
    to the grid's ends; x, y broadcast together; shape (…, k)."""
    u = np.clip((x - xs[0]) / (xs[1] - xs[0]), 0.0, xs.size - 1.000001)
    v = np.clip((y - ys[0]) / (ys[1] - ys[0]), 0.0, ys.size - 1.000001)
    i, j = u.astype(int), v.astype(int)
    fu, fv = (u - i)[..., None], (v - j)[..., None]
    return (
        values[i, j] * (1 - fu) * (1 - fv)
        + values[i + 1, j] * fu * (1 - fv)
        + values[i, j + 1] * (1 - fu) * fv
        + values[i + 1, j + 1] * fu * fv
    )


def screen_bias(
    statics: str, a: NDArray, F: NDArray, EI: NDArray, L: NDArray, x2: NDArray
) -> NDArray:
    """The screen's |bias| of x_c [m] (candidates × band points): the linear statics' error
    of :func:`linear_bias_table` (``"linear"``; ``"auto"`` inside its validity region),
    0 with ``"elastica"``."""
    if statics == "elastica":
        return np.zeros(np.broadcast_shapes(a.shape, F.shape))

    point, force = linear_bias_table()
    Lc, x2c, EIc = L[:, None], x2[:, None], EI[:, None]
    xi = np.broadcast_to(x2c / Lc, F.shape)
    mu = np.broadcast_to((a - x2c) / (Lc - x2c), F.shape)
    v = tip_deflection_fraction(F, a, Lc, EIc)
    cd, cr = point(xi, mu), force(xi, mu)
    v2 = v * v
    bias = np.abs(Lc * (cd[..., 0] * v2 + cd[..., 1] * v2 * v2))
    if statics == "auto":
        rho = np.abs(cr[..., 0] * v2 + cr[..., 1] * v2 * v2)
        linear = (bias <= BOUNDARY_MARGIN * POINT_TOLERANCE_M) & (
            rho <= BOUNDARY_MARGIN * FORCE_TOLERANCE
        )
        bias = np.where(linear, bias, 0.0)
    return bias


def screen_figures(
    cfg: SensorConfig,
    noise_ref: NoiseLevels,
    z_ref: float,
    band: tuple[float, float],
    push: PushForce,
    mat_E: NDArray,
    mat_rho: NDArray,
    d: NDArray,
    L: NDArray,
    x2: NDArray,
    max_force_n: float | None,
    table: tuple[NDArray, NDArray],
    free_motion_s: float | None,
    bias_rows: Any = None,
) -> dict[str, NDArray]:
    """The screen's vectorised figures of candidates (1-D arrays of equal length);
    ``bias_rows(mass, w_min, w_max, defl)`` selects the candidates whose bias is computed
    (the others' is 0: infeasible anyway)."""
    g = cfg.environment.gravity_m_s2
    EI = mat_E * math.pi * d**4 / 64.0
    rho = mat_rho * math.pi * d**2 / 4.0
    mass = rho * L
    # moment noise scales with E Z (same strain noise)
    scale = mat_E * math.pi * d**3 / 32.0 / z_ref
    a = np.linspace(band[0], band[1], BAND_POINTS)[None, :]
    F = push.force_n(EI[:, None], a)
    # attitude noise: horizontal grasp, its first-order effect is zero
    gauges = NoiseLevels(noise_ref.gauge1_std_nm, noise_ref.gauge2_std_nm, 0.0)
    # the offsets' white share, Σ h² σ² per gauge (the angle noise's: the exact stage)
    h2 = float(np.sum(auto_zero_weights(cfg, free_motion_s) ** 2))
    cov = np.diag([noise_ref.gauge1_std_nm**2 * h2, noise_ref.gauge2_std_nm**2 * h2])
    var = point_variance(
        a,
        F,
        x2[:, None],
        L[:, None],
        (rho * g)[:, None],
        gauges,
        averaging_fraction(cfg, cfg.estimator.method),
        cov,
    )
    var = var * (scale**2)[:, None]
    method = cfg.estimator.method
    statics = "linear" if method == "paper" else cfg.estimator.statics
    # first contact mode over [x2, L]
    lam, beta2 = table
    freq_scale = np.sqrt(EI / rho) / L**2
    in_zone = lam[None, :] >= (x2 / L)[:, None] - 1e-12
    b = np.where(in_zone, beta2[None, :], np.nan)
    w_min = np.nanmin(b, axis=1) * freq_scale
    w_max = np.nanmax(b, axis=1) * freq_scale
    # tip deflection at the largest expected force, every point of the band
    Fd = F if max_force_n is None else np.full_like(F, max_force_n)
    Lc = L[:, None]
    tip = Fd * a * a * (3.0 * Lc - a) / (6.0 * EI[:, None]) - (rho * g)[:, None] * Lc**4 / (
        8.0 * EI[:, None]
    )
    defl = np.max(np.abs(tip) / Lc, axis=1)
    # the bias only where the candidate can be feasible (the screen's costliest part)
    rows = np.arange(L.size)
    if bias_rows is not None:
        rows = rows[bias_rows(mass, w_min, w_max, defl)]
    bias = np.zeros_like(var)
    bias[rows] = screen_bias(statics, a, F[rows], EI[rows], L[rows], x2[rows])
    total = np.sqrt(var + bias * bias)
    k = np.argmax(total, axis=1)
    rows = np.arange(total.shape[0])
    return {
        "mass": mass,
        "worst": np.sqrt(np.max(var, axis=1)),
        "bias": np.max(bias, axis=1),
        "total": total[rows, k],
        "w_min": w_min,
        "w_max": w_max,
        "defl": defl,
    }


def exact_figures(
    cfg: SensorConfig,
    candidate_cfg: SensorConfig,
    noise: NoiseLevels,
    band_m: tuple[float, float],
    push: PushForce,
    free_motion_s: float | None = 1.0,
) -> tuple[float, float, float]:
    """(worst total error, worst σ, worst |bias|) of x_c [m] over the band for one sensor,
    with ``beaksense design``'s prediction: σ of :func:`~beaksense.design.accuracy.point_variance`
    (the method's averaging, the auto-zero's offset covariance through the sensor's own
    free-motion model) and the bias of :func:`~beaksense.design.accuracy.predicted_bias`.
    ``noise`` is on the reference ``cfg``'s section and is scaled by E Z."""
    scaled = noise.scaled(section_scale(candidate_cfg, cfg))
    a = np.linspace(band_m[0], band_m[1], BAND_POINTS)
    F = push.force_n(candidate_cfg.flexural_rigidity_nm2, a)
    cov = auto_zero_offset_covariance(candidate_cfg, scaled, free_motion_s)
    var = point_variance(
        a,
        F,
        candidate_cfg.gauges.x2_m,
        candidate_cfg.length_m,
        candidate_cfg.linear_density_kg_m * candidate_cfg.environment.gravity_m_s2,
        NoiseLevels(scaled.gauge1_std_nm, scaled.gauge2_std_nm, 0.0),
        averaging_fraction(candidate_cfg, candidate_cfg.estimator.method),
        cov,
    )
    # (the contact point's bias does not depend on the force's weights: eq. 11's are
    # the quickest to set up)
    bias, _ = predicted_bias(candidate_cfg.with_values(estimator__force_model="static"), a, F)
    total = np.sqrt(var + bias * bias)
    return float(np.max(total)), float(np.sqrt(np.max(var))), float(np.max(np.abs(bias)))


__all__ = [
    "BAND_POINTS",
    "exact_figures",
    "first_mode_table",
    "linear_bias_table",
    "screen_bias",
    "screen_figures",
    "section_modulus",
    "section_scale",
]
