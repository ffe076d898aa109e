"""Sample plausibility: a gauge on a flat top (a clip inside the range) is invalid; a
gauge's gain is checked against the beam's weight moment in free motion."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

import beaksense.estimation.pipeline as pl
from beaksense.config import SensorConfig
from beaksense.estimation.conditioning import (
    FLAT_TOP_SAMPLES,
    FlatTopDetector,
    InputConditioner,
)
from beaksense.estimation.gain_check import K_SIGMA, MIN_COS_SPAN, GainCheck, model_gain_std
from beaksense.io.formats import write_recording
from beaksense.recording import Recording
from beaksense.runner import estimate_file
from beaksense.synthetic import synthetic_free_motion, synthetic_grasp

CFG = SensorConfig()
T = CFG.estimator.sample_period_s
CLIP_NM = 0.02  # an amplifier saturating far inside the 0.75 N·m range


def _with_method(method: str) -> SensorConfig:
    return dataclasses.replace(CFG, estimator=dataclasses.replace(CFG.estimator, method=method))


def _grasp(noise_nm: float = 2e-4) -> Recording:
    return synthetic_grasp(CFG, 0.24, noise_nm=noise_nm, seed=0).recording


def _clipped(gauges: str) -> Recording:
    r = _grasp()
    g1 = np.clip(r.gamma1, -CLIP_NM, CLIP_NM) if "1" in gauges else r.gamma1
    g2 = np.clip(r.gamma2, -CLIP_NM, CLIP_NM) if "2" in gauges else r.gamma2
    return dataclasses.replace(r, gamma1=g1, gamma2=g2)


def _quantised(r: Recording, step_nm: float = 1e-5) -> Recording:
    return dataclasses.replace(
        r,
        gamma1=np.round(r.gamma1 / step_nm) * step_nm,
        gamma2=np.round(r.gamma2 / step_nm) * step_nm,
    )


def _events(res: pl.PipelineResult) -> list[tuple]:
    return [
        (e.impact_index, e.release_index, e.valid, e.contact_point_m, e.force_n, e.reason)
        for e in res.events
    ]


def _flat_flags(r: Recording) -> tuple[np.ndarray, FlatTopDetector]:
    d = FlatTopDetector()
    return np.array([d.step(a, b) for a, b in zip(r.gamma1, r.gamma2, strict=True)]), d


BENIGN = {
    "grasp, noise 2e-4": lambda: _grasp(),
    "grasp, noise-free": lambda: _grasp(0.0),
    "grasp, 1e-5 steps, noise 2e-4": lambda: _quantised(_grasp()),
    "grasp, 1e-5 steps, noise-free": lambda: _quantised(_grasp(0.0)),
    "free motion, noise-free": lambda: synthetic_free_motion(CFG),
    "free motion, noise 2e-4": lambda: synthetic_free_motion(CFG, noise_nm=2e-4),
}


@pytest.mark.parametrize("gauges", ["1", "2", "12"])
def test_flat_top_array_twin_equals_scalar_step(gauges):
    """Flags and state continue across blocks and between the two steps."""
    r = _clipped(gauges)
    expected, scalar = _flat_flags(r)
    assert expected.any()
    for cuts in ((0, r.t.size), (0, 3, 170, 171, 300, r.t.size), (0, 160, 175, 176, r.t.size)):
        d = FlatTopDetector()
        got = np.concatenate(
            [d.step_arrays(r.gamma1[a:b], r.gamma2[a:b]) for a, b in itertools.pairwise(cuts)]
        )
        np.testing.assert_array_equal(got, expected)
        assert (d.count1, d.count2) == (scalar.count1, scalar.count2)
    # scalar, then arrays, then scalar
    d = FlatTopDetector()
    mixed = [d.step(a, b) for a, b in zip(r.gamma1[:165], r.gamma2[:165], strict=True)]
    mixed += d.step_arrays(r.gamma1[165:250], r.gamma2[165:250]).tolist()
    mixed += [d.step(a, b) for a, b in zip(r.gamma1[250:], r.gamma2[250:], strict=True)]
    np.testing.assert_array_equal(mixed, expected)


def test_flat_top_twin_on_random_stalls_and_nans():
    """Random runs, NaNs and stalls of either or both gauges, cut in random blocks."""
    rng = np.random.default_rng(3)
    n = 3000
    g = rng.normal(size=(2, n))
    for _ in range(60):  # runs of repeated values, some long, on one gauge or both
        i, length = rng.integers(0, n - 40), rng.integers(2, 30)
        rows = [0, 1] if rng.random() < 0.2 else [rng.integers(0, 2)]
        for row in rows:
            g[row, i : i + length] = g[row, i] if rng.random() < 0.5 else g[row].max() + 1
    g[rng.random((2, n)) < 0.01] = np.nan
    expected = FlatTopDetector()
    flags = [expected.step(a, b) for a, b in g.T]
    assert 0 < sum(flags) < n
    cuts = np.unique(np.concatenate(([0, n], rng.integers(0, n, 25))))
    d = FlatTopDetector()
    got = np.concatenate([d.step_arrays(g[0, a:b], g[1, a:b]) for a, b in itertools.pairwise(cuts)])
    np.testing.assert_array_equal(got, flags)


def test_the_conditioner_flags_a_flat_top_in_both_steps():
    r = _clipped("1")
    cols = (r.t, r.gamma1, r.gamma2, r.theta_m, r.theta_l)
    scalar = InputConditioner(T, CFG.gauges.range_nm)
    ok = [scalar.condition(k, *row)[0] for k, row in enumerate(zip(*cols, strict=True))]
    block = InputConditioner(T, CFG.gauges.range_nm).condition_arrays(0, *cols)
    np.testing.assert_array_equal(block.ok, ok)
    clipped = np.abs(r.gamma1) >= CLIP_NM
    bad = ~block.ok
    assert bad.sum() >= 0.9 * clipped.sum()  # the long clip, less its first 7 samples
    assert clipped[bad].all()  # only clipped samples


@pytest.mark.parametrize("method", ["beaksense", "paper"])
@pytest.mark.parametrize("gauges", ["1", "2", "12"])
def test_a_clipped_grasp_gives_no_valid_estimate(method, gauges):
    """Clipped at ±0.02 N·m, the grasp gave a valid estimate 54 % low (gauge 1) before."""
    cfg = _with_method(method)
    r = _clipped(gauges)
    s, b = pl.run_streaming(cfg, r), pl.run_batch(cfg, r)
    assert _events(s) == _events(b)
    assert len(s.events) == 1
    e = s.events[0]
    assert not e.valid and e.force_n is None and e.reason == "non_finite_input"


@pytest.mark.parametrize("method", ["beaksense", "paper"])
@pytest.mark.parametrize("name", list(BENIGN))
def test_clean_quantised_and_noise_free_readings_are_never_flat(method, name):
    """No sample flagged, so the events are those of the pipeline without the rule."""
    r = BENIGN[name]()
    flags, _ = _flat_flags(r)
    assert not flags.any()
    cfg = _with_method(method)
    s, b = pl.run_streaming(cfg, r), pl.run_batch(cfg, r)
    assert _events(s) == _events(b)
    if "grasp" in name:
        assert len(s.events) == 1 and s.events[0].valid
        assert s.events[0].force_n == pytest.approx(0.1524, rel=0.02)


def _long_runs(x: np.ndarray) -> list[tuple[int, int]]:
    """(start, length) of the runs of bit-identical values of ``FLAT_TOP_SAMPLES`` or more."""
    starts = np.flatnonzero(np.r_[True, x[1:] != x[:-1]])
    lengths = np.diff(np.r_[starts, x.size])
    return [(int(a), int(n)) for a, n in zip(starts, lengths, strict=True) if n >= FLAT_TOP_SAMPLES]


def test_repeated_readings_that_are_not_flat_tops_exist_in_the_benign_cases():
    """What the rule must tell apart: noise-free readings repeat at the first rest, and
    quantised noise-free ones in the hold too (each gauge settles on its own sample)."""
    assert _long_runs(_grasp(0.0).gamma1)[0] == (0, 61)
    assert _long_runs(synthetic_free_motion(CFG).gamma1)[0][0] == 0
    q = _quantised(_grasp(0.0))
    later = [(a, n) for g in (q.gamma1, q.gamma2) for a, n in _long_runs(g) if a > 0]
    assert len(later) == 2 and min(n for _, n in later) > 100
    assert not _flat_flags(q)[0].any()


def test_a_stalled_source_is_not_a_flat_top():
    """Both gauges repeating together (a stalled source, noise-free rest) is not a clip."""
    g = np.concatenate([np.linspace(0.0, 0.01, 50), np.full(100, 0.01)])
    d = FlatTopDetector()
    assert not d.step_arrays(g, 0.5 * g).any()


def test_estimate_warns_of_a_clipped_grasp(tmp_path):
    path = tmp_path / "clipped.csv"
    write_recording(_clipped("1"), path, CFG)
    for mode in ("blocks", "streaming"):
        run = estimate_file(path, CFG, mode=mode)
        flat = [w for w in run.warnings if "flat top" in w]
        assert len(flat) == 1, run.warnings
        assert "gauge 1 on a flat top" in flat[0]
        assert [e.valid for e in run.events] == [False]
    clean = tmp_path / "clean.csv"
    write_recording(_grasp(), clean, CFG)
    run = estimate_file(clean, CFG)
    assert not [w for w in run.warnings if "flat top" in w]
    assert [e.valid for e in run.events] == [True]


# --- the gain check against the free-motion weight moment


def _free(amplitude_deg: float = 20.0, gain1: float = 1.0, gain2: float = 1.0) -> Recording:
    r = synthetic_free_motion(CFG, amplitude_rad=np.radians(amplitude_deg), noise_nm=2e-4)
    return dataclasses.replace(r, gamma1=gain1 * r.gamma1, gamma2=gain2 * r.gamma2)


def _gain_warnings(r: Recording, tmp_path, mode: str = "blocks") -> list[str]:
    path = tmp_path / "free.csv"
    write_recording(r, path, CFG)
    return [w for w in estimate_file(path, CFG, mode=mode).warnings if "gain looks" in w]


@pytest.mark.parametrize("mode", ["blocks", "streaming"])
def test_a_doubled_gauge_1_gain_is_named(tmp_path, mode):
    warnings = _gain_warnings(_free(gain1=2.0), tmp_path, mode)
    assert len(warnings) == 1
    assert "gauge 1 gain looks 2.0× the configured one (" in warnings[0]


def test_a_doubled_gauge_2_gain_is_named(tmp_path):
    warnings = _gain_warnings(_free(gain2=2.0), tmp_path)
    assert len(warnings) == 1 and "gauge 2 gain looks 2." in warnings[0]


def test_right_gains_give_no_gain_warning(tmp_path):
    assert _gain_warnings(_free(), tmp_path) == []


def test_too_little_attitude_span_gives_no_verdict(tmp_path):
    """2°: cos θu spans 6e-4, under MIN_COS_SPAN; no verdict, even with a doubled gain."""
    r = _free(2.0, gain1=2.0)
    check = GainCheck(CFG)
    res = pl.run_batch(CFG, r)
    check.add(r.theta_m + r.theta_l, r.gamma1, r.gamma2, res.phase == pl.Phase.FREE)
    g1, g2 = check.result()
    assert g1.cos_span < MIN_COS_SPAN and not g1.verdict and not g2.verdict
    assert _gain_warnings(r, tmp_path) == []


def test_the_gain_fit_and_its_tolerance():
    """Right gains fit to 1 within the tolerance; the tolerance is K_SIGMA combined σ."""
    r = _free()
    check = GainCheck(CFG)
    res = pl.run_batch(CFG, r)
    check.add(r.theta_m + r.theta_l, r.gamma1, r.gamma2, res.phase == pl.Phase.FREE)
    for g in check.result():
        assert g.verdict and not g.off
        assert g.tolerance == pytest.approx(
            K_SIGMA * np.hypot(g.ratio_std, model_gain_std(CFG, g.gauge))
        )
        assert g.model_slope_nm < 0 and g.slope_nm == pytest.approx(g.ratio * g.model_slope_nm)
