"""The streaming driver: one sample at a time, plain Python floats, O(1) state, no NumPy
per sample (the kernels' scalar steps), for both methods; :func:`step_samples` feeds it
arrays."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from beaksense.config import SensorConfig
from beaksense.errors import UsageError
from beaksense.estimation.contact import Reason
from beaksense.estimation.events import Phase
from beaksense.estimation.pipeline_base import _AFTER_FINISH, _FREE, _NO_DATA, _NON_FINITE_INPUT
from beaksense.estimation.pipeline_beaksense import BeaksenseMethod
from beaksense.estimation.pipeline_paper import PaperMethod
from beaksense.estimation.results import PipelineResult


class StreamingPipeline(BeaksenseMethod, PaperMethod):
    """Sample-by-sample pipeline with O(1) state and plain floats.

    After each :meth:`update`, the attributes ``phase``, ``residue_nm``,
    ``gamma1_filtered_nm``, ``gamma2_filtered_nm``, ``theta_u_filtered_rad``,
    ``contact_point_m``, ``force_n`` and ``reason`` describe that sample; closed events are
    in ``events`` (and handed out once each by :meth:`take_closed_events`); the open one, if
    any, is ``current_event``.

    Parameters
    ----------
    cfg : SensorConfig
    gravity_compensation : bool
        ``False`` gives the paper's K = 0 baseline estimator.
    threshold_nm : float, optional
        Impact threshold γ overriding ``cfg.estimator.impact_threshold_nm``.
    """

    def __init__(
        self,
        cfg: SensorConfig,
        gravity_compensation: bool = True,
        threshold_nm: float | None = None,
    ) -> None:
        super().__init__(cfg, gravity_compensation, threshold_nm)
        self._condition = self.conditioner.condition
        self._filter = self.filters.step
        if self.method == "beaksense":
            self._observe = self.observer.step
            self._track = self.tracker.step
            self._body_step = self.body.step
            self._detect = self.detector.step
            self.update = self._update_tracking  # type: ignore[method-assign]

    def reset(self) -> None:
        """Forget all state, as a new pipeline."""
        self._reset_state()
        self.index = -1
        self.residue_nm = math.nan
        self.gamma1_filtered_nm = self.gamma2_filtered_nm = math.nan
        self.theta_u_filtered_rad = math.nan
        self.contact_point_m = self.force_n = math.nan
        self.contact_point_std_m = self.force_std_n = math.nan
        self.detection_threshold_nm = self.threshold_nm
        self.reason = Reason.NOT_ESTIMATING

    def update(
        self,
        t_s: float,
        gamma1_nm: float,
        gamma2_nm: float,
        theta_m_rad: float,
        theta_l_rad: float = 0.0,
    ) -> Phase:
        """Process one sample; return the phase after it (a :class:`Phase`).

        Never raises on bad numbers: a non-finite reading is flagged and replaced by the
        last valid one for the filters and the free-motion model.

        Raises
        ------
        beaksense.errors.UsageError
            A sample after :meth:`finish` (which closed the recording; :meth:`reset` starts
            a new one).
        """
        if self._finished:
            raise UsageError(_AFTER_FINISH)
        self.index = k = self.index + 1
        sample = self._condition(k, t_s, gamma1_nm, gamma2_nm, theta_m_rad, theta_l_rad)
        if sample is None:  # nothing valid yet
            self.reason = _NON_FINITE_INPUT
            return _NO_DATA
        ok, t_s, g1, g2, tm, tl = sample
        if self.phase is _NO_DATA:
            theta_u = tm + tl
            self.filters.start(g1, g2, theta_u, tl)
            self.predictor.reset(theta_u)
            self.phase = _FREE
        return self._paper_step(k, ok, t_s, g1, g2, tm, tl)


def step_samples(
    p: StreamingPipeline, t: NDArray[np.float64], columns: list[NDArray[np.float64]]
) -> PipelineResult:
    """Feed samples (times ``t`` and the columns Γ1, Γ2, θm, θl) one by one through ``p``;
    the per-sample outputs, in the pipeline's state after the last (no events set)."""
    out = PipelineResult.empty(t, p.threshold_nm)
    phase, reason = out.phase, out.reason
    res, f1, f2, fth = (
        out.residue_nm,
        out.gamma1_filtered_nm,
        out.gamma2_filtered_nm,
        out.theta_u_filtered_rad,
    )
    xc, fc = out.contact_point_m, out.force_n
    xs, fs, thr = out.contact_point_std_m, out.force_std_n, out.detection_threshold_nm
    assert xs is not None and fs is not None and thr is not None  # set by __post_init__
    tracking = p.method == "beaksense"
    rows = zip(t.tolist(), *(c.tolist() for c in columns), strict=True)
    update = p.update
    for i, (ti, g1, g2, tm, tl) in enumerate(rows):
        ph = update(ti, g1, g2, tm, tl)
        phase[i] = ph
        reason[i] = p.reason
        if ph is not _NO_DATA:  # (a NumPy scalar compared with a member would be slow)
            res[i] = p.residue_nm
            f1[i], f2[i], fth[i] = (
                p.gamma1_filtered_nm,
                p.gamma2_filtered_nm,
                p.theta_u_filtered_rad,
            )
            xc[i], fc[i] = p.contact_point_m, p.force_n
            if tracking:
                xs[i], fs[i] = p.contact_point_std_m, p.force_std_n
                thr[i] = p.detection_threshold_nm
    return out
