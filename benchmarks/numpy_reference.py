"""A plain NumPy/SciPy reference for the batch pipeline's arithmetic (benchmark floor).

It runs the same filters and formulas as the pipeline over every sample of a recording,
with no state machine: the three low-pass filters of Γ1, Γ2 and θu, the attitude filter
of θl, the free-motion model of Γ1^p from one initial equilibrium (two ``lfilter`` calls),
the residue, eqs. 10–12 with the grasp-zone, deflection and steadiness checks. It gives no
events and does not restart the free-motion model after a release, so it is the least work
any batch implementation of the pipeline must do; the benchmark reports the pipeline's
time beside it.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

from beaksense.config import SensorConfig
from beaksense.model.free_motion import FreeMotionModel, transfer_functions


def reference_coefficients(cfg: SensorConfig) -> dict:
    """Everything the reference needs, computed once (not timed)."""
    est = cfg.estimator
    T = est.sample_period_s
    a = float(np.exp(-est.cutoff_rad_s * T))
    al = float(np.exp(-est.attitude_filter_rad_s * T))
    model = FreeMotionModel.from_config(cfg)
    (bt, at), (bg, ag) = transfer_functions(model, T)
    L, x2 = cfg.length_m, cfg.gauges.x2_m
    return {
        "a": a,
        "al": al,
        "bt": bt,
        "at": at,
        "bg": bg,
        "ag": ag,
        "g": cfg.environment.gravity_m_s2,
        "gravity_arm": model.gravity_arm_kg,
        "rho_g": cfg.linear_density_kg_m * cfg.environment.gravity_m_s2,
        "L": L,
        "x2": x2,
        "ei": cfg.flexural_rigidity_nm2,
        "gamma": est.impact_threshold_nm,
        "steady": est.steady_rate_per_s * T,
    }


def numpy_reference(
    c: dict, g1: np.ndarray, g2: np.ndarray, tm: np.ndarray, tl: np.ndarray
) -> tuple[np.ndarray, ...]:
    """(residue, impact mask, x_c, F_c, valid mask) over every sample."""
    a, al = c["a"], c["al"]
    th = tm + tl
    f1 = signal.lfilter([1 - a], [1.0, -a], g1, zi=[a * g1[0]])[0]
    f2 = signal.lfilter([1 - a], [1.0, -a], g2, zi=[a * g2[0]])[0]
    fth = signal.lfilter([1 - a], [1.0, -a], th, zi=[a * th[0]])[0]
    tlf = signal.lfilter([1 - al], [1.0, -al], tl, zi=[al * tl[0]])[0]
    thm = tm + tlf
    ug = c["g"] * np.cos(thm)
    predicted = (
        signal.lfilter(c["bt"], c["at"], thm - thm[0])
        + signal.lfilter(c["bg"], c["ag"], ug - ug[0])
        - c["gravity_arm"] * ug[0]
    )
    residue = g1 - predicted
    impact = np.abs(residue) > c["gamma"]
    L, x2, ei = c["L"], c["x2"], c["ei"]
    kei = c["rho_g"] * np.cos(fth)
    torque = f1 + 0.5 * L * L * kei  # (eq. 10)
    force = (f1 - f2 + kei * (x2 * (L - 0.5 * x2))) / x2  # (eq. 11)
    point = torque / force  # (eq. 12)
    tip = (force * point * point * (3 * L - point) - kei * L**4 * 0.75) / (6 * ei)
    change = np.abs(np.diff(force, prepend=force[0]))
    valid = (
        (force > 0)
        & (point >= x2)
        & (point <= L)
        & (np.abs(tip) <= 0.1 * L)
        & (change <= c["steady"] * force)
    )
    return residue, impact, point, force, valid
