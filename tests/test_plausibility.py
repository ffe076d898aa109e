"""Sample plausibility: a gauge on a flat top (a clip inside the range) is invalid; a
gauge's gain is checked against the beam's weight moment in free motion."""

from __future__ import annotations

import dataclasses
import importlib.util
import itertools
import json
import math

import numpy as np
import pytest

import beaksense.estimation.pipeline as pl
from beaksense.config import SensorConfig
from beaksense.estimation.conditioning import (
    FLAT_TOP_SAMPLES,
    FlatTopDetector,
    InputConditioner,
)
from beaksense.estimation.contact import Reason
from beaksense.estimation.detection import ContactPlausibility
from beaksense.estimation.gain_check import K_SIGMA, MIN_COS_SPAN, GainCheck, model_gain_std
from beaksense.io import protocol as proto
from beaksense.io.emulator import board_fields, board_samples
from beaksense.io.formats import write_recording
from beaksense.recording import Recording
from beaksense.runner import LiveSession, estimate_file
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


# --- samples of a held contact that the beam cannot produce


def _contact_sample(r: Recording) -> int:
    """A sample in the middle of the held grasp (estimating in the clean run)."""
    est = np.flatnonzero(pl.run_streaming(CFG, r).phase == pl.Phase.ESTIMATING)
    return int(est[est.size // 2])


def _with(r: Recording, column: str, i: int, value: float) -> Recording:
    g = getattr(r, column).copy()
    g[i] = value
    return dataclasses.replace(r, **{column: g})


def _event_json(res: pl.PipelineResult) -> list[dict]:
    return [e.to_json() for e in res.events]


@pytest.mark.parametrize("noise_nm", [2e-4, 0.0])
@pytest.mark.parametrize(
    "column, change",
    [
        ("gamma1", lambda v: v + 0.2),  # 0.0285 → 0.2285 N·m: a flipped digit
        ("gamma2", lambda v: v + 0.2),  # |M2| > |M1|: no load gives it
        ("gamma2", lambda v: -v),  # the sign of gauge 2 flipped
        ("gamma1", lambda v: v - 0.02),  # M1 down to 0.0085: M2 > M1
    ],
)
def test_a_wild_sample_in_a_held_grasp_is_as_if_it_never_came(noise_nm, column, change):
    """Flagged ``non_finite_input``; the events are exactly those of the same recording with
    that sample missing (NaN, the reference), in streaming and in blocks; one event."""
    r = _grasp(noise_nm)
    i = _contact_sample(r)
    wild = _with(r, column, i, change(float(getattr(r, column)[i])))
    missing = _with(r, column, i, math.nan)
    s, b, ref = pl.run_streaming(CFG, wild), pl.run_batch(CFG, wild), pl.run_streaming(CFG, missing)
    assert s.reason[i] == Reason.NON_FINITE_INPUT and b.reason[i] == Reason.NON_FINITE_INPUT
    assert len(ref.events) == 1 and ref.events[0].valid
    assert _event_json(s) == _event_json(ref) == _event_json(b)
    np.testing.assert_array_equal(s.contact_point_m[i + 1 :], ref.contact_point_m[i + 1 :])
    p = pl.StreamingPipeline(CFG)
    pl.step_samples(p, wild.t, [wild.gamma1, wild.gamma2, wild.theta_m, wild.theta_l])
    assert p.contact_holds == 1 and p.wild_samples == 2  # (and the impact bounce's one)


def _followed(
    r: Recording, monkeypatch, cfg: SensorConfig = CFG
) -> tuple[pl.PipelineResult, pl.PipelineResult, int]:
    """The run with the rule, the run without it, and the samples held."""
    p = pl.StreamingPipeline(cfg)
    cols = [r.gamma1, r.gamma2, r.theta_m, r.theta_l]
    with_rule = pl.step_samples(p, r.t, cols)
    with_rule.events = p.finish()
    with monkeypatch.context() as m:
        m.setattr(ContactPlausibility, "jump", lambda self, a, b: False)
        m.setattr(ContactPlausibility, "inconsistent", lambda self, a, b: False)
        without = pl.run_streaming(cfg, r)
    return with_rule, without, p.contact_holds


def _same_but_the_held_sample(a: pl.PipelineResult, b: pl.PipelineResult, holds: int) -> None:
    """The events of ``a`` (with the rule) are those of ``b`` (without), but for the held
    samples' own estimates: fewer valid ones by those of them valid in ``b``, and the
    object's compliance fitted without them (one sample of hundreds)."""
    held = (a.reason == Reason.NON_FINITE_INPUT) & (b.reason != Reason.NON_FINITE_INPUT)
    assert held.sum() == holds
    lost = int((b.reason[held] == Reason.VALID).sum())
    assert len(a.events) == len(b.events)
    for ea, eb in zip(a.events, b.events, strict=True):
        ja, jb = ea.to_json(), eb.to_json()
        assert ja.pop("n_valid_estimates") == jb.pop("n_valid_estimates") - lost
        for key in ("object_compliance_m_per_n", "object_compliance_std_m_per_n"):
            va, vb = ja.pop(key), jb.pop(key)
            assert (va is None) == (vb is None)
            if va is not None:
                assert va == pytest.approx(vb, rel=1e-3)
        assert ja == jb


def _step_from(r: Recording, i: int, d1: float, d2: float) -> Recording:
    g1, g2 = r.gamma1.copy(), r.gamma2.copy()
    g1[i:] += d1
    g2[i:] += d2
    return dataclasses.replace(r, gamma1=g1, gamma2=g2)


def test_a_second_contact_within_a_sample_is_followed(monkeypatch):
    """0.1 N more at 150 mm from one sample on: held for a sample, then the fit takes it
    as it would without the rule (the same events)."""
    r = _grasp()
    i = _contact_sample(r)
    x2, f, x = CFG.gauges.x2_m, 0.1, 0.15
    stepped = _step_from(r, i, f * x, f * (x - x2))
    with_rule, without, holds = _followed(stepped, monkeypatch)
    assert holds == 1 and with_rule.reason[i] == Reason.NON_FINITE_INPUT
    _same_but_the_held_sample(with_rule, without, holds)
    assert len(without.events) == 1 and without.events[0].force_n > 0.2


def test_a_slip_within_a_sample_is_followed(monkeypatch):
    """The contact point jumps from 240 to 200 mm at the same force: followed."""
    r = _grasp()
    i = _contact_sample(r)
    f = 0.1524
    slipped = _step_from(r, i, f * (0.20 - 0.24), f * (0.20 - 0.24))
    with_rule, without, holds = _followed(slipped, monkeypatch)
    assert holds == 1
    _same_but_the_held_sample(with_rule, without, holds)
    assert without.events[0].valid and without.events[0].contact_point_m < 0.21


def test_a_release_within_a_sample_is_followed(monkeypatch):
    """The moments drop back to free motion's at once: the release is that of the run
    without the rule, on the same sample."""
    r = _grasp()
    i = _contact_sample(r)
    free = pl.run_streaming(CFG, r).events[0].impact_index - 10
    g1, g2 = r.gamma1.copy(), r.gamma2.copy()
    g1[i:], g2[i:] = g1[free], g2[free]
    released = dataclasses.replace(r, gamma1=g1, gamma2=g2)
    with_rule, without, holds = _followed(released, monkeypatch)
    assert holds == 1
    _same_but_the_held_sample(with_rule, without, holds)
    assert without.events[0].release_index is not None and without.events[0].valid


def test_an_inconsistent_sample_below_the_jump_level_is_caught_by_its_own_rule(monkeypatch):
    """A light contact at 85 mm (M2 small): gauge 2's sample moved to the other sign than M1,
    beyond what any load gives by more than 5σ but by less than the jump level from the
    previous sample: the consistency rule holds it (and the next sample drops it); without
    that rule it enters the fit."""
    r = synthetic_grasp(CFG, 0.085, math.radians(0.3), noise_nm=2e-4, seed=0).recording
    i = _contact_sample(r)
    p = pl.StreamingPipeline(CFG)
    pl.step_samples(p, r.t[:i], [c[:i] for c in (r.gamma1, r.gamma2, r.theta_m, r.theta_l)])
    check, zero = p.contact_check, p.zero
    m1, m2, _ = p.tracker.moments(
        r.gamma1[i] - zero.offset1_nm, r.gamma2[i] - zero.offset2_nm, r.theta_m[i] + r.theta_l[i]
    )
    lower = [v for v in m2 - np.linspace(0.0, 0.01, 4001) if check.inconsistent(m1, v)]
    target = lower[0]
    assert m1 > 0 and target < 0 and not check.jump(m1, target)
    bad = _with(r, "gamma2", i, r.gamma2[i] + (target - m2))
    q = pl.StreamingPipeline(CFG)
    res = pl.step_samples(q, bad.t, [bad.gamma1, bad.gamma2, bad.theta_m, bad.theta_l])
    assert res.reason[i] == Reason.NON_FINITE_INPUT
    assert q.inconsistent_samples == 1 and q.contact_wild_samples == 1
    with monkeypatch.context() as m:
        m.setattr(ContactPlausibility, "inconsistent", lambda self, a, b: False)
        assert pl.run_streaming(CFG, bad).reason[i] != Reason.NON_FINITE_INPUT


def test_cone_distance_against_a_brute_force_minimum():
    """The closed form against the minimum over a fine grid of the cone's edges, for
    random metrics and points (the double cone 0 ≤ M2/M1 ≤ 1 here, no tolerance)."""
    rng = np.random.default_rng(5)
    check = ContactPlausibility(0.1, 0.3, 0.0, 0.005, 0.05, 11.0)
    for _ in range(200):
        a = rng.normal(size=(2, 2))
        cov = a @ a.T + 0.1 * np.eye(2)
        check.start(0.0, 0.0, 0.0)
        check._c11, check._c12, check._c22 = cov[0, 0], cov[0, 1], cov[1, 1]
        check._weights()
        w = np.linalg.inv(cov)
        p = rng.normal(size=2) * 3
        t = np.linspace(-20, 20, 40001)
        best, slack = math.inf, 0.0
        for r in (0.0, 1.0):
            e = np.array([1.0, r])
            d = p[None, :] - t[:, None] * e[None, :]
            best = min(best, float(np.einsum("ij,jk,ik->i", d, w, d).min()))
            # the grid's point is within half a step of the minimum along the line
            slack = max(slack, float(e @ w @ e) * (0.5 * (t[1] - t[0])) ** 2)
        inside = (0.0 <= p[1] / p[0] <= 1.0) if p[0] != 0 else False
        got = check.cone_distance2(*p)
        if inside:
            assert got == 0.0
        else:
            assert best - slack - 1e-12 <= got <= best + 1e-12


# --- the same rules live


def _live_events(r: Recording) -> tuple[LiveSession, list]:
    fields = board_fields(CFG, r)
    session = LiveSession(CFG)
    for k, f in enumerate(fields):
        session.feed(proto.encode_sample(k, round(k * T * 1e6), *f))
    return session, session.finish()


@pytest.mark.parametrize("column, delta", [("gamma1", 0.2), ("gamma2", 0.2)])
def test_live_flags_a_wild_and_an_inconsistent_sample_as_a_file_does(tmp_path, column, delta):
    """The board's lines of the grasp with one sample changed, fed to the live session: the
    same events as the file of what the board sent (estimate, blocks), and the sample
    dropped the same way (counted by the live pipeline)."""
    r = _grasp()
    i = _contact_sample(r)
    bad = _with(r, column, i, float(getattr(r, column)[i]) + delta)
    session, events = _live_events(bad)
    t, g1, g2, tm, tl = board_samples(CFG, bad)
    sent = Recording.from_arrays(
        np.array(t), np.array(g1), np.array(g2), np.array(tm), np.array(tl)
    )
    path = tmp_path / "sent.csv"
    write_recording(sent, path, CFG)
    run = estimate_file(path, CFG)
    assert [e.to_json() for e in events] == [e.to_json() for e in run.events]
    assert len(events) == 1 and events[0].valid
    p = session.pipeline
    assert p.contact_holds == 1 and p.wild_samples == 2
    assert p.inconsistent_samples == (1 if column == "gamma2" else 0)
    assert any("dropped" in w for w in run.warnings)


def test_live_warns_of_a_doubled_gain_once_naming_the_gauge():
    """Free motion with gauge 1's readings doubled over the live path: one warning naming
    gauge 1, in the echo and in the summary; none with the right gains."""
    lines: list[str] = []
    for gain1, expected in ((2.0, 1), (1.0, 0)):
        lines.clear()
        r = _free(gain1=gain1)
        session = LiveSession(CFG, echo=lines.append)
        for k, f in enumerate(board_fields(CFG, r)):
            session.feed(proto.encode_sample(k, round(k * T * 1e6), *f))
        events = session.finish()
        warned = [w for w in lines if "gain looks" in w]
        assert len(warned) == expected, lines
        summary = json.loads(session.summary_json(events))
        assert len(summary["warnings"]) == expected
        if expected:
            assert warned[0].startswith("warning: live: gauge 1 gain looks ")


# --- a motor angle faster than the servo moves


def _motor_reach_cases() -> dict[str, tuple[Recording, int]]:
    """Recordings and the sample whose θm is made wild: in free motion, and in a grasp."""
    grasp = _grasp()
    free = synthetic_free_motion(CFG, noise_nm=2e-4)
    return {"grasp": (grasp, _contact_sample(grasp)), "free motion": (free, free.t.size // 2)}


@pytest.mark.parametrize("method", ["beaksense", "paper"])
@pytest.mark.parametrize("case", ["grasp", "free motion"])
def test_a_motor_angle_beyond_the_servos_reach_is_as_if_it_never_came(method, case):
    """θm of one sample 0.3 rad off (12 × the 25 mrad the servo's 5 rad/s move in a sample):
    flagged ``non_finite_input``, the events exactly those of the same recording with that
    sample missing, in streaming and in blocks (any split), one event or none."""
    cfg = _with_method(method)
    r, i = _motor_reach_cases()[case]
    reach = cfg.control.max_rate_rad_s * T
    assert 10 * reach < 0.3
    wild = _with(r, "theta_m", i, float(r.theta_m[i]) + 0.3)
    missing = _with(r, "theta_m", i, math.nan)
    s, ref = pl.run_streaming(cfg, wild), pl.run_streaming(cfg, missing)
    assert s.reason[i] == Reason.NON_FINITE_INPUT
    assert _event_json(s) == _event_json(ref)
    assert len(ref.events) == (1 if case == "grasp" else 0)
    for kernel in ("numpy", "auto"):
        b = pl.run_batch(cfg, wild, kernel=kernel)
        assert b.reason[i] == Reason.NON_FINITE_INPUT and _event_json(b) == _event_json(ref)
    p = pl.BatchPipeline(cfg)
    cols = (wild.t, wild.gamma1, wild.gamma2, wild.theta_m, wild.theta_l)
    for a, z in itertools.pairwise((0, i - 1, i, i + 1, r.t.size)):
        p.process(*(c[a:z] for c in cols))
    assert [e.to_json() for e in p.finish()] == _event_json(ref)
    assert _conditioner(p).motor_jumps == 1


def _conditioner(p: pl.BatchPipeline) -> InputConditioner:
    """The conditioner that saw the samples (the beaksense method's is its stepper's)."""
    return getattr(p, "_stepper", p).conditioner


def test_the_servos_reach_grows_with_the_time_since_the_last_valid_sample():
    """The check against independent numbers: 5 rad/s and 2 counts of 2.1 mrad; a θm
    within reach of the last valid one is valid, one count more is not, also after an
    invalid sample (two samples of reach) and a gap in the times (the recorded time)."""
    q = CFG.calibration.rad_per_count
    cond = InputConditioner(T, 0.75, 5.0, q)
    assert cond.condition(0, 0.0, 0.0, 0.0, 0.0, 0.0)[0]
    within = 5.0 * T + 2 * q - 1e-9
    assert cond.condition(1, T, 0.0, 0.0, within, 0.0)[0]
    assert not cond.condition(2, 2 * T, 0.0, 0.0, within + (5.0 * T + 2 * q) + q, 0.0)[0]
    # two samples since the last valid one (sample 1)
    assert cond.condition(3, 3 * T, 0.0, 0.0, within + 2 * 5.0 * T + 2 * q - 1e-9, 0.0)[0]
    # a gap of about 1 s in the recorded times: ~5 rad of reach (2 rad within it)
    assert cond.condition(4, 1.0, 0.0, 0.0, 2.0, 0.0)[0]
    assert cond.motor_jumps == 1


def test_a_lasting_motor_jump_is_a_fault_until_the_angle_is_back():
    """θm 0.3 rad off from one sample on for 20 samples (an encoder re-zeroed and put
    back): all 20 invalid (the reach does not grow while the jump lasts), the first sample
    back valid; in one block, in blocks of 3 and one sample at a time."""
    r = _grasp()
    i = _contact_sample(r)
    tm = r.theta_m.copy()
    tm[i : i + 20] += 0.3
    cols = (r.t, r.gamma1, r.gamma2, tm, r.theta_l)
    scalar = InputConditioner(T, 0.75, 5.0, CFG.calibration.rad_per_count)
    ok = np.array([scalar.condition(k, *row)[0] for k, row in enumerate(zip(*cols, strict=True))])
    np.testing.assert_array_equal(np.flatnonzero(~ok), np.arange(i, i + 20))
    assert (scalar.motor_jumps, scalar.motor_faults) == (20, 1) and not scalar.motor_fault
    for size in (r.t.size, 3):
        c = InputConditioner(T, 0.75, 5.0, CFG.calibration.rad_per_count)
        got = [
            c.condition_arrays(a, *(x[a : a + size] for x in cols)).ok
            for a in range(0, r.t.size, size)
        ]
        np.testing.assert_array_equal(np.concatenate(got), ok)
        assert (c.motor_jumps, c.motor_faults) == (20, 1)


@pytest.mark.parametrize("method", ["beaksense", "paper"])
def test_genuine_motor_moves_at_the_servos_full_speed_are_never_flagged(method):
    """A beak opening and closing at exactly the servo's top speed, encoder-quantised:
    no sample flagged."""
    cfg = _with_method(method)
    r = synthetic_free_motion(cfg, noise_nm=2e-4)
    v, q = cfg.control.max_rate_rad_s, cfg.calibration.rad_per_count
    tri = np.abs(((r.t * v) % 0.4) - 0.2)  # a triangle of ±0.1 rad at v rad/s
    theta = np.round(tri / q) * q
    fast = dataclasses.replace(r, theta_m=theta)
    assert np.max(np.abs(np.diff(theta))) > v * T  # quantised: above the speed per sample
    p = pl.StreamingPipeline(cfg)
    pl.step_samples(p, fast.t, [fast.gamma1, fast.gamma2, fast.theta_m, fast.theta_l])
    assert p.conditioner.motor_jumps == 0
    b = pl.BatchPipeline(cfg)
    b.process(fast.t, fast.gamma1, fast.gamma2, fast.theta_m, fast.theta_l)
    assert _conditioner(b).motor_jumps == 0


# --- the paper method: the same rules in its per-sample, NumPy and compiled paths

PAPER = _with_method("paper")
HAS_NUMBA = importlib.util.find_spec("numba") is not None
KERNELS = ("numpy", "compiled") if HAS_NUMBA else ("numpy",)


def _paper_runs(r: Recording, cuts: tuple[int, ...] = ()) -> list[pl.PipelineResult]:
    """Streaming, then each batch kernel in one block, then each in blocks cut at ``cuts``."""
    runs = [pl.run_streaming(PAPER, r)]
    runs += [pl.run_batch(PAPER, r, kernel=kernel) for kernel in KERNELS]
    cols = (r.t, r.gamma1, r.gamma2, r.theta_m, r.theta_l)
    for kernel in KERNELS if cuts else ():
        p = pl.BatchPipeline(PAPER, kernel=kernel)
        parts = [p.process(*(c[a:z] for c in cols)) for a, z in itertools.pairwise(cuts)]
        res = pl.PipelineResult(
            t=r.t, **{n: np.concatenate([getattr(q, n) for q in parts]) for n in _COLUMNS}
        )
        res.events = p.finish()
        runs.append(res)
    return runs


_COLUMNS = (
    "phase",
    "residue_nm",
    "gamma1_filtered_nm",
    "gamma2_filtered_nm",
    "theta_u_filtered_rad",
    "contact_point_m",
    "force_n",
    "reason",
)


def _assert_same_runs(runs: list[pl.PipelineResult]) -> None:
    """Every path gives the per-sample path's phases, reasons and events; its values to
    round-off (1e-12 of each column; the residues, which the batch kernels evaluate in
    another order, to 1e-12 N·m as in tests/test_batch_compiled.py)."""
    first = runs[0]
    for other in runs[1:]:
        np.testing.assert_array_equal(other.phase, first.phase)
        np.testing.assert_array_equal(other.reason, first.reason)
        for name in _COLUMNS[1:-1]:
            x, y = getattr(other, name), getattr(first, name)
            scale = np.nanmax(np.abs(y), initial=0.0) or 1.0
            atol = max(1e-12 * scale, 1e-12 if name == "residue_nm" else 0.0)
            np.testing.assert_allclose(x, y, rtol=0, atol=atol, err_msg=name)
        assert len(other.events) == len(first.events)
        for a, b in zip(other.events, first.events, strict=True):
            ja, jb = a.to_json(), b.to_json()
            for key, value in jb.items():
                if isinstance(value, float):
                    assert ja[key] == pytest.approx(value, rel=1e-9, abs=1e-15), key
                else:
                    assert ja[key] == value, key


@pytest.mark.parametrize("noise_nm", [2e-4, 0.0])
@pytest.mark.parametrize(
    "column, change, splits",
    [
        ("gamma1", lambda v: v + 0.2, False),  # a flipped digit
        ("gamma1", lambda v: v - 0.2, True),  # the filtered force below release_force_n
        ("gamma2", lambda v: v + 0.2, True),  # |M2| > |M1|: no load gives it
        ("gamma2", lambda v: -v, False),  # the sign of gauge 2 flipped
    ],
)
def test_paper_a_wild_sample_in_a_held_grasp_is_as_if_it_never_came(
    noise_nm, column, change, splits, monkeypatch
):
    """The paper method: the wild sample flagged ``non_finite_input``, the events exactly
    those of the recording with that sample missing (NaN, the reference), in streaming,
    in both batch kernels and in blocks cut around it; without the rule two of the four
    split the grasp into two events."""
    r = _grasp(noise_nm)
    est = np.flatnonzero(pl.run_streaming(PAPER, r).phase == pl.Phase.ESTIMATING)
    i = int(est[est.size // 2])
    wild = _with(r, column, i, change(float(getattr(r, column)[i])))
    ref = pl.run_streaming(PAPER, _with(r, column, i, math.nan))
    assert len(ref.events) == 1 and ref.events[0].valid and ref.events[0].release_index is None
    runs = _paper_runs(wild, (0, i - 1, i, i + 1, i + 2, r.t.size))
    _assert_same_runs(runs)
    s = runs[0]
    assert s.reason[i] == Reason.NON_FINITE_INPUT
    assert _event_json(s) == _event_json(ref)
    np.testing.assert_array_equal(s.contact_point_m[i + 1 :], ref.contact_point_m[i + 1 :])
    p = pl.StreamingPipeline(PAPER)
    pl.step_samples(p, wild.t, [wild.gamma1, wild.gamma2, wild.theta_m, wild.theta_l])
    assert p.contact_holds == 1 and p.contact_wild_samples == 1
    with monkeypatch.context() as m:
        m.setattr(ContactPlausibility, "jump", lambda self, a, b: False)
        m.setattr(ContactPlausibility, "inconsistent", lambda self, a, b: False)
        assert len(pl.run_streaming(PAPER, wild).events) == (2 if splits else 1)


def test_paper_a_second_contact_within_a_sample_is_followed(monkeypatch):
    """The paper method: 0.3 N more at 150 mm from one sample on (0.045 N·m at gauge 1,
    beyond the paper's jump level of 11·√2·γ/6 = 0.026 N·m): held for a sample, then
    the filters take it again from their state before it: the events are those without
    the rule (but the held sample's own estimate), and every later sample's estimate is
    the same, in every path."""
    r = _grasp()
    est = np.flatnonzero(pl.run_streaming(PAPER, r).phase == pl.Phase.ESTIMATING)
    i = int(est[est.size // 2])
    x2, f, x = CFG.gauges.x2_m, 0.3, 0.15
    stepped = _step_from(r, i, f * x, f * (x - x2))
    with_rule, without, holds = _followed(stepped, monkeypatch, PAPER)
    assert holds == 1 and with_rule.reason[i] == Reason.NON_FINITE_INPUT
    _same_but_the_held_sample(with_rule, without, holds)
    np.testing.assert_array_equal(with_rule.force_n[i + 1 :], without.force_n[i + 1 :])
    assert len(without.events) == 1 and without.events[0].force_n > 0.4
    _assert_same_runs(_paper_runs(stepped, (0, i, i + 1, r.t.size)))


# --- after a release: the re-arm time and the first free samples


def _two_grasps(cfg: SensorConfig, noise_nm: float = 2e-4) -> Recording:
    """Two grasps at 220 mm (close, push 3°, hold, open, rest), 4 s apart, at 5 ms."""
    from beaksense.synthetic import minimum_jerk, synthetic_recording

    t = np.arange(1600) * T
    phase = np.mod(t, 4.0)
    push, open_angle = math.radians(3), math.radians(15)
    travel = open_angle + push
    theta = open_angle - travel * minimum_jerk((phase - 0.3) / 0.5)
    theta = theta + travel * minimum_jerk((phase - 2.5) / 0.5)
    return synthetic_recording(cfg, t, theta, 0.0, 0.22, noise_nm=noise_nm, seed=0)


def _released(cfg: SensorConfig) -> tuple[Recording, pl.PipelineResult, int, int]:
    r = _two_grasps(cfg)
    clean = pl.run_streaming(cfg, r)
    assert len(clean.events) == 2 and all(e.valid for e in clean.events)
    release = clean.events[0].release_index
    assert release is not None
    return r, clean, release, pl.PipelineSettings.from_config(cfg).rearm_samples


def _runs(cfg: SensorConfig, r: Recording) -> list[pl.PipelineResult]:
    """Streaming, the batch kernels, and the blocks (every 7 samples) of the method."""
    if cfg.estimator.method == "paper":
        return _paper_runs(r, (*range(0, r.t.size, 7), r.t.size))
    runs = [pl.run_streaming(cfg, r), pl.run_batch(cfg, r)]
    p = pl.BatchPipeline(cfg)
    cols = (r.t, r.gamma1, r.gamma2, r.theta_m, r.theta_l)
    for a in range(0, r.t.size, 7):
        p.process(*(c[a : a + 7] for c in cols))
    res = pl.PipelineResult.empty(r.t, p.threshold_nm)
    res.events = p.finish()
    runs.append(res)
    return runs


@pytest.mark.parametrize("method", ["beaksense", "paper"])
@pytest.mark.parametrize("where", ["re-arm time", "re-arm sample", "first free samples"])
@pytest.mark.parametrize("delta", [0.2, -0.2])
def test_a_wild_sample_after_a_release_never_starts_an_event(method, where, delta):
    """Gauge 1 off by ±0.2 N·m for one sample in the re-arm time after the first grasp's
    release (its middle, its last sample), at the sample the detector re-arms on, or 1 and
    5 samples after: the two grasps' events, as without the sample (NaN), in streaming, in
    blocks and in the batch kernels. Before, every one in the re-arm time or at its last
    sample gave a third, phantom event (both methods), and so did the paper method's in
    the first free samples."""
    cfg = _with_method(method)
    r, clean, release, rearm = _released(cfg)
    offsets = {
        "re-arm time": (rearm // 2, rearm - 1),
        "re-arm sample": (rearm,),
        "first free samples": (rearm + 1, rearm + 5),
    }[where]
    for off in offsets:
        i = release + off
        wild = _with(r, "gamma1", i, float(r.gamma1[i]) + delta)
        ref = pl.run_streaming(cfg, _with(r, "gamma1", i, math.nan))
        assert [e.impact_index for e in ref.events] == [e.impact_index for e in clean.events]
        for res in _runs(cfg, wild):
            assert [(e.impact_index, e.release_index) for e in res.events] == [
                (e.impact_index, e.release_index) for e in ref.events
            ], (off, delta)
            assert all(e.valid for e in res.events)


@pytest.mark.parametrize("method", ["beaksense", "paper"])
def test_a_genuine_second_contact_right_after_the_re_arm_is_detected(method):
    """A load of 0.1 N at 200 mm from the sample after the re-arm on, for 0.5 s: an event
    there, found within two samples (one for the hold of its first sample), in every
    path; and the second grasp's event after it."""
    cfg = _with_method(method)
    r, clean, release, rearm = _released(cfg)
    i = release + rearm + 1
    span = slice(i, i + round(0.5 / T))
    x2, f, x = CFG.gauges.x2_m, 0.1, 0.2
    g1, g2 = r.gamma1.copy(), r.gamma2.copy()
    g1[span] += f * x
    g2[span] += f * (x - x2)
    touched = dataclasses.replace(r, gamma1=g1, gamma2=g2)
    for res in _runs(cfg, touched):
        impacts = [e.impact_index for e in res.events]
        assert len(impacts) == 3, impacts
        assert i <= impacts[1] <= i + 2
        assert impacts[2] == clean.events[1].impact_index


def test_live_drops_a_wild_sample_after_a_release_as_a_file_does(tmp_path):
    """The board's lines of two grasps with gauge 1 off by 0.2 N·m for one sample in the
    re-arm time, fed to the live session: the file's two events."""
    r, clean, release, rearm = _released(CFG)
    i = release + rearm // 2
    bad = _with(r, "gamma1", i, float(r.gamma1[i]) + 0.2)
    session, events = _live_events(bad)
    t, g1, g2, tm, tl = board_samples(CFG, bad)
    sent = Recording.from_arrays(
        np.array(t), np.array(g1), np.array(g2), np.array(tm), np.array(tl)
    )
    path = tmp_path / "sent.csv"
    write_recording(sent, path, CFG)
    run = estimate_file(path, CFG)
    assert len(events) == len(run.events) == 2 and all(e.valid for e in events)
    for a, b in zip(events, run.events, strict=True):
        ja, jb = a.to_json(), b.to_json()
        for key in ("impact_time_s", "estimate_time_s", "release_time_s"):  # k·T vs the CSV's
            assert ja.pop(key) == pytest.approx(jb.pop(key), rel=1e-12)
        assert ja == jb
    assert session.pipeline.wild_samples >= 1


# --- one wild sample of any size: the sweep of benchmarks/wild_samples.py, in brief


def _noisy_grasp(seed: int = 0) -> Recording:
    """The synthetic grasp at 240 mm with the prototype's typical 2e-4 N·m gauge noise."""
    return (
        _grasp(2e-4)
        if seed == 0
        else synthetic_grasp(CFG, 0.24, noise_nm=2e-4, seed=seed).recording
    )


def test_paper_a_gauge_1_sample_0_02_low_in_a_held_grasp_is_dropped():
    """The paper method, gauge 1 −0.02 N·m for one sample late in the hold (8 samples
    before the settled estimate), back at the next: below the old floor's jump level of
    11·√2·γ/6 = 0.026 N·m, so it entered the low-pass and moved the settled estimate (an
    invalid ``not_steady`` one nearer the end). The floor is now the gauges' noise measured
    on the free motion before the contact (third differences; 2e-4 N·m here, within 10 %):
    flagged ``non_finite_input``, the events those of the recording with that sample
    missing (NaN), in every path."""
    r = _grasp()
    clean = pl.run_streaming(PAPER, r)
    i = clean.events[0].estimate_index - 8
    wild = _with(r, "gamma1", i, float(r.gamma1[i]) - 0.02)
    ref = pl.run_streaming(PAPER, _with(r, "gamma1", i, math.nan))
    runs = _paper_runs(wild, (0, i - 1, i, i + 1, r.t.size))
    _assert_same_runs(runs)
    assert runs[0].reason[i] == Reason.NON_FINITE_INPUT
    assert _event_json(runs[0]) == _event_json(ref)
    assert len(ref.events) == 1 and ref.events[0].valid
    p = pl.StreamingPipeline(PAPER)
    pl.step_samples(p, wild.t, [wild.gamma1, wild.gamma2, wild.theta_m, wild.theta_l])
    assert p.contact_wild_samples == 1
    assert math.sqrt(0.5 * p._paper_floor) == pytest.approx(2e-4, rel=0.1)


def test_paper_the_noise_floor_is_the_same_in_blocks_cut_anywhere():
    """The free samples' window that gives the floor: the same in streaming and in blocks
    of 7 (both kernels), over two grasps (the window starts afresh after the release)."""
    r = _two_grasps(PAPER)
    floors = []
    s = pl.StreamingPipeline(PAPER)
    for k in range(r.t.size):
        s.update(r.t[k], r.gamma1[k], r.gamma2[k], r.theta_m[k], r.theta_l[k])
        floors.append(s._paper_floor)
    assert floors[-1] != floors[0]  # measured
    for kernel in KERNELS:
        b = pl.BatchPipeline(PAPER, kernel=kernel)
        cols = (r.t, r.gamma1, r.gamma2, r.theta_m, r.theta_l)
        for a in range(0, r.t.size, 7):
            b.process(*(c[a : a + 7] for c in cols))
            assert b._paper_floor == floors[min(a + 6, r.t.size - 1)], (kernel, a)
        assert list(b._free_gauges) == list(s._free_gauges)


WILD_CASES = [
    # (column(s), offset [N·m or rad], where)
    (("gamma1",), -0.02, "end of hold"),
    (("gamma1",), 0.7, "held contact"),
    (("gamma2",), -0.0416, "held contact"),
    (("gamma1", "gamma2"), 0.171, "end of hold"),
    (("gamma1",), -0.346, "free motion"),
    (("theta_m",), 0.3, "held contact"),
    (("gamma1",), 0.7, "first estimate"),  # the reference of the check, before
    (("gamma2",), -0.7, "first estimate"),
    (("gamma1", "gamma2"), 0.7, "first estimate"),
]


def _wild_index(clean: pl.PipelineResult, where: str) -> int:
    e = clean.events[0]
    est = np.flatnonzero(clean.phase == pl.Phase.ESTIMATING)
    if where == "free motion":
        return e.impact_index - 40
    if where == "first estimate":
        return int(est[0])
    if where == "impact transient":
        return int(est[0]) + 2
    if where == "end of hold":
        return e.estimate_index - 8
    return int(est[(3 * est.size) // 4])


@pytest.mark.parametrize("path", ["batch", "streaming"])
@pytest.mark.parametrize("method", ["beaksense", "paper"])
@pytest.mark.parametrize("columns, offset, where", WILD_CASES)
def test_one_wild_sample_is_flagged_and_changes_nothing_beyond_sigma(
    method, path, columns, offset, where
):
    """One sample off by ``offset`` (far beyond the 2e-4 N·m noise: 25 σ and more; the
    motor 12 × the servo's reach in a sample): flagged, the clean run's one event, and the
    settled estimate within its σ of the clean one (σ: the spread of the settled
    estimates over noise seeds 1–4, at least the event's own 1σ). Before, the paper
    method's −0.02 N·m late in the hold moved its estimate, and a wild first estimating
    sample (the check's unjudged reference) split the event or moved it, in both
    methods."""
    cfg = _with_method(method)
    run = pl.run_batch if path == "batch" else pl.run_streaming
    r = _noisy_grasp()
    clean = run(cfg, r)
    e0 = clean.events[0]
    settled = np.array(
        [
            (e.contact_point_m, e.force_n)
            for e in (run(cfg, _noisy_grasp(s)).events[0] for s in range(1, 5))
        ]
    )
    sx = max(e0.contact_point_std_m or 0.0, float(np.std(settled[:, 0], ddof=1)))
    sf = max(e0.force_std_n or 0.0, float(np.std(settled[:, 1], ddof=1)))
    i = _wild_index(clean, where)
    wild = r
    for column in columns:
        wild = _with(wild, column, i, float(getattr(wild, column)[i]) + offset)
    res = run(cfg, wild)
    assert res.reason[i] == Reason.NON_FINITE_INPUT
    assert len(res.events) == 1 and abs(res.events[0].impact_index - e0.impact_index) <= 3
    e = res.events[0]
    assert e.valid and e.reason == e0.reason
    assert abs(e.contact_point_m - e0.contact_point_m) <= sx
    assert abs(e.force_n - e0.force_n) <= sf


def test_paper_live_drops_the_0_02_low_gauge_1_sample_as_a_file_does(tmp_path):
    """The board's lines of the grasp with gauge 1 0.02 N·m low for one sample late in the
    hold, fed to a paper-method live session: the sample dropped as wild, and the events
    those of the file of what the board sent."""
    r = _grasp()
    i = pl.run_streaming(PAPER, r).events[0].estimate_index - 8
    bad = _with(r, "gamma1", i, float(r.gamma1[i]) - 0.02)
    session = LiveSession(PAPER)
    for k, f in enumerate(board_fields(PAPER, bad)):
        session.feed(proto.encode_sample(k, round(k * T * 1e6), *f))
    events = session.finish()
    t, g1, g2, tm, tl = board_samples(PAPER, bad)
    sent = Recording.from_arrays(
        np.array(t), np.array(g1), np.array(g2), np.array(tm), np.array(tl)
    )
    path = tmp_path / "sent.csv"
    write_recording(sent, path, PAPER)
    run = estimate_file(path, PAPER)
    assert [e.to_json() for e in events] == [e.to_json() for e in run.events]
    assert len(events) == 1 and events[0].valid
    assert session.pipeline.contact_wild_samples == 1


def _fe_grasp(seed: int) -> Recording:
    """The FE simulator's grasp at 240 mm (push 3°) with 2e-4 N·m of white gauge noise."""
    from beaksense.sim.scenarios import simulate_grasp

    r = simulate_grasp(CFG, 0.24, math.radians(3.0)).recording
    rng = np.random.default_rng(seed)
    return dataclasses.replace(
        r,
        gamma1=r.gamma1 + rng.normal(0.0, 2e-4, r.t.size),
        gamma2=r.gamma2 + rng.normal(0.0, 2e-4, r.t.size),
    )


def _fe_clean_run_and_sigma(cfg, run):
    """The FE grasp (seed 0), its clean run, and the settled estimate's σ of x_c and F: the
    event's own 1σ or the spread of the settled estimates over noise seeds 1–4, the
    larger."""
    r = _fe_grasp(0)
    clean = run(cfg, r)
    e0 = clean.events[0]
    settled = np.array(
        [
            (e.contact_point_m, e.force_n)
            for e in (run(cfg, _fe_grasp(s)).events[0] for s in (1, 2, 3, 4))
        ]
    )
    sx = max(e0.contact_point_std_m or 0.0, float(np.std(settled[:, 0], ddof=1)))
    sf = max(e0.force_std_n or 0.0, float(np.std(settled[:, 1], ddof=1)))
    return r, clean, sx, sf


ONSET_CASES = [
    # (method, column(s), offset [N·m], where: samples after the clean impact, or "first")
    # a contact's first samples: 5–10 × |M| of the rising load, under 11σ of C's first
    # guess; they split the beaksense event before
    ("beaksense", ("gamma1",), 0.0416, "first"),
    ("beaksense", ("gamma1",), 0.0842, "first"),
    ("beaksense", ("gamma2",), -0.0416, "first"),
    ("beaksense", ("gamma1", "gamma2"), 0.0416, 3),
    ("beaksense", ("gamma2",), 0.0416, 3),
    ("beaksense", ("gamma1",), 0.0416, 8),
    # the paper method's first estimate: split its event before
    ("paper", ("gamma1",), -0.171, "first"),
    ("paper", ("gamma1",), -0.0842, "first"),
    ("paper", ("gamma2",), 0.0842, "first"),
]


@pytest.mark.parametrize("path", ["batch", "streaming"])
@pytest.mark.parametrize("method, columns, offset, where", ONSET_CASES)
def test_a_wild_sample_in_a_contacts_first_samples_is_dropped(method, path, columns, offset, where):
    """One sample of the FE grasp's onset off by far more than the closing can change M in
    a sample (3√2 EI |Δθ| / x_low ≈ 0.016 N·m at 1 rad/s, plus twice the step's ring,
    2‖M_ref‖ ≈ 0.017 N·m): flagged, the clean run's one event (its impact within 3
    samples), and its settled estimate within its σ (the event's 1σ or the spread over
    noise seeds 1–4)."""
    cfg = _with_method(method)
    run = pl.run_batch if path == "batch" else pl.run_streaming
    r, clean, sx, sf = _fe_clean_run_and_sigma(cfg, run)
    e0 = clean.events[0]
    if where == "first":
        i = int(np.flatnonzero(clean.phase == pl.Phase.ESTIMATING)[0])
    else:
        i = e0.impact_index + where
    wild = r
    for column in columns:
        wild = _with(wild, column, i, float(getattr(wild, column)[i]) + offset)
    res = run(cfg, wild)
    assert res.reason[i] == Reason.NON_FINITE_INPUT
    assert len(res.events) == 1 and abs(res.events[0].impact_index - e0.impact_index) <= 3
    e = res.events[0]
    assert e.valid and e.reason == e0.reason
    assert abs(e.contact_point_m - e0.contact_point_m) <= sx
    assert abs(e.force_n - e0.force_n) <= sf


@pytest.mark.parametrize("path", ["batch", "streaming"])
@pytest.mark.parametrize("offset", [0.005, -0.005])
def test_a_wild_sample_under_the_jump_level_in_free_motion_does_not_date_the_impact(path, offset):
    """Both gauges 0.005 N·m off for one sample 40 samples before the FE grasp's impact
    (under the free-motion jump level h + κ, so not held): the CUSUM's rise from it is
    taken back when the next sample shows no load, and the impact is the clean run's
    (within 3 samples; before, +0.005 N·m dated it 30 samples early)."""
    cfg = _with_method("beaksense")
    run = pl.run_batch if path == "batch" else pl.run_streaming
    r = _fe_grasp(0)
    clean = run(cfg, r)
    e0 = clean.events[0]
    i = e0.impact_index - 40
    wild = _with(r, "gamma1", i, float(r.gamma1[i]) + offset)
    wild = _with(wild, "gamma2", i, float(r.gamma2[i]) + offset)
    res = run(cfg, wild)
    assert len(res.events) == 1 and abs(res.events[0].impact_index - e0.impact_index) <= 3
    assert res.events[0].valid and res.events[0].reason == e0.reason


@pytest.mark.parametrize("path", ["batch", "streaming"])
@pytest.mark.parametrize("method", ["beaksense", "paper"])
@pytest.mark.parametrize("column", ["gamma1", "gamma2"])
@pytest.mark.parametrize("offset", [0.005, -0.005])
def test_a_25_sigma_sample_late_in_a_quiet_hold_is_held_and_dropped(method, path, column, offset):
    """One gauge 0.005 N·m (25 σ_M) off 8 samples before the FE grasp's settled estimate:
    the held contact's jump level is 11σ of its one-sample changes with the noise as a
    floor under them (2σ_M² + σ_b² ≈ (0.3 mN·m)², about 3.3 mN·m in a quiet hold), so it is
    held and dropped, and the settled estimate is within its σ of the clean one. Before,
    the noise floor was added to the learned changes, which already hold the noise: the
    level stood at 0.0048 N·m and gauge 2 −0.005 N·m moved the point 2.5 mm (beaksense)
    and 8.4 mm (paper) against a σ of 1.3–1.4 mm."""
    cfg = _with_method(method)
    run = pl.run_batch if path == "batch" else pl.run_streaming
    r, clean, sx, sf = _fe_clean_run_and_sigma(cfg, run)
    e0 = clean.events[0]
    i = e0.estimate_index - 8
    res = run(cfg, _with(r, column, i, float(getattr(r, column)[i]) + offset))
    assert res.reason[i] == Reason.NON_FINITE_INPUT
    assert len(res.events) == 1 and res.events[0].impact_index == e0.impact_index
    e = res.events[0]
    assert e.valid and e.reason == e0.reason
    assert abs(e.contact_point_m - e0.contact_point_m) <= sx
    assert abs(e.force_n - e0.force_n) <= sf


def test_the_cusum_takes_back_a_single_sample_that_the_next_contradicts():
    """ImpactDetector alone: z ≈ 8 for one sample then free noise (z ≈ 0) leaves the CUSUM
    as if the sample never came (S back to 0, no onset), while z ≈ 8 followed by a load
    that stays (z ≈ 4 > JUMP_CONFIRM_SIGMAS) keeps it and alarms."""
    from beaksense.estimation.detection import DetectorSettings, ImpactDetector

    s = DetectorSettings(method="innovations")
    # a load at the tip: ν ∝ (L, L − x2); its z per unit of that direction
    d = ImpactDetector(s)
    v = (s.length_m, s.length_m - s.x2_m)
    unit = d.cone_statistic(*v)
    wild = d.settings.alarm_sigmas * 0.8 / unit
    d.step(wild * v[0], wild * v[1])
    assert d.statistic > 0.5 * s.alarm_sigmas
    d.step(0.0, 0.0)
    assert d.statistic == 0.0 and d.change_samples == 0
    d2 = ImpactDetector(s)
    d2.step(wild * v[0], wild * v[1])
    load = 4.0 / unit
    fired = any(d2.step(load * v[0], load * v[1]) for _ in range(3))
    assert fired and d2.change_samples >= 2
