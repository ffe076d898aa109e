"""Impact detection and threshold calibration (paper IV-A)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from beaksense.estimation.impact import calibrate_threshold, free_motion_residue
from beaksense.estimation.pipeline import run_streaming
from beaksense.synthetic import synthetic_free_motion, synthetic_grasp


def test_threshold_is_max_free_residue_plus_half(cfg):
    recs = [synthetic_free_motion(cfg, noise_nm=5e-4, seed=s) for s in range(3)]
    gamma = calibrate_threshold(cfg, recs)
    worst = max(np.nanmax(np.abs(free_motion_residue(cfg, r))) for r in recs)
    assert gamma == pytest.approx(1.5 * worst, rel=1e-12)
    # white noise of σ = 0.5 mN·m over ~1000 samples peaks near 3–4 σ
    assert 3 * 5e-4 < worst < 5 * 5e-4


def test_no_false_alarm_in_free_motion_with_calibrated_threshold(cfg):
    gamma = calibrate_threshold(
        cfg, [synthetic_free_motion(cfg, noise_nm=5e-4, seed=s) for s in range(3)]
    )
    for seed in range(10, 15):
        rec = synthetic_free_motion(cfg, amplitude_rad=math.radians(25), noise_nm=5e-4, seed=seed)
        assert run_streaming(cfg, rec, threshold_nm=gamma).events == []


@pytest.mark.parametrize("xc", [0.1, 0.2, 0.3])
def test_detects_first_contact_within_two_samples(cfg, xc):
    g = synthetic_grasp(cfg, xc, noise_nm=2e-4, seed=7)
    (event,) = run_streaming(cfg, g.recording).events
    assert 0 <= event.impact_time_s - g.contact_time_s <= 2 * cfg.estimator.sample_period_s
