"""Predicted 1σ contact-point and force errors: first-order propagation of sensor noise
through the estimator's equations (paper eqs. 10–12).

With the gravity-free moments M1 = Γ1 + ρ g cos θu L²/2 = F x_c and
M2 = Γ2 + ρ g cos θu (L − x2)²/2 = F (x_c − x2) (paper eq. 9 without offsets), eqs. 11–12
read F = (M1 − M2)/x2 and x_c = x2 M1/(M1 − M2). Their first derivatives at the true
contact (x_c = a, force F) are

    ∂x_c/∂Γ1 = −(a − x2)/(F x2),   ∂x_c/∂Γ2 = a/(F x2),   ∂F/∂Γ1 = −∂F/∂Γ2 = 1/x2,

and, through gravity, ∂M1/∂θu = −ρ g sin θu L²/2, ∂F/∂θu = −ρ g sin θu (L − x2/2),
∂x_c/∂θu = (∂M1/∂θu − a ∂F/∂θu)/F. For independent white noise of per-sample variances
σ1², σ2² on the gauges and σθ² on θu, one sample has

    σ_x² = [σ1² (a − x2)² + σ2² a² ] / (F x2)² + (∂x_c/∂θu)² σθ²
    σ_F² = (σ1² + σ2²) / x2² + (∂F/∂θu)² σθ²,

which for σ1 = σ2 = σ_M is the textbook two-gauge result σ_M √(a² + (a − x2)²)/(F x2).

The estimators average: the paper's low-pass filter y_k = α y_{k−1} + (1 − α) u_k
(α = exp(−ωc T)) leaves a fraction (1 − α)/(1 + α) of the variance of white noise in
steady state, and the beaksense tracker's exponential memory (its λ = exp(−T/τ),
τ = ``point_memory_s``) weights the samples the same way, so its settled fit has the
same fraction, Σw²/(Σw)². The beaksense force uses the tracker's own weights (p, q)
(:func:`beaksense.estimation.tracking.modal_weights`, blended by
:func:`~beaksense.estimation.tracking.blend_weight`), σ_F² = p² σ1² + q² σ2² before
averaging; since they are taken at the fitted x_c, the fit's error moves the force by
−F (p + q) δx_c, which the settled force averages a second time (the cross and
double-average fractions of the exponential memory: (1 − λ)³/(1 − λ²)² and
(1 − λ)⁴ (1 + λ²)/(1 − λ²)³). The blend's β divides two running estimates — the noise
level the auto-zero learned and the power of F_static − F_modal over
:data:`~beaksense.estimation.tracking.RING_MEMORY_S` — and, the least-noise mix being a
minimum, their spread adds to σ_F (:func:`blend_spread`: up to 4 % at 5 ms sampling).
All are steady-state values: a hold long against 1/ωc (or τ) after the push.

The beaksense method removes gauge offsets it estimated online in free motion
(auto-zero); their error b is common to every sample of a grasp and adds c Σ_b cᵀ to
σ_x² (c = ∂x_c/∂Γ), unaveraged. The auto-zero averages the residues of its *open-loop*
free-motion model, and these hold, beside the gauges' noise, the model's response to the
IMU's noise on its input angle — far larger per sample than the gauges' noise, coloured,
common to both gauges (:func:`auto_zero_offset_covariance`): Σ_b is a full 2×2 matrix.

The estimator reports its 1σ with its model's own in quadrature (``model_point_std_m``,
``model_force_std_fraction``; :func:`reported_errors`); the statics' systematic error is
:func:`predicted_bias`. ADC quantisation is counted as white noise of variance q²/12, which
holds when the gauge noise dithers it (σ ≳ q/2); constant offsets and gain errors are
biases, not part of σ, and so is the encoder's quantisation (a fixed sequence along a
given move).

The noise levels are in :mod:`beaksense.design.noise`, the auto-zero's offsets in
:mod:`beaksense.design.auto_zero` and the statics' bias in
:mod:`beaksense.design.statics_bias` (all importable from here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from beaksense.config import SensorConfig
from beaksense.design.auto_zero import (
    auto_zero_offset_covariance,
    auto_zero_offset_std,
    auto_zero_residue_std,
    auto_zero_weights,
)
from beaksense.design.noise import NoiseLevels, scaled_sensor_model, sensor_model_from_name
from beaksense.design.statics_bias import predicted_bias
from beaksense.errors import UsageError
from beaksense.estimation.linear_deflection import DEFLECTION_LIMIT_FRACTION
from beaksense.estimation.lowpass import lowpass_coefficients, steady_noise_fraction
from beaksense.estimation.memory import memory_factor as pole
from beaksense.estimation.tracking import (
    DELAY_SAMPLES,
    NOISE_MIN_WEIGHT,
    RING_MEMORY_S,
    blend_weight,
    modal_weights,
    running_weight,
    weight_grid,
    with_model_std,
)
from beaksense.model.modes import modal_force_weights

#: Estimator methods the prediction covers (``[estimator] method``).
METHODS = ("paper", "beaksense")


def variance_fraction(sample_period_s: float, time_constant_s: float) -> float:
    """(1 − α)/(1 + α), α = exp(−T/τ): the share of a white noise's variance left after a
    first-order low-pass of time constant τ (or an exponential memory of τ) in steady state.
    """
    if not (sample_period_s > 0 and time_constant_s > 0):
        raise UsageError("sample period and time constant must be > 0")
    return steady_noise_fraction(pole(sample_period_s, time_constant_s))


def _modal_weights(cfg: SensorConfig, points_m: NDArray[np.float64]) -> NDArray[np.float64]:
    """The tracker's modal force weights (p, q) at each point, shape (n, 2): its own table
    and lookup (:func:`~beaksense.estimation.tracking.modal_weights`)."""

    grid = weight_grid(modal_force_weights(cfg))
    x2 = cfg.gauges.x2_m
    return np.array([modal_weights(grid, x, x2) for x in points_m.tolist()]).reshape(-1, 2)


def force_weights(
    cfg: SensorConfig,
    points_m: ArrayLike,
    method: str,
    *,
    noise2_nm2: float = 1.0,
    via2_n2: ArrayLike = 0.0,
    noise_factor: float = 1.0,
    power_factor: float = 1.0,
) -> NDArray[np.float64]:
    """Weights (p, q) of the force F = p M1 + q M2 the method uses, shape (n, 2):
    eq. 11 (1/x2, −1/x2) for ``paper`` and ``force_model = "static"``, the tracker's
    modal weights w_m at x_c (:func:`beaksense.estimation.tracking.modal_weights`) for
    ``"modal"``, and for ``"blend"`` the mix the tracker settles to once the ring has died
    out, (1 − β) w_m + β w_s, with the tracker's β
    (:func:`beaksense.estimation.tracking.blend_weight`) at the mean square the difference
    of the two forces then has, P = σ_M² |w_m − w_s|² + V (noise only, no ring).

    Parameters
    ----------
    noise2_nm2 : float
        σ_M² of the gauges [N²·m²] (the tracker's single noise level).
    via2_n2 : array_like
        V = (F (p + q) σ_x)² [N²] per point: the variance that the fitted point's error
        gives the modal force (0: β = w_m·(w_m − w_s) / |w_m − w_s|², the least-norm mix).
    noise_factor, power_factor : float
        The tracker's estimates of σ_M² and of P relative to the truth (1: exact; the
        nodes of :func:`blend_spread`).
    """
    a = np.atleast_1d(np.asarray(points_m, dtype=float))
    x2 = cfg.gauges.x2_m
    if method == "paper" or cfg.estimator.force_model == "static":
        return np.column_stack([np.full(a.shape, 1.0 / x2), np.full(a.shape, -1.0 / x2)])
    w = _modal_weights(cfg, a)
    if cfg.estimator.force_model == "blend":
        via2 = np.broadcast_to(np.asarray(via2_n2, dtype=float), a.shape)
        ep, eq = w[:, 0] - 1.0 / x2, w[:, 1] + 1.0 / x2  # w_m − w_s
        power = noise2_nm2 * (ep * ep + eq * eq) + via2
        beta = np.array(
            [
                blend_weight(p, q, x2, noise2_nm2 * noise_factor, v, pw * power_factor)
                for p, q, v, pw in zip(
                    w[:, 0].tolist(), w[:, 1].tolist(), via2.tolist(), power.tolist(), strict=True
                )
            ]
        )
        w = np.column_stack([w[:, 0] - beta * ep, w[:, 1] - beta * eq])
    return w


def memory_factor(cfg: SensorConfig) -> float:
    """λ = exp(−T / ``point_memory_s``), the tracker's weight of a sample one period older
    (:attr:`beaksense.estimation.tracking.TrackerSettings.memory_factor`)."""
    est = cfg.estimator
    return pole(est.sample_period_s, est.point_memory_s)


def averaging_fraction(cfg: SensorConfig, method: str) -> float:
    """Variance fraction of the method's averaging: the low-pass at ``cutoff_rad_s``
    (``paper``) or the fit memory ``point_memory_s`` (``beaksense``: (1 − λ)/(1 + λ) with
    the tracker's λ, :func:`memory_factor`)."""
    est = cfg.estimator
    if method == "paper":  # the filter's own pole a = exp(−ωc T) (lowpass_coefficients)
        if not (est.sample_period_s > 0 and est.cutoff_rad_s > 0):
            raise UsageError("sample period and cut-off must be > 0")
        return steady_noise_fraction(lowpass_coefficients(est.cutoff_rad_s, est.sample_period_s)[1])
    if method == "beaksense":
        return steady_noise_fraction(memory_factor(cfg))
    raise UsageError(f"unknown estimator method {method!r} (known: {', '.join(METHODS)})")


def point_variance_per_sample(
    points_m: ArrayLike,
    forces_n: ArrayLike,
    x2_m: ArrayLike,
    length_m: ArrayLike,
    gravity_per_length_n_m: ArrayLike,
    noise: NoiseLevels,
    attitude_rad: float = 0.0,
) -> NDArray[np.float64]:
    """σ_x² [m²] of one sample's x_c (eqs. 10–12 linearised, module doc), element-wise
    over arrays of designs and contacts: a, F, x2, L and ρ g broadcast together."""
    a, F = np.asarray(points_m, dtype=float), np.asarray(forces_n, dtype=float)
    x2, L = np.asarray(x2_m, dtype=float), np.asarray(length_m, dtype=float)
    rho_g = np.asarray(gravity_per_length_n_m, dtype=float)
    s1, s2, st = noise.gauge1_std_nm, noise.gauge2_std_nm, noise.attitude_std_rad
    # gravity's sensitivity to θu (eqs. 10, 11)
    dm1 = -rho_g * math.sin(attitude_rad) * L * L / 2.0
    dF = -rho_g * math.sin(attitude_rad) * (L - x2 / 2.0)
    dx = (dm1 - a * dF) / F
    return (s1**2 * (a - x2) ** 2 + s2**2 * a**2) / (F * x2) ** 2 + dx**2 * st**2


def point_variance(
    points_m: ArrayLike,
    forces_n: ArrayLike,
    x2_m: ArrayLike,
    length_m: ArrayLike,
    gravity_per_length_n_m: ArrayLike,
    noise: NoiseLevels,
    fraction: ArrayLike,
    offset_covariance_nm2: ArrayLike | None = None,
    attitude_rad: float = 0.0,
) -> NDArray[np.float64]:
    """σ_x² [m²] of the settled contact point, element-wise over arrays of designs and
    contacts (a, F, x2, L, ρ g and the averaging's variance ``fraction`` broadcast
    together): one sample's variance (:func:`point_variance_per_sample`) times the
    averaging's fraction, plus the removed offsets' error (covariance Σ, common to every
    sample, not averaged) through ∂x_c/∂Γ = (−(a − x2), a)/(F x2)."""
    a, F = np.asarray(points_m, dtype=float), np.asarray(forces_n, dtype=float)
    x2 = np.asarray(x2_m, dtype=float)
    var = point_variance_per_sample(a, F, x2, length_m, gravity_per_length_n_m, noise, attitude_rad)
    var = var * np.asarray(fraction, dtype=float)
    if offset_covariance_nm2 is not None:
        cov = np.asarray(offset_covariance_nm2, dtype=float)
        var = var + _quadratic(-(a - x2) / (F * x2), a / (F * x2), cov)
    return var


def predicted_errors(
    cfg: SensorConfig,
    noise: NoiseLevels,
    points_m: ArrayLike,
    forces_n: ArrayLike,
    *,
    method: str | None = None,
    attitude_rad: float = 0.0,
    offset_std_nm: tuple[float, float] = (0.0, 0.0),
    offset_covariance_nm2: ArrayLike | None = None,
    free_motion_s: float | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Predicted steady-state 1σ of the contact point and of the force (see module doc).

    Parameters
    ----------
    cfg : SensorConfig
    noise : NoiseLevels
        Per-sample noise of the readings.
    points_m, forces_n : array_like
        True contact points a in (x2, L] [m] and forces F > 0 [N] (broadcast together).
    method : str, optional
        ``"paper"`` or ``"beaksense"``; default ``cfg.estimator.method``.
    attitude_rad : float
        θu of the held grasp [rad] (gravity's sensitivity to θu noise is ρ g sin θu).
    offset_std_nm : (float, float)
        1σ of the gauge offsets the estimator removed (:func:`auto_zero_offset_std`); an
        offset error is common to every sample of the grasp, so it is not averaged.
    offset_covariance_nm2 : array_like, optional
        Their 2×2 covariance instead [N²·m²] (:func:`auto_zero_offset_covariance`: the
        free-motion model's response to the angle noise makes them correlated).
    free_motion_s : float, optional
        Free motion before the grasp [s], over which the tracker's noise level was learned
        (the spread of the blend, :func:`blend_spread`; None: a long one).

    Returns
    -------
    (σ_x [m], σ_F [N]) : tuple of ndarray
    """
    method = method or cfg.estimator.method
    a, F = np.broadcast_arrays(np.asarray(points_m, dtype=float), np.asarray(forces_n, dtype=float))
    L, x2 = cfg.length_m, cfg.gauges.x2_m
    rho_g = cfg.linear_density_kg_m * cfg.environment.gravity_m_s2
    s1, s2, st = noise.gauge1_std_nm, noise.gauge2_std_nm, noise.attitude_std_rad
    if offset_covariance_nm2 is None:
        b1, b2 = offset_std_nm
        cov = np.diag([b1 * b1, b2 * b2])
    else:
        cov = np.asarray(offset_covariance_nm2, dtype=float)
    r = averaging_fraction(cfg, method)
    var_x = point_variance(a, F, x2, L, rho_g, noise, r, cov, attitude_rad)
    dF = -rho_g * math.sin(attitude_rad) * (L - x2 / 2.0)
    c1, c2 = -(a - x2) / (F * x2), a / (F * x2)  # ∂x_c/∂Γ1, ∂x_c/∂Γ2
    lam = memory_factor(cfg) if method == "beaksense" else 0.0

    def force_variance(p: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.float64]:
        var = (p**2 * s1**2 + q**2 * s2**2 + dF**2 * st**2) * r
        gamma = 0.0
        if method == "beaksense":
            # The modal weights are taken at the fitted x_c, whose error is the memory's
            # average of the per-sample c·n (c = ∂x_c/∂Γ); F then moves by −γ δx_c with
            # γ = F (p + q). The settled force averages that once more (a double average).
            r12 = (1.0 - lam) ** 3 / (1.0 - lam * lam) ** 2
            r22 = (1.0 - lam) ** 4 * (1.0 + lam * lam) / (1.0 - lam * lam) ** 3
            gamma = F * (p + q)
            wc = p * c1 * s1**2 + q * c2 * s2**2
            cc = c1 * c1 * s1**2 + c2 * c2 * s2**2
            var = var - 2.0 * gamma * wc * r12 + gamma**2 * cc * r22
        return var + _quadratic(p - gamma * c1, q - gamma * c2, cov)

    if method == "beaksense" and cfg.estimator.force_model == "blend":
        # the tracker's β at the noise level it learned and the ring power it measures,
        # both running means: the force's variance averaged over their spread
        # (:func:`blend_spread`); the V term weighs the fitted point's error
        # (V = (F (p + q) σ_x)², at the settled σ_x)
        wm = _modal_weights(cfg, a.ravel()).reshape(*a.shape, 2)
        via2 = (F * (wm[..., 0] + wm[..., 1])) ** 2 * var_x
        noise2 = 0.5 * (s1 * s1 + s2 * s2)  # the tracker's one noise level
        var_F = np.zeros_like(var_x)
        for noise_factor, power_factor, share in blend_spread(cfg, free_motion_s):
            w = force_weights(
                cfg,
                a.ravel(),
                method,
                noise2_nm2=noise2,
                via2_n2=via2.ravel(),
                noise_factor=noise_factor,
                power_factor=power_factor,
            ).reshape(*a.shape, 2)
            var_F = var_F + share * force_variance(w[..., 0], w[..., 1])
    else:
        w = force_weights(cfg, a.ravel(), method).reshape(*a.shape, 2)
        var_F = force_variance(w[..., 0], w[..., 1])
    return np.sqrt(var_x), np.sqrt(var_F)


def blend_spread(
    cfg: SensorConfig, free_motion_s: float | None = None, nodes: int = 24
) -> list[tuple[float, float, float]]:
    """The spread of the two running means the tracker's blend β is made of, as quadrature
    nodes (noise-level factor, ring-power factor, weight) whose weights sum to 1.

    β = (σ̂_M² w_m·(w_m − w_s) + V) / P̂ (:func:`~beaksense.estimation.tracking.blend_weight`)
    divides two estimates: P̂, the mean square of F_static − F_modal over an exponential
    memory of :data:`~beaksense.estimation.tracking.RING_MEMORY_S` (λ_r = exp(−T/τ_r)), and
    σ̂_M², the auto-zero's running mean of (Δ³Γ1² + Δ³Γ2²)/40 over the free motion (the
    weights of :func:`~beaksense.estimation.tracking.running_weight` down to
    :data:`~beaksense.estimation.tracking.NOISE_MIN_WEIGHT`; 0 spread with a fixed
    ``gauge_noise_std_nm``). For white Gaussian noise P̂/P is Gamma distributed with mean 1
    and relative variance v_P = 2 (1 − λ_r)/(1 + λ_r), and σ̂_M²/σ_M² has relative variance
    v_N = 2.31 Σ h_k² (2.31 = Σ_τ ρ(τ)² for the third difference's autocorrelation ρ, the
    same for the squares of Gaussian values). Since the least-norm mix minimises the
    force's variance over β, any spread of β adds to it: |w_m − w_s|² E[(β − β*)²] per
    sample (with E[1/P̂] > 1/P also a bias of β). ``nodes`` midpoint quantiles of each.
    """
    from scipy import stats

    est = cfg.estimator
    T = est.sample_period_s
    lam_r = pole(T, RING_MEMORY_S)
    v_p = 2.0 * steady_noise_fraction(lam_r)
    v_n = 0.0
    if est.gauge_noise_std_nm <= 0.0:
        if free_motion_s is None:
            v_n = NOISE_MIN_WEIGHT / (2.0 - NOISE_MIN_WEIGHT)
        else:
            m = max(int(free_motion_s / T) - DELAY_SAMPLES - 3, 1)
            w = np.array([running_weight(float(k), NOISE_MIN_WEIGHT) for k in range(1, m + 1)])
            keep = np.concatenate((np.cumprod((1.0 - w)[:0:-1])[::-1], [1.0]))
            v_n = float(np.sum((w * keep) ** 2))
        v_n *= 2.31
    u = (np.arange(nodes) + 0.5) / nodes
    power = stats.gamma.ppf(u, a=1.0 / v_p, scale=v_p)
    noise = 1.0 + math.sqrt(v_n) * stats.norm.ppf(u) if v_n > 0.0 else np.ones(1)
    share = 1.0 / (power.size * noise.size)
    return [(float(n), float(p), share) for n in noise for p in power]


def design_errors(
    cfg: SensorConfig,
    noise: NoiseLevels,
    points_m: ArrayLike,
    push: PushForce,
    *,
    method: str | None = None,
    free_motion_s: float | None = 1.0,
    attitude_rad: float = 0.0,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """What ``beaksense design`` predicts at contact points: (F [N], σ_x [m], σ_F [N]).

    The force of the push (:class:`PushForce`), and the settled estimate's 1σ of
    :func:`predicted_errors` with, for the beaksense method, the offsets its auto-zero
    learned over ``free_motion_s`` of free motion (:func:`auto_zero_offset_covariance`;
    None: a long one). The noise's share only: the estimator reports these with its
    model's own 1σ in quadrature (:func:`reported_errors`).
    """
    method = method or cfg.estimator.method
    a = np.asarray(points_m, dtype=float)
    force = push.force_n(cfg.flexural_rigidity_nm2, a)
    cov = auto_zero_offset_covariance(
        cfg.with_values(estimator__method=method), noise, free_motion_s
    )
    sx, sf = predicted_errors(
        cfg,
        noise,
        a,
        force,
        method=method,
        attitude_rad=attitude_rad,
        offset_covariance_nm2=cov,
        free_motion_s=free_motion_s,
    )
    return force, sx, sf


def reported_errors(
    cfg: SensorConfig,
    point_std_m: ArrayLike,
    force_std_n: ArrayLike,
    forces_n: ArrayLike,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The 1σ the beaksense estimator reports for a noise σ: with its model's own
    (``model_point_std_m``, ``model_force_std_fraction``) in quadrature, as the tracker adds
    it (:func:`beaksense.estimation.tracking.with_model_std`)."""

    est = cfg.estimator
    sx, sf, F = np.broadcast_arrays(
        np.asarray(point_std_m, dtype=float),
        np.asarray(force_std_n, dtype=float),
        np.asarray(forces_n, dtype=float),
    )
    pairs = [
        with_model_std(x, f, g, est.model_point_std_m, est.model_force_std_fraction)
        for x, f, g in zip(
            sx.ravel().tolist(), sf.ravel().tolist(), F.ravel().tolist(), strict=True
        )
    ]
    out = np.array(pairs, dtype=float).reshape(*sx.shape, 2)
    return out[..., 0], out[..., 1]


def _quadratic(u: ArrayLike, v: ArrayLike, cov: NDArray[np.float64]) -> NDArray[np.float64]:
    """(u, v) Σ (u, v)ᵀ element-wise: the variance of u b1 + v b2 for offsets of covariance Σ."""
    u, v = np.asarray(u, dtype=float), np.asarray(v, dtype=float)
    return cov[0, 0] * u * u + 2.0 * cov[0, 1] * u * v + cov[1, 1] * v * v


@dataclass(frozen=True)
class PushForce:
    """The force of the paper's manoeuvre: the motor pushes Δθ past first contact.

    The rigid line moves by a Δθ at the contact point a; the beam's deflection there,
    F a³/(3 EI), and the servo's yield under the contact moment, F a / k_s, take it up:

        F = Δθ / (a²/(3 EI) + a/k_s)

    (theory: F = 3 EI Δθ / a² for a rigid servo). With the prototype, Δθ = 10° and
    k_s = 0.6 N·m/rad this gives the paper's Table II forces within 6 %.

    Attributes
    ----------
    push_rad : float
        Δθ [rad].
    servo_stiffness_nm_rad : float
        k_s [N·m/rad]; ``math.inf`` for a rigid servo.
    """

    push_rad: float = math.radians(10.0)
    servo_stiffness_nm_rad: float = 0.6

    def __post_init__(self) -> None:
        if not (math.isfinite(self.push_rad) and self.push_rad > 0):
            raise UsageError(f"push {self.push_rad} rad must be > 0")
        if not self.servo_stiffness_nm_rad > 0:
            raise UsageError(f"servo stiffness {self.servo_stiffness_nm_rad} must be > 0")

    def force_n(self, flexural_rigidity_nm2: ArrayLike, points_m: ArrayLike) -> NDArray:
        """F [N] at contact points a [m] for a beam of rigidity EI [N·m²]."""
        a = np.asarray(points_m, dtype=float)
        ei = np.asarray(flexural_rigidity_nm2, dtype=float)
        return self.push_rad / (a * a / (3.0 * ei) + a / self.servo_stiffness_nm_rad)


def deflection_limited_force_n(cfg: SensorConfig, points_m: ArrayLike) -> NDArray[np.float64]:
    """Largest force [N] at x_c whose tip deflection stays within 10 % of L (hypothesis 1),
    horizontal: w(L) = F a² (3L − a)/(6 EI) − K L⁴/8 ≤ 0.1 L (theory §4)."""
    a = np.asarray(points_m, dtype=float)
    L, ei = cfg.length_m, cfg.flexural_rigidity_nm2
    sag = cfg.gravity_stiffness(0.0) * L**4 / 8.0
    return (DEFLECTION_LIMIT_FRACTION * L + sag) * 6.0 * ei / (a * a * (3.0 * L - a))


__all__ = [
    "METHODS",
    "NoiseLevels",
    "PushForce",
    "auto_zero_offset_covariance",
    "auto_zero_offset_std",
    "auto_zero_residue_std",
    "auto_zero_weights",
    "averaging_fraction",
    "blend_spread",
    "deflection_limited_force_n",
    "design_errors",
    "force_weights",
    "memory_factor",
    "point_variance",
    "point_variance_per_sample",
    "predicted_bias",
    "predicted_errors",
    "reported_errors",
    "scaled_sensor_model",
    "sensor_model_from_name",
    "variance_fraction",
]
