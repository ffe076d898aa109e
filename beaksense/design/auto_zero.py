"""Errors of the gauge offsets the beaksense auto-zero learns in free motion: the weights
of its free-motion residues, the covariance of the offsets it removes (the gauges' white
noise and the free-motion model's coloured response to the IMU's noise, common to both
gauges) and the per-sample spread of the residues it averages.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from beaksense.config import SensorConfig
from beaksense.design.noise import NoiseLevels
from beaksense.errors import UsageError
from beaksense.estimation.observer import observer_design
from beaksense.estimation.tracking import DELAY_SAMPLES, running_weight


def auto_zero_weights(cfg: SensorConfig, free_motion_s: float | None) -> NDArray[np.float64]:
    """Weights h_k of the free-motion residues in the offsets the beaksense auto-zero has
    learned when a grasp starts after ``free_motion_s`` of free motion (None: a long one),
    oldest first: b = Σ h_k r_k.

    The auto-zero (:class:`~beaksense.estimation.tracking.GaugeZero`) takes the k-th residue
    with the weight w_k of :func:`~beaksense.estimation.tracking.running_weight` (a plain mean,
    then an exponential memory of ``offset_memory_s``), so h_k = w_k Π_{m>k} (1 − w_m); the
    residues of the last :data:`~beaksense.estimation.tracking.DELAY_SAMPLES` samples before
    the contact never enter (the rollback to the detector's change point takes the contact's
    own out). A long free motion is cut where the weights have fallen below 10⁻⁶ of the
    newest. Empty with auto-zero off.

    Raises
    ------
    UsageError
        A free motion too short for a single residue to reach the offsets.
    """

    est = cfg.estimator
    if est.method != "beaksense" or est.offset_memory_s <= 0.0:
        return np.zeros(0)
    T = est.sample_period_s
    w_min = T / est.offset_memory_s
    if free_motion_s is None:
        n = math.ceil(math.log(1e-6) / math.log1p(-w_min)) + round(1.0 / w_min)
    else:
        n = int(free_motion_s / T) - DELAY_SAMPLES
        if n < 1:
            raise UsageError(
                f"free motion {free_motion_s:g} s: no residue reaches the auto-zero's offsets "
                f"(at least {(DELAY_SAMPLES + 1) * T:g} s)"
            )
    w = np.array([running_weight(float(k), w_min) for k in range(1, n + 1)])
    # h_k = w_k Π_{m>k} (1 − w_m): a reversed cumulative product
    keep = np.concatenate((np.cumprod((1.0 - w)[:0:-1])[::-1], [1.0]))
    return w * keep


def auto_zero_offset_covariance(
    cfg: SensorConfig, noise: NoiseLevels, free_motion_s: float | None
) -> NDArray[np.float64]:
    """Covariance [N²·m²] of the errors of the two offsets that the beaksense auto-zero has
    removed when a grasp starts after ``free_motion_s`` of free motion (None: a long one);
    zeros with auto-zero off.

    The auto-zero averages the residues of the *open-loop* free-motion model,
    r = Γ − Γ^p (:class:`~beaksense.estimation.observer.FreeMotionObserver`), with the
    weights h of :func:`auto_zero_weights`. Beside the gauges' own white noise (Σ h² σ_i²
    per gauge) r holds the model's response to the noise of its input angle θt = θm + θl:
    the IMU's white noise (``noise.attitude_std_rad``) drives the model — a rigid servo's
    hub acceleration, read through a filter of ``observer_filter_rad_s``, the beam's first
    mode, a compliant servo's hub — and that response is common to both gauges (in the
    ratio of their inertial moments) and coloured: the lightly damped mode keeps it for
    1/(ζ ω1), so its average over the free motion does not fall as 1/n. With the model's
    discrete system (Φ, Γ, C, D) of :func:`~beaksense.estimation.observer.observer_design`
    and e_k = C x_k + D u_k, x_{k+1} = Φ x_k + Γ u_k driven by the angle noise u, the error
    Σ h_k e_k = Σ_j c_j u_j has the coefficients c_j = h_j D + z_j Γ,
    z_{j−1} = h_j C + z_j Φ (z_{n−1} = 0), and the covariance σ_u² Σ c_j c_jᵀ.

    The encoder's quantisation is left out: along a given move it is a fixed sequence, an
    error of the grasp (a bias), not a noise that a repeated reading redraws.
    """
    h = auto_zero_weights(cfg, free_motion_s)
    cov = np.zeros((2, 2))
    if h.size == 0:
        return cov
    h2 = float(np.sum(h * h))
    cov[0, 0] = noise.gauge1_std_nm**2 * h2
    cov[1, 1] = noise.gauge2_std_nm**2 * h2
    si = noise.attitude_std_rad
    if si > 0.0:
        d = observer_design(cfg)
        phi, C = np.array(d.phi), np.array(d.c)
        gam, dd = np.array(d.gamma), np.array(d.d)
        g = (gam[:, 0] + gam[:, 2]) * si  # the IMU's noise enters θt and θl alike
        du = (dd[:, 0] + dd[:, 2]) * si
        z = np.zeros_like(C)
        acc = np.zeros((2, 2))
        for hj in h[::-1].tolist():
            c = hj * du + z @ g
            acc += np.outer(c, c)
            z = hj * C + z @ phi
        cov += acc
    return cov


def auto_zero_residue_std(
    cfg: SensorConfig, noise: NoiseLevels, tolerance: float = 1e-9
) -> tuple[float, float]:
    """Per-sample 1σ [N·m] of the open-loop residues the auto-zero averages, per gauge: the
    gauges' noise and, in quadrature, the free-motion model's steady response to the IMU's
    noise, Σ_k G_k G_kᵀ σ_θ² over its Markov parameters (G_0 = D, G_k = C Φ^{k−1} Γ of
    :func:`~beaksense.estimation.observer.observer_design`), summed until a term adds less
    than ``tolerance`` of the total."""
    v = np.array([noise.gauge1_std_nm**2, noise.gauge2_std_nm**2])
    si = noise.attitude_std_rad
    if si > 0.0:
        d = observer_design(cfg)
        phi, C = np.array(d.phi), np.array(d.c)
        x = (np.array(d.gamma)[:, 0] + np.array(d.gamma)[:, 2]) * si
        du = (np.array(d.d)[:, 0] + np.array(d.d)[:, 2]) * si
        acc = du * du
        for _ in range(1_000_000):
            term = C @ x
            acc = acc + term * term
            x = phi @ x
            if float(np.max(term * term)) <= tolerance * float(np.max(acc)) and float(
                np.max(np.abs(x))
            ) * float(np.max(np.abs(C))) <= 1e-3 * math.sqrt(float(np.max(acc))):
                break
        v = v + acc
    return math.sqrt(v[0]), math.sqrt(v[1])


def auto_zero_offset_std(
    cfg: SensorConfig, noise: NoiseLevels, free_motion_s: float | None
) -> tuple[float, float]:
    """1σ of the offsets the beaksense auto-zero has removed after ``free_motion_s`` of
    free motion (None: a long one), per gauge [N·m]; (0, 0) with auto-zero off: the
    diagonal of :func:`auto_zero_offset_covariance` (its correlation left out)."""
    cov = auto_zero_offset_covariance(cfg, noise, free_motion_s)
    return math.sqrt(cov[0, 0]), math.sqrt(cov[1, 1])


__all__ = [
    "auto_zero_offset_covariance",
    "auto_zero_offset_std",
    "auto_zero_residue_std",
    "auto_zero_weights",
]
