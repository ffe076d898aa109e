"""Analysis of pipeline runs: delays, filtered and K = 0 estimates, convergence (paper V).

Used by the reproduction (Table I, Fig. 6, Table II) and by ``beaksense demo``, so both
define the detection and convergence delays the same way. Only the pipeline's public
outputs are read: :class:`~beaksense.estimation.pipeline.PipelineResult` arrays and
events.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from beaksense.config import SensorConfig
from beaksense.estimation.contact import ContactEstimator
from beaksense.estimation.pipeline import ContactEvent, Phase, PipelineResult
from beaksense.report.records import JsonRecord

#: Half-width of the paper's admissible zone of the contact point (V, Fig. 6) [m].
X_ZONE_M = 0.010
#: Half-width of the paper's admissible zone of the force (V, Fig. 6) [N].
F_ZONE_N = 0.03
#: An estimate has entered a zone when it stays inside for this long [s] (noise makes
#: "stays to the end of the hold" fragile, and a transient crossing is not an entry).
DWELL_S = 0.5


def detection_delay_s(event: ContactEvent, first_contact_time_s: float) -> float:
    """Time from the true first contact to the detected impact of ``event`` [s]."""
    return event.impact_time_s - first_contact_time_s


def filtered_estimates(
    cfg: SensorConfig, result: PipelineResult, start: int
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Eqs. 10–12 on the pipeline's filtered Γ1, Γ2, θu, every sample from ``start`` on.

    Parameters
    ----------
    cfg : SensorConfig
        The configuration the pipeline ran with.
    result : PipelineResult
        A pipeline run.
    start : int
        First sample (usually an event's ``impact_index``).

    Returns
    -------
    t_s, contact_point_m, force_n : ndarray
        Time after ``start`` [s] and the gravity-aware estimates, whatever the pipeline's
        phase (the pipeline itself only estimates from ``settle_s`` after the impact).
    """
    est = ContactEstimator.from_config(cfg, True)
    point, force, _ = est.evaluate_arrays(
        result.gamma1_filtered_nm[start:],
        result.gamma2_filtered_nm[start:],
        result.theta_u_filtered_rad[start:],
    )
    return result.t[start:] - result.t[start], point, force


def k0_estimates(
    result: PipelineResult, cfg: SensorConfig
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The K = 0 estimator (eqs. 10–12 with K = 0) on a run's filtered signals, every sample.

    The filtered signals do not depend on the estimator, so this is the paper's x*_c,e,
    F*_c,e on the same samples as the gravity-aware estimate, even where the K = 0
    pipeline itself would have released the contact (its biased force is lower).

    Returns
    -------
    contact_point_m, force_n : ndarray
        One value per sample of ``result``.
    """
    est = ContactEstimator.from_config(cfg, False)
    point, force, _ = est.evaluate_arrays(
        result.gamma1_filtered_nm, result.gamma2_filtered_nm, result.theta_u_filtered_rad
    )
    return point, force


def entry_delay_s(
    t_s: NDArray[np.float64], inside: NDArray[np.bool_], dwell_s: float = DWELL_S
) -> float | None:
    """Time of the first sample from which ``inside`` holds for ``dwell_s`` (None if never).

    A run that starts less than ``dwell_s`` before the last sample counts if it lasts to
    the end.
    """
    n = inside.size
    if n == 0:
        return None
    dt = float(np.median(np.diff(t_s))) if n > 1 else 1.0
    need = max(1, round(dwell_s / dt))
    c = np.concatenate(([0], np.cumsum(inside.astype(int))))
    start = np.arange(n)
    stop = np.minimum(n, start + need)
    ok = (c[stop] - c[start]) == (stop - start)
    hits = np.flatnonzero(ok)
    return float(t_s[hits[0]]) if hits.size else None


@dataclass(frozen=True)
class ConvergenceDelays(JsonRecord):
    """Delays [s] from a detected impact into the Fig. 6 zones (None: never entered).

    Attributes
    ----------
    filtered_x, filtered_f, filtered_both : float or None
        Eqs. 10–12 on the filtered signals every sample after the impact: into the
        contact-point zone, the force zone, both at once.
    pipeline_both : float or None
        The pipeline's own per-sample estimates (phase estimating, any reason code) into
        both zones; they start ``settle_s`` after the impact.
    """

    filtered_x: float | None
    filtered_f: float | None
    filtered_both: float | None
    pipeline_both: float | None


def convergence_delays(
    cfg: SensorConfig,
    result: PipelineResult,
    impact: int,
    x_true_m: float,
    f_true_n: float,
    x_zone_m: float = X_ZONE_M,
    f_zone_n: float = F_ZONE_N,
    dwell_s: float = DWELL_S,
) -> ConvergenceDelays:
    """Delays from the detected impact into x_c ± ``x_zone_m`` and F_c ± ``f_zone_n``.

    Parameters
    ----------
    cfg : SensorConfig
        The configuration the pipeline ran with.
    result : PipelineResult
        A pipeline run.
    impact : int
        Sample of the detected impact (an event's ``impact_index``).
    x_true_m, f_true_n : float
        True contact point [m] and steady force [N].
    x_zone_m, f_zone_n : float
        Half-widths of the zones (default: the paper's).
    dwell_s : float
        How long an estimate must stay inside to have entered (:func:`entry_delay_s`).
    """
    t, x, f = filtered_estimates(cfg, result, impact)
    with np.errstate(invalid="ignore"):
        in_x = np.abs(x - x_true_m) <= x_zone_m
        in_f = np.abs(f - f_true_n) <= f_zone_n
        px = result.contact_point_m[impact:]
        pf = result.force_n[impact:]
        p_in = (
            (result.phase[impact:] == Phase.ESTIMATING)
            & (np.abs(px - x_true_m) <= x_zone_m)
            & (np.abs(pf - f_true_n) <= f_zone_n)
        )
    return ConvergenceDelays(
        filtered_x=entry_delay_s(t, in_x, dwell_s),
        filtered_f=entry_delay_s(t, in_f, dwell_s),
        filtered_both=entry_delay_s(t, in_x & in_f, dwell_s),
        pipeline_both=entry_delay_s(t, p_in, dwell_s),
    )


__all__ = [
    "DWELL_S",
    "F_ZONE_N",
    "X_ZONE_M",
    "ConvergenceDelays",
    "convergence_delays",
    "detection_delay_s",
    "entry_delay_s",
    "filtered_estimates",
    "k0_estimates",
]
