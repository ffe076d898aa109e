"""Impact detector (beaksense.estimation.detection): twins, fixed rule, delays, false alarms."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from beaksense.errors import ModelError
from beaksense.estimation.detection import (
    DEFAULT_FLOOR_NM,
    DetectorSettings,
    ImpactDetector,
    impact_index,
)
from beaksense.estimation.pipeline import run_batch
from beaksense.recording import Recording
from beaksense.sim.scenarios import simulate_grasp
from beaksense.sim.sensors import NOISE_PRESETS, sensor_model_from_options
from beaksense.sim.sequences import SequenceParams, simulate_free_sequence
from beaksense.sim.simulator import BeakModel, SimulationParams

CONTACT_POINTS_M = (0.09, 0.12, 0.15, 0.18, 0.21, 0.24, 0.27, 0.295)
ATTITUDES_DEG = (0.0, -30.0, 30.0)
NOISE_SEEDS = (11, 12, 13, 14, 15)
BIAS_NM = 1e-4  # leftover gauge offset after the pipeline's online estimate


def typical(seed: int):
    return sensor_model_from_options(dict(NOISE_PRESETS["typical"], seed=seed))


def residue(cfg, rec: Recording) -> np.ndarray:
    """Γ1 − Γ1^p of every sample, as the pipeline computes it in one free segment."""
    return run_batch(cfg, rec, threshold_nm=math.inf).residue_nm


def synthetic_residue(seed: int, n: int = 6000) -> np.ndarray:
    """Ringing at the first mode with a varying amplitude, noise, then a contact step."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.005
    amp = 4e-3 * np.sin(2 * np.pi * t / 7.0) ** 2
    r = amp * np.sin(68.0 * t) + rng.normal(0.0, 4e-4, n)
    r[int(0.8 * n) :] += 0.012
    return r


# --- the two drivers -----------------------------------------------------------------
@pytest.mark.parametrize("method", ["adaptive", "fixed"])
def test_array_twin_in_random_chunks_equals_stepping(method):
    rng = np.random.default_rng(3)
    r = synthetic_residue(1)
    ok = rng.random(r.size) > 0.05
    r[rng.random(r.size) < 0.01] = np.nan  # a non-finite residue counts as invalid
    r[~ok & (rng.random(r.size) < 0.3)] = 1.0  # invalid samples must not trigger
    settings = DetectorSettings(method=method)

    stepper = ImpactDetector(settings)
    names = ("threshold_nm", "jump_threshold_nm", "average_threshold_nm", "average_nm")
    stepped = {name: [] for name in names}
    hit_step = r.size
    for i, (x, o) in enumerate(zip(r.tolist(), ok.tolist(), strict=True)):
        hit = stepper.step(x, o)
        for name in names:
            stepped[name].append(getattr(stepper, name))
        if hit:
            hit_step = i
            break

    chunked = ImpactDetector(settings)
    traced = {name: [] for name in names}
    pos, hit_array = 0, r.size
    while pos < r.size:
        size = int(rng.integers(1, 700))
        j, tr = chunked.first_impact(r[pos : pos + size], ok[pos : pos + size], trace=True)
        n = len(tr.threshold_nm)
        for name in names:
            traced[name].append(getattr(tr, name)[: min(j + 1, n)])
        if j < n:
            hit_array = pos + j
            break
        pos += size
    assert hit_array == hit_step
    assert hit_step < r.size  # the contact step is found
    for name in names:
        np.testing.assert_allclose(
            np.concatenate(traced[name]), stepped[name], rtol=1e-12, atol=1e-18, err_msg=name
        )
    for name in ("statistic", "jump_statistic", "average_statistic", "threshold_nm"):
        a, b = getattr(stepper, name), getattr(chunked, name)
        assert (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b, rel=1e-12)
    # both continue alike after the impact sample
    rest = r[hit_step + 1 : hit_step + 400]
    ok_rest = ok[hit_step + 1 : hit_step + 400]
    hits = [stepper.step(x, o) for x, o in zip(rest.tolist(), ok_rest.tolist(), strict=True)]
    expected = hits.index(True) if True in hits else rest.size
    assert chunked.first_impact(rest, ok_rest) == expected


def test_invalid_samples_neither_trigger_nor_update():
    r = synthetic_residue(2, 2000)[:1500]
    det, ref = ImpactDetector(), ImpactDetector()
    for x in r.tolist():
        assert det.step(x, True) == ref.step(x, True)
        assert not det.step(1.0, False)  # huge but invalid
        assert not det.step(math.nan, True)
        assert not det.step(math.inf, True)
        assert det.threshold_nm == ref.threshold_nm
        assert det.average_threshold_nm == ref.average_threshold_nm
    assert det.first_impact(np.full(10, 1.0), np.zeros(10, bool)) == 10


def test_reset_re_arms_like_a_new_detector():
    r = synthetic_residue(4)
    det = ImpactDetector()
    first = det.first_impact(r)
    assert first < r.size
    det.reset()
    assert det.first_impact(r) == first == ImpactDetector().first_impact(r)
    _, tr = ImpactDetector().first_impact(r, trace=True)
    assert tr.threshold_nm[0] == pytest.approx(DetectorSettings().threshold_nm)
    assert np.isnan(tr.threshold_nm[first + 1 :]).all()


def test_empty_and_all_invalid_blocks_keep_the_state():
    det = ImpactDetector()
    before = det.threshold_nm
    assert det.first_impact(np.empty(0)) == 0
    j, tr = det.first_impact(np.array([np.nan, 0.1]), np.array([True, False]), trace=True)
    assert j == 2 and det.threshold_nm == before
    np.testing.assert_array_equal(tr.threshold_nm, [before, before])


# --- the fixed method ----------------------------------------------------------------
def test_fixed_method_is_the_paper_rule():
    r = synthetic_residue(5)
    ok = np.random.default_rng(0).random(r.size) > 0.1
    gamma = 0.006
    settings = DetectorSettings(method="fixed", threshold_nm=gamma)
    expected = int(np.flatnonzero(ok & (np.abs(r) > gamma))[0])
    assert impact_index(r, ok, settings) == expected
    det = ImpactDetector(settings)
    hits = [det.step(x, o) for x, o in zip(r.tolist(), ok.tolist(), strict=True)]
    assert hits.index(True) == expected
    assert det.threshold_nm == gamma


def test_fixed_method_matches_the_pipeline_detector(cfg):
    model = BeakModel(cfg, SimulationParams(n_elements=30, sensors=typical(1)))
    g = simulate_grasp(cfg, 0.2, math.radians(10), model=model, duration_s=1.0)
    rec = g.recording
    gamma1 = rec.gamma1.copy()
    gamma1[[40, 41, 90]] = np.nan  # held by the pipeline, invalid for the detector
    rec = Recording.from_arrays(rec.t, gamma1, rec.gamma2, rec.theta_m, rec.theta_l)
    (event,) = run_batch(cfg, rec).events[:1]
    ok = np.isfinite(gamma1)
    fixed = DetectorSettings.from_config(cfg, method="fixed")
    assert fixed.threshold_nm == cfg.estimator.impact_threshold_nm
    assert impact_index(residue(cfg, rec), ok, fixed) == event.impact_index


# --- settings ------------------------------------------------------------------------
def test_settings_from_config(cfg):
    s = DetectorSettings.from_config(cfg)
    assert s.method == "adaptive" and s.floor_nm == DEFAULT_FLOOR_NM
    assert s.threshold_nm == cfg.estimator.impact_threshold_nm
    assert s.sample_period_s == cfg.estimator.sample_period_s
    assert s.window_samples == 18  # one period of the prototype's first free mode
    assert (s.delay_samples, s.jump_delay_samples, s.average_delay_samples) == (2, 2, 10)
    est = SimpleNamespace(
        impact_threshold_nm=0.02,
        sample_period_s=0.01,
        impact_method="fixed",
        impact_floor_nm=1e-3,
        impact_average_window_s=0.05,
    )
    s = DetectorSettings.from_config(SimpleNamespace(estimator=est), scale_factor=4.0)
    assert (s.method, s.threshold_nm, s.floor_nm, s.scale_factor) == ("fixed", 0.02, 1e-3, 4.0)
    assert s.window_samples == 5


@pytest.mark.parametrize(
    "bad",
    [
        {"method": "cusum"},
        {"scale_factor": 0.0},
        {"floor_nm": -1e-3},
        {"ceiling_nm": 1e-3},
        {"envelope_decay_s": math.inf},
        {"initial_threshold_nm": 0.0},
    ],
)
def test_invalid_settings_raise(bad):
    with pytest.raises(ModelError):
        DetectorSettings(**bad)


# --- targets on simulated grasps -----------------------------------------------------
@pytest.fixture(scope="module")
def grasp_delays(cfg):
    """Delays [samples] after the first sample at/after first contact, per grasp."""
    model = BeakModel(cfg, SimulationParams())
    settings = DetectorSettings.from_config(cfg)
    out: dict[str, list[tuple[float, float, int]]] = {"clean": [], "typical": [], "bias": []}
    for xc in CONTACT_POINTS_M:
        for att in ATTITUDES_DEG:
            g = simulate_grasp(
                cfg,
                xc,
                math.radians(10),
                attitude_rad=math.radians(att),
                model=model,
                duration_s=1.0,
            )
            k = g.first_contact_index
            out["clean"].append(
                (xc, att, impact_index(residue(cfg, g.recording), None, settings) - k)
            )
            raw = g.raw
            n = raw.t_s.size
            for seed in NOISE_SEEDS:
                signals = typical(seed).read(
                    cfg,
                    raw.gamma1_nm,
                    raw.gamma2_nm,
                    raw.theta_motor_rad,
                    np.full(n, raw.theta_l_rad),
                )
                r = residue(cfg, Recording.from_arrays(raw.t_s, *signals))
                out["typical"].append((xc, att, impact_index(r, None, settings) - k))
                out["bias"].append((xc, att, impact_index(r + BIAS_NM, None, settings) - k))
    return out


def test_noise_free_grasps_detected_within_two_samples(grasp_delays):
    late = [d for d in grasp_delays["clean"] if not 0 <= d[2] <= 2]
    assert not late, late


@pytest.mark.parametrize("case", ["typical", "bias"])
def test_noisy_grasps_detected_within_four_samples(grasp_delays, case):
    late = [d for d in grasp_delays[case] if not 0 <= d[2] <= 4]
    assert not late, late


def test_adaptive_beats_the_fixed_threshold_near_the_tip(cfg):
    g = simulate_grasp(cfg, 0.295, math.radians(10), model=BeakModel(cfg), duration_s=1.0)
    r, k = residue(cfg, g.recording), g.first_contact_index
    adaptive = impact_index(r, None, DetectorSettings.from_config(cfg)) - k
    fixed = impact_index(r, None, DetectorSettings.from_config(cfg, method="fixed")) - k
    assert adaptive <= 2 < fixed


# --- false alarms in free motion -----------------------------------------------------
def test_no_false_alarm_in_random_free_motion(cfg):
    """6 × 30 s of FE free motion (moves up to 2 rad/s, attitude changes over ±30°) read
    with 10 noise seeds: 30 min of noisy residue, with and without a leftover offset."""
    model = BeakModel(cfg, SimulationParams(n_elements=30))
    adaptive = DetectorSettings.from_config(cfg)
    fixed = DetectorSettings.from_config(cfg, method="fixed")
    alarms, fixed_alarms, records = [], 0, 0
    for i in range(6):
        params = SequenceParams(attitude_max_rate_rad_s=2.0 if i % 2 else 1.0)
        seq = simulate_free_sequence(cfg, 200 + i, params, model=model)
        readings = [("clean", seq.recording(cfg))]
        readings += [(s, seq.recording(cfg, typical(300 + 10 * i + s))) for s in range(10)]
        for label, rec in readings:
            r = residue(cfg, rec)
            records += 1
            for bias in (0.0, BIAS_NM):
                j = impact_index(r + bias, None, adaptive)
                if j < r.size:
                    alarms.append((i, label, bias, j))
            fixed_alarms += impact_index(r, None, fixed) < r.size
    assert not alarms, alarms
    assert fixed_alarms > records // 2  # the set is hard: the fixed γ false-alarms on it
