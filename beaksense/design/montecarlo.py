"""Monte Carlo of the estimator on noisy steady-state moments: the check of
:mod:`beaksense.design.accuracy`.

For a held contact (a, F) the true moments are the static ones of paper eq. 8
(:func:`beaksense.model.statics.gauge_moments`). Each seed draws a record of readings
through the simulator's own gauge and IMU models (:class:`beaksense.sim.sensors.SensorModel`:
white noise, then ADC quantisation), runs it through the estimator's own code — the
low-pass filters and :class:`~beaksense.estimation.contact.ContactEstimator` (``paper``),
or :class:`~beaksense.estimation.tracking.ContactTracker` (``beaksense``) — and keeps the
estimate at the last sample. The spread over the seeds is compared with the prediction.
This is independent of the propagation formulas: it shares only the noise model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from beaksense.config import SensorConfig
from beaksense.errors import UsageError
from beaksense.model.statics import gauge_moments
from beaksense.sim.sensors import SensorModel

#: Time constants of the averaging the records last, so the estimate reaches steady state.
SETTLE_TIME_CONSTANTS = 8.0


@dataclass(frozen=True)
class MonteCarloResult:
    """Spread of the estimates over the seeds at one contact.

    Attributes
    ----------
    point_m, force_n : float
        True contact point [m] and force [N].
    point_std_m, force_std_n : float
        Sample standard deviations of the estimates over the seeds.
    point_bias_m, force_bias_n : float
        Mean estimate minus the truth.
    seeds : int
    """

    point_m: float
    force_n: float
    point_std_m: float
    force_std_n: float
    point_bias_m: float
    force_bias_n: float
    seeds: int


def _readings(
    cfg: SensorConfig, sensors: SensorModel, a: float, F: float, n: int, seed: int, att: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    g1, g2 = gauge_moments(cfg, a, F, att)
    model = replace(sensors, seed=seed)
    ones = np.ones(n)
    r1, r2, _, theta_l = model.read(cfg, g1 * ones, g2 * ones, 0.0 * ones, att * ones)
    return r1, r2, theta_l


def monte_carlo_errors(
    cfg: SensorConfig,
    sensors: SensorModel,
    point_m: float,
    force_n: float,
    *,
    seeds: int = 400,
    first_seed: int = 0,
    method: str | None = None,
    attitude_rad: float = 0.0,
    free_motion_s: float | None = None,
) -> MonteCarloResult:
    """Spread of the settled estimate over ``seeds`` noise draws at one held contact.

    Parameters
    ----------
    cfg : SensorConfig
    sensors : SensorModel
        The noise model (its own seed is replaced by ``first_seed + i``).
    point_m, force_n : float
        The true contact (a in (x2, L], F > 0).
    seeds, first_seed : int
        Number of draws and the first seed.
    method : str, optional
        ``"paper"`` or ``"beaksense"``; default ``cfg.estimator.method``.
    attitude_rad : float
        θu of the held grasp [rad].
    free_motion_s : float, optional
        ``beaksense`` with auto-zero: a rest of this long before the contact feeds the
        estimator's own :class:`~beaksense.estimation.tracking.GaugeZero`, whose offsets
        are removed from the contact's readings (None: offsets known, none removed).
    """
    from beaksense.estimation.contact import ContactEstimator
    from beaksense.estimation.lowpass import lowpass_batch
    from beaksense.estimation.tracking import ContactTracker, TrackerSettings

    method = method or cfg.estimator.method
    est = cfg.estimator
    T = est.sample_period_s
    if method == "paper":
        tau = 1.0 / est.cutoff_rad_s
    elif method == "beaksense":
        tau = est.point_memory_s
    else:
        raise UsageError(f"unknown estimator method {method!r}")
    n = math.ceil(SETTLE_TIME_CONSTANTS * tau / T) + 1
    xs = np.empty(seeds)
    fs = np.empty(seeds)
    if method == "paper":
        estimator = ContactEstimator.from_config(cfg)
        wc = est.cutoff_rad_s
        for i in range(seeds):
            r1, r2, th = _readings(cfg, sensors, point_m, force_n, n, first_seed + i, attitude_rad)
            f1 = lowpass_batch(r1, wc, T)[-1:]
            f2 = lowpass_batch(r2, wc, T)[-1:]
            ft = lowpass_batch(th, wc, T)[-1:]
            x, f, _ = estimator.evaluate_arrays(f1, f2, ft)
            xs[i], fs[i] = x[0], f[0]
    else:
        settings = TrackerSettings.from_config(cfg)
        sigma = math.hypot(sensors.gauge1.noise_std_nm, sensors.gauge2.noise_std_nm) / math.sqrt(2)
        from beaksense.estimation.tracking import GaugeZero

        auto_zero = free_motion_s is not None and est.offset_memory_s > 0
        n_free = round(free_motion_s / T) if auto_zero else 0
        rest = gauge_moments(cfg, cfg.length_m, 0.0, attitude_rad)  # no contact force
        for i in range(seeds):
            r1, r2, th = _readings(cfg, sensors, point_m, force_n, n, first_seed + i, attitude_rad)
            if auto_zero:
                ones = np.ones(n_free)
                model = replace(sensors, seed=first_seed + seeds + i)
                f1, f2, _, _ = model.read(cfg, rest[0] * ones, rest[1] * ones, 0 * ones, ones)
                zero = GaugeZero(T, est.offset_memory_s, est.gauge_noise_std_nm)
                for g1, g2 in zip(f1.tolist(), f2.tolist(), strict=True):
                    zero.step(g1 - rest[0], g2 - rest[1], g1, g2)
                r1 = r1 - zero.offset1_nm
                r2 = r2 - zero.offset2_nm
            tracker = ContactTracker(settings)
            x = math.nan
            for g1, g2, t in zip(r1.tolist(), r2.tolist(), th.tolist(), strict=True):
                x = tracker.step(g1, g2, t, sigma)[0]
            xs[i], fs[i] = x, tracker.mean_force_n
    return MonteCarloResult(
        point_m,
        force_n,
        float(np.std(xs, ddof=1)),
        float(np.std(fs, ddof=1)),
        float(np.mean(xs) - point_m),
        float(np.mean(fs) - force_n),
        seeds,
    )


__all__ = ["MonteCarloResult", "monte_carlo_errors"]
