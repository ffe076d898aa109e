"""The estimator's systematic contact-point and force error from its statics: its linear
kernel (paper eqs. 10–12, or the tracker's) on the gauge moments of the exact
large-deflection statics, at held frictionless contacts.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from beaksense.config import SensorConfig
from beaksense.estimation.contact import ContactEstimator
from beaksense.estimation.large_deflection import (
    BOUNDARY_MARGIN,
    FORCE_TOLERANCE,
    POINT_TOLERANCE_M,
)
from beaksense.estimation.tracking import MIN_FIT_SAMPLES, ContactTracker, TrackerSettings
from beaksense.model.elastica import ElasticaBeam


def predicted_bias(
    cfg: SensorConfig,
    points_m: ArrayLike,
    forces_n: ArrayLike,
    *,
    method: str | None = None,
    attitude_rad: float = 0.0,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The estimator's systematic error from its statics at held contacts: (δx_c [m],
    δF [N]), estimate minus truth, noise-free and settled.

    The truth is the exact large-deflection statics (:mod:`beaksense.model.elastica`: the
    frictionless contact's arc length a, its normal force F, the beam's own weight at the
    clamp's attitude ``attitude_rad``). Its gauge moments go through the estimator's own
    linear kernel — eqs. 10–12 of :class:`~beaksense.estimation.contact.ContactEstimator`
    (``paper``) or the tracker's (:class:`~beaksense.estimation.tracking.ContactTracker`,
    its clamp attitude with the servo's compliance) — which the beaksense method keeps with
    ``statics = "linear"``, and with ``"auto"`` inside its validity region (taken here
    as the linear estimate within ``BOUNDARY_MARGIN`` of 1 mm and 1 % of the exact one,
    the rule the region is built by). With ``"elastica"`` the estimator inverts the exact
    statics itself: no bias (up to its table's interpolation). Cases the exact statics
    cannot hold (a load beyond its branch) are nan.
    """

    method = method or cfg.estimator.method
    a, F = np.broadcast_arrays(np.asarray(points_m, dtype=float), np.asarray(forces_n, dtype=float))
    statics = "linear" if method == "paper" else cfg.estimator.statics
    if statics == "elastica":
        return np.zeros(a.shape), np.zeros(a.shape)
    sol = ElasticaBeam.from_config(cfg).solve(a, F, attitude_rad, strict=False)
    ok = sol.residual_rad < 1e-9
    g1 = np.where(ok, sol.gamma1_nm, 0.0)
    g2 = np.where(ok, sol.gamma2_nm, 0.0)
    if method == "paper":
        x, f, _ = ContactEstimator.from_config(cfg).evaluate_arrays(
            g1, g2, np.full(a.shape, attitude_rad)
        )
    else:
        tracker = ContactTracker(TrackerSettings.from_config(cfg))
        c = cfg.estimator.servo_compliance_rad_per_nm
        xs, fs = [], []
        for m1, m2 in zip(g1.ravel().tolist(), g2.ravel().tolist(), strict=True):
            tracker.start()
            theta_u = attitude_rad - c * m1  # measured, so that the clamp is at the attitude
            for _ in range(MIN_FIT_SAMPLES):
                out = tracker.step(m1, m2, theta_u, 1e-4)
            xs.append(out[0])
            fs.append(tracker.mean_force_n)
        x = np.array(xs).reshape(a.shape)
        f = np.array(fs).reshape(a.shape)
    bx = np.where(ok, x - a, math.nan)
    bf = np.where(ok, f - F, math.nan)
    if statics == "auto":  # the elastica beyond the linear estimate's validity region
        linear = (np.abs(bx) <= BOUNDARY_MARGIN * POINT_TOLERANCE_M) & (
            np.abs(bf) <= BOUNDARY_MARGIN * FORCE_TOLERANCE * F
        )
        bx = np.where(linear | ~ok, bx, 0.0)
        bf = np.where(linear | ~ok, bf, 0.0)
    return bx, bf


__all__ = ["predicted_bias"]
