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
steady state, and the beaksense tracker's exponential memory (α = exp(−T/τ),
τ = ``point_memory_s``) weights the samples the same way, so its settled fit has the
same fraction, Σw²/(Σw)². The beaksense force uses the modal weights (p, q),
σ_F² = p² σ1² + q² σ2² before averaging; since they are taken at the fitted x_c, the
fit's error moves the force by −F (p + q) δx_c, which the settled force averages a second
time (the cross and double-average fractions of the exponential memory λ:
(1 − λ)³/(1 − λ²)² and (1 − λ)⁴ (1 + λ²)/(1 − λ²)³). Both are steady-state values: a hold long
against 1/ωc (or τ) after the push.

The beaksense method removes gauge offsets it estimated online in free motion
(auto-zero); their error b is common to every sample of a grasp and adds
(∂x_c/∂Γ1)² σ_b1² + (∂x_c/∂Γ2)² σ_b2² to σ_x², unaveraged (:func:`auto_zero_offset_std`
gives σ_b after a given free motion).

ADC quantisation is counted as white noise of variance q²/12, which holds when the
gauge noise dithers it (σ ≳ q/2); constant offsets and gain errors are biases, not part
of σ, and so is the encoder's quantisation at a held angle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from beaksense.config import SensorConfig
from beaksense.errors import UsageError
from beaksense.sim.sensors import NOISE_PRESETS, SensorModel, sensor_model_from_options

#: Estimator methods the prediction covers (``[estimator] method``).
METHODS = ("paper", "beaksense")


@dataclass(frozen=True)
class NoiseLevels:
    """Per-sample white-noise levels the estimator sees.

    Attributes
    ----------
    gauge1_std_nm, gauge2_std_nm : float
        1σ of Γ1 and Γ2 per sample [N·m], quantisation included.
    attitude_std_rad : float
        1σ of θu per sample [rad] (the IMU's white noise).
    """

    gauge1_std_nm: float = 0.0
    gauge2_std_nm: float = 0.0
    attitude_std_rad: float = 0.0

    @classmethod
    def from_sensor_model(cls, model: SensorModel) -> NoiseLevels:
        """Levels of a simulator :class:`~beaksense.sim.sensors.SensorModel`:
        σ² = σ_noise² + q²/12 per gauge (q the ADC step), the IMU's σ on θu."""

        def std(noise: float, step: float) -> float:
            return math.sqrt(noise * noise + step * step / 12.0)

        g1, g2 = model.gauge1, model.gauge2
        return cls(
            std(g1.noise_std_nm, g1.adc_step_nm),
            std(g2.noise_std_nm, g2.adc_step_nm),
            model.imu_noise_std_rad,
        )

    def scaled(self, factor: float) -> NoiseLevels:
        """The gauge levels times ``factor`` (same strain noise on another section)."""
        return NoiseLevels(
            self.gauge1_std_nm * factor, self.gauge2_std_nm * factor, self.attitude_std_rad
        )


def sensor_model_from_name(spec: str) -> SensorModel:
    """A sensor model from a preset name (``typical``, ``off``) or ``key=value`` pairs
    separated by commas, as ``beaksense simulate --noise`` takes them.

    Raises
    ------
    UsageError
        An unknown preset, key or a value that is not a number or on/off.
    """
    options: dict[str, object] = {}
    for part in (p.strip() for p in spec.split(",")):
        if not part:
            continue
        if "=" not in part:
            if part not in NOISE_PRESETS:
                raise UsageError(
                    f"--noise: {part!r} is neither a preset ({', '.join(NOISE_PRESETS)}) "
                    "nor key=value"
                )
            options.update(NOISE_PRESETS[part])
            continue
        key, _, raw = part.partition("=")
        raw = raw.strip().lower()
        if raw in ("on", "true", "yes", "off", "false", "no"):
            options[key.strip()] = raw in ("on", "true", "yes")
            continue
        try:
            options[key.strip()] = float(raw)
        except ValueError:
            raise UsageError(f"--noise: {key.strip()}={raw!r} is not a number or on/off") from None
    try:
        return sensor_model_from_options(options)
    except Exception as exc:  # SimulationError from an unknown key or a bad value
        raise UsageError(f"--noise: {exc}") from exc


def variance_fraction(sample_period_s: float, time_constant_s: float) -> float:
    """(1 − α)/(1 + α), α = exp(−T/τ): the share of a white noise's variance left after a
    first-order low-pass of time constant τ (or an exponential memory of τ) in steady state.
    """
    if not (sample_period_s > 0 and time_constant_s > 0):
        raise UsageError("sample period and time constant must be > 0")
    alpha = math.exp(-sample_period_s / time_constant_s)
    return (1.0 - alpha) / (1.0 + alpha)


def force_weights(cfg: SensorConfig, points_m: ArrayLike, method: str) -> NDArray[np.float64]:
    """Weights (p, q) of the force F = p M1 + q M2 the method uses, shape (n, 2):
    eq. 11 (1/x2, −1/x2) for ``paper`` and ``force_model = "static"``, the modal weights
    w_m of :func:`beaksense.model.modes.modal_force_weights` for ``"modal"``, and for
    ``"blend"`` the mix the tracker settles to once the ring has died out: the point
    (1 − β) w_m + β w_s of least norm between w_m and eq. 11's w_s,
    β = w_m·(w_m − w_s) / |w_m − w_s|² clipped to [0, 1]."""
    a = np.atleast_1d(np.asarray(points_m, dtype=float))
    x2 = cfg.gauges.x2_m
    if method == "paper" or cfg.estimator.force_model == "static":
        return np.column_stack([np.full(a.shape, 1.0 / x2), np.full(a.shape, -1.0 / x2)])
    from beaksense.model.modes import modal_force_weights

    xs, ps, qs = modal_force_weights(cfg)
    p, q = np.interp(a, xs, ps), np.interp(a, xs, qs)
    norm = p * a + q * (a - x2)  # statics exact at x_c, as the tracker scales them
    p, q = p / norm, q / norm
    if cfg.estimator.force_model == "blend":
        ep, eq = p - 1.0 / x2, q + 1.0 / x2
        beta = np.clip((p * ep + q * eq) / (ep * ep + eq * eq), 0.0, 1.0)
        p, q = p - beta * ep, q - beta * eq
    return np.column_stack([p, q])


def averaging_fraction(cfg: SensorConfig, method: str) -> float:
    """Variance fraction of the method's averaging: the low-pass at ``cutoff_rad_s``
    (``paper``) or the fit memory ``point_memory_s`` (``beaksense``)."""
    est = cfg.estimator
    if method == "paper":
        return variance_fraction(est.sample_period_s, 1.0 / est.cutoff_rad_s)
    if method == "beaksense":
        return variance_fraction(est.sample_period_s, est.point_memory_s)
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


def auto_zero_offset_std(
    cfg: SensorConfig, noise: NoiseLevels, free_motion_s: float | None
) -> tuple[float, float]:
    """1σ of the offsets the beaksense auto-zero has removed after ``free_motion_s`` of
    free motion (None: a long one), per gauge [N·m]; (0, 0) with auto-zero off.

    The offsets are running means of the free-motion residues with weight
    w_k = max(1/k, T/τ) for the k-th sample (τ = ``offset_memory_s``), the first 8 samples
    held back: the variance fraction follows v_k = (1 − w_k)² v_{k−1} + w_k².
    """
    est = cfg.estimator
    if est.method != "beaksense" or est.offset_memory_s <= 0.0:
        return 0.0, 0.0
    from beaksense.estimation.tracking import DELAY_SAMPLES

    T, w_min = est.sample_period_s, est.sample_period_s / est.offset_memory_s
    if free_motion_s is None:
        v = w_min / (2.0 - w_min)  # the exponential memory's steady state
    else:
        n = int(free_motion_s / T) - DELAY_SAMPLES
        if n < 1:
            return math.inf, math.inf
        v = 0.0
        for k in range(1, n + 1):
            w = max(1.0 / k, w_min)
            v = (1.0 - w) ** 2 * v + w * w
    r = math.sqrt(v)
    return noise.gauge1_std_nm * r, noise.gauge2_std_nm * r


def predicted_errors(
    cfg: SensorConfig,
    noise: NoiseLevels,
    points_m: ArrayLike,
    forces_n: ArrayLike,
    *,
    method: str | None = None,
    attitude_rad: float = 0.0,
    offset_std_nm: tuple[float, float] = (0.0, 0.0),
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

    Returns
    -------
    (σ_x [m], σ_F [N]) : tuple of ndarray
    """
    method = method or cfg.estimator.method
    a, F = np.broadcast_arrays(np.asarray(points_m, dtype=float), np.asarray(forces_n, dtype=float))
    L, x2 = cfg.length_m, cfg.gauges.x2_m
    rho_g = cfg.linear_density_kg_m * cfg.environment.gravity_m_s2
    s1, s2, st = noise.gauge1_std_nm, noise.gauge2_std_nm, noise.attitude_std_rad
    var_x = point_variance_per_sample(a, F, x2, L, rho_g, noise, attitude_rad)
    dF = -rho_g * math.sin(attitude_rad) * (L - x2 / 2.0)
    w = force_weights(cfg, a.ravel(), method).reshape(*a.shape, 2)
    p, q = w[..., 0], w[..., 1]
    r = averaging_fraction(cfg, method)
    var_F = (p**2 * s1**2 + q**2 * s2**2 + dF**2 * st**2) * r
    if method == "beaksense":
        # The modal weights are taken at the fitted x_c, whose error is the memory's
        # average of the per-sample c·n (c = ∂x_c/∂Γ); F then moves by −γ δx_c with
        # γ = F (p + q). The settled force averages that once more (a double average).
        lam = math.exp(-cfg.estimator.sample_period_s / cfg.estimator.point_memory_s)
        r12 = (1.0 - lam) ** 3 / (1.0 - lam * lam) ** 2
        r22 = (1.0 - lam) ** 4 * (1.0 + lam * lam) / (1.0 - lam * lam) ** 3
        c1, c2 = -(a - x2) / (F * x2), a / (F * x2)
        gamma = F * (p + q)
        wc = p * c1 * s1**2 + q * c2 * s2**2
        cc = c1 * c1 * s1**2 + c2 * c2 * s2**2
        var_F = var_F - 2.0 * gamma * wc * r12 + gamma**2 * cc * r22
    else:
        gamma = 0.0
    b1, b2 = offset_std_nm
    c1, c2 = -(a - x2) / (F * x2), a / (F * x2)  # ∂x_c/∂Γ1, ∂x_c/∂Γ2
    var_x = var_x * r + c1**2 * b1**2 + c2**2 * b2**2
    var_F = var_F + (p - gamma * c1) ** 2 * b1**2 + (q - gamma * c2) ** 2 * b2**2
    return np.sqrt(var_x), np.sqrt(var_F)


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
    from beaksense.estimation.contact import DEFLECTION_LIMIT_FRACTION

    a = np.asarray(points_m, dtype=float)
    L, ei = cfg.length_m, cfg.flexural_rigidity_nm2
    sag = cfg.gravity_stiffness(0.0) * L**4 / 8.0
    return (DEFLECTION_LIMIT_FRACTION * L + sag) * 6.0 * ei / (a * a * (3.0 * L - a))


__all__ = [
    "METHODS",
    "NoiseLevels",
    "PushForce",
    "auto_zero_offset_std",
    "averaging_fraction",
    "deflection_limited_force_n",
    "force_weights",
    "point_variance_per_sample",
    "predicted_errors",
    "sensor_model_from_name",
    "variance_fraction",
]
