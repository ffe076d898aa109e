"""Impact-instant detection (paper IV-A): torque residue against the free-motion model.

The detector itself runs inside the pipeline (``pipeline.py``): it fires at the first valid
sample where |Γ1^p − Γ1| > γ, with Γ1^p from ``beaksense.model.free_motion``. This module
computes residues over free-motion recordings and calibrates γ with the paper's rule: the
maximum residue seen in free movements plus a 50 % safety margin.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
from numpy.typing import NDArray

from beaksense.config import SensorConfig
from beaksense.errors import BeaksenseError
from beaksense.estimation.pipeline import run_batch
from beaksense.recording import Recording

SAFETY_MARGIN = 0.5


def free_motion_residue(cfg: SensorConfig, recording: Recording) -> NDArray[np.float64]:
    """Residue Γ1 − Γ1^p [N·m] of every sample of a recording taken as free motion, with
    the paper's free-motion model (the residue its fixed threshold γ is compared with,
    whatever ``[estimator] method`` says)."""

    paper = cfg if cfg.estimator.method == "paper" else cfg.with_values(estimator__method="paper")
    result = run_batch(paper, recording, threshold_nm=math.inf)
    return result.residue_nm


def calibrate_threshold(
    cfg: SensorConfig, recordings: Iterable[Recording], margin: float = SAFETY_MARGIN
) -> float:
    """γ = (1 + margin) · max |Γ1 − Γ1^p| over free-motion recordings [N·m] (paper IV-A).

    Raises
    ------
    BeaksenseError
        If no recording has a finite residue.
    """
    worst = -math.inf
    n = saturated = 0
    full_scale = cfg.gauges.range_nm
    for rec in recordings:
        r = free_motion_residue(cfg, rec)
        finite = r[np.isfinite(r)]
        if finite.size:
            worst = max(worst, float(np.max(np.abs(finite))))
        n += len(rec)
        with np.errstate(invalid="ignore"):
            saturated += int(
                np.count_nonzero(
                    (np.abs(rec.gamma1) >= full_scale) | (np.abs(rec.gamma2) >= full_scale)
                )
            )
    if not math.isfinite(worst):
        if n == 0:
            raise BeaksenseError("no free-motion samples: the recordings are empty")
        if saturated == n:
            raise BeaksenseError(
                f"no usable sample among {n}: every gauge reading is at or beyond the full "
                f"scale [gauges] range_nm = {full_scale:g} N·m (raw readings with the wrong "
                "[calibration] gains? give the sensor's configuration with --config)"
            )
        raise BeaksenseError(
            f"no finite free-motion residue among {n} samples (readings NaN, saturated or "
            "angles beyond half a turn)"
        )
    return (1.0 + margin) * worst
