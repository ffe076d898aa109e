"""The batch pipeline's compiled loops (numba) against its NumPy path and the streaming one.

The compiled loops (``BatchPipeline(kernel="compiled")``) redo per sample what the NumPy
path does with ``lfilter``, a residue search per free segment and vectorised checks, so
both must give the same phases and reasons exactly and the same values to round-off; and
both must equal the streaming pipeline (the scalar kernels, written independently).
The compiled walk steps the free-motion model from each segment's start while the NumPy
path corrects one block pass per segment, so residues differ by round-off (up to 4e-14 N·m
measured; allowed 1e-12 N·m); the filters and estimates are the same arithmetic and agree
to 1e-12.

Skipped where numba is not installed, except the selection tests, which run without it.
"""

from __future__ import annotations

import importlib.util
import math
import subprocess
import sys

import numpy as np
import pytest

from beaksense.errors import MissingExtraError, UsageError
from beaksense.estimation import batch
from beaksense.estimation import pipeline as pl
from beaksense.recording import Recording
from beaksense.synthetic import minimum_jerk, synthetic_recording

HAS_NUMBA = importlib.util.find_spec("numba") is not None
needs_numba = pytest.mark.skipif(not HAS_NUMBA, reason="numba is not installed")

#: Round-off allowed between residues computed in different orders [N·m] (measured up to
#: 4e-14; the impact threshold is ~1e-4 N·m, a wrong coefficient gives ≥ 1e-6).
RESIDUE_ROUND_OFF_NM = 1e-12

FIELDS = (
    "residue_nm",
    "gamma1_filtered_nm",
    "gamma2_filtered_nm",
    "theta_u_filtered_rad",
    "contact_point_m",
    "force_n",
)


def assert_same(a: pl.PipelineResult, b: pl.PipelineResult, rtol: float) -> None:
    """Phases and reasons identical, NaN where the other has NaN, values to ``rtol`` of
    each column's scale, events with the same fields and reason counts."""
    np.testing.assert_array_equal(a.phase, b.phase)
    np.testing.assert_array_equal(a.reason, b.reason)
    for name in FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        np.testing.assert_array_equal(np.isnan(x), np.isnan(y), err_msg=name)
        scale = np.nanmax(np.abs(x), initial=0.0) or 1.0
        atol = max(rtol * scale, RESIDUE_ROUND_OFF_NM if name == "residue_nm" else 0.0)
        np.testing.assert_allclose(x, y, rtol=rtol, atol=atol, err_msg=name)
    assert len(a.events) == len(b.events)
    for ea, eb in zip(a.events, b.events, strict=True):
        assert ea.reason_counts == eb.reason_counts
        da, db = ea.to_json(), eb.to_json()
        for key, value in da.items():
            if isinstance(value, float):
                assert value == pytest.approx(db[key], rel=rtol), key
            else:
                assert value == db[key], key


def grasps(cfg, n_grasps=3, theta_l_rad=0.0, noise=2e-4, seed=0) -> Recording:
    """Repeated grasps (close, push 3°, hold, open, rest) at the prototype's 5 ms."""
    dt = cfg.estimator.sample_period_s
    period = 4.0
    t = np.arange(round(n_grasps * period / dt)) * dt
    phase = np.mod(t, period)
    push, open_angle = math.radians(3), math.radians(15)
    travel = open_angle + push
    theta = open_angle - travel * minimum_jerk((phase - 0.3) / 0.5)
    theta = theta + travel * minimum_jerk((phase - 2.5) / 0.5)
    return synthetic_recording(cfg, t, theta, theta_l_rad, 0.22, noise_nm=noise, seed=seed)


def damaged(rec: Recording, seed: int) -> Recording:
    """Non-finite and out-of-range readings in every column, some inside contacts, and
    repeated, missing and backward times."""
    rng = np.random.default_rng(seed)
    cols = {k: getattr(rec, k).copy() for k in ("gamma1", "gamma2", "theta_m", "theta_l")}
    n = len(rec)
    for name, bad in zip(cols, (math.nan, math.inf, 4.0, -math.inf), strict=True):
        cols[name][rng.integers(0, n, 25)] = bad
    cols["gamma1"][:7] = math.nan  # nothing valid at the start
    t = rec.t.copy()
    t[rng.integers(1, n, 10)] = math.nan
    t[500] = t[499]
    t[900] = t[400]
    return Recording.from_arrays(t, **cols)


def with_imu_noise(rec: Recording, sigma_rad: float, seed: int) -> Recording:
    rng = np.random.default_rng(seed)
    theta_l = rec.theta_l + rng.normal(0.0, sigma_rad, len(rec))
    return Recording.from_arrays(rec.t, rec.gamma1, rec.gamma2, rec.theta_m, theta_l)


@needs_numba
def test_codes_are_the_pipelines():
    from beaksense.estimation import compiled_batch as cb

    assert tuple(pl.Phase)[1:] == (cb.FREE, cb.SETTLING, cb.ESTIMATING, cb.RELEASED)


@needs_numba
@pytest.mark.parametrize(
    "case", ["clean", "damaged", "imu_noise", "attitude_filter_off", "k0", "tilted_damaged"]
)
def test_compiled_equals_numpy_and_streaming(cfg, case):
    rec = grasps(cfg, theta_l_rad=0.5 if "tilted" in case else 0.0)
    gravity = case != "k0"
    if "damaged" in case:
        rec = damaged(rec, seed=len(case))
    if case in ("imu_noise", "attitude_filter_off"):
        rec = with_imu_noise(rec, 1e-3, seed=2)
    if case == "attitude_filter_off":
        cfg = cfg.with_values(estimator__attitude_filter_rad_s=0.0)
    compiled = pl.run_batch(cfg, rec, gravity, kernel="compiled")
    vectorised = pl.run_batch(cfg, rec, gravity, kernel="numpy")
    streaming = pl.run_streaming(cfg, rec, gravity)
    assert len(compiled.events) >= 2  # the recording exercises release and re-arm
    assert_same(compiled, vectorised, rtol=1e-12)
    assert_same(compiled, streaming, rtol=1e-9)


@needs_numba
def test_compiled_in_any_blocks_equals_one_block(cfg):
    rec = damaged(grasps(cfg, n_grasps=2), seed=3)
    whole = pl.run_batch(cfg, rec, kernel="compiled")
    # cut at every phase change (and one sample either side), and at random
    changes = np.flatnonzero(np.diff(whole.phase)) + 1
    rng = np.random.default_rng(5)
    cuts = np.unique(
        np.concatenate([changes - 1, changes, changes + 1, rng.integers(1, len(rec), 20)])
    )
    cuts = cuts[(cuts > 0) & (cuts < len(rec))]
    p = pl.BatchPipeline(cfg, kernel="compiled")
    parts = []
    for a, b in zip(np.r_[0, cuts], np.r_[cuts, len(rec)], strict=True):
        parts.append(
            p.process(
                rec.t[a:b], rec.gamma1[a:b], rec.gamma2[a:b], rec.theta_m[a:b], rec.theta_l[a:b]
            )
        )
    events = p.finish()
    for name in ("phase", "reason", *FIELDS):
        np.testing.assert_array_equal(
            np.concatenate([getattr(r, name) for r in parts]), getattr(whole, name), err_msg=name
        )
    assert [e.to_json() for e in events] == [e.to_json() for e in whole.events]


@needs_numba
@pytest.mark.parametrize("threshold_nm", [0.0, math.inf])
def test_compiled_equals_streaming_at_extreme_thresholds(cfg, threshold_nm):
    rec = grasps(cfg, n_grasps=2)
    compiled = pl.run_batch(cfg, rec, threshold_nm=threshold_nm, kernel="compiled")
    assert_same(compiled, pl.run_streaming(cfg, rec, threshold_nm=threshold_nm), rtol=1e-9)
    if threshold_nm == math.inf:  # never an impact: a residue at every sample
        assert compiled.events == [] and np.isfinite(compiled.residue_nm).all()


def test_kernel_names_are_checked(cfg, monkeypatch):
    with pytest.raises(UsageError, match="kernel = 'fast'"):
        pl.BatchPipeline(cfg, kernel="fast")
    # patched where the kernel choice looks them up (the batch driver's module)
    monkeypatch.setattr(batch, "_numba_installed", lambda: False)
    with pytest.raises(MissingExtraError, match="numba is not installed"):
        pl.BatchPipeline(cfg, kernel="compiled")
    # "auto" without numba: the NumPy path, whatever the block size
    monkeypatch.setattr(batch, "COMPILED_BREAK_EVEN_SAMPLES", 0)
    rec = grasps(cfg, n_grasps=1)
    p = pl.BatchPipeline(cfg)
    p.process(rec.t, rec.gamma1, rec.gamma2, rec.theta_m, rec.theta_l)
    assert p._compiled is None


def test_auto_loads_numba_only_for_large_blocks():
    """In a fresh process, small blocks never import numba; a block of the break-even
    size selects the compiled loops exactly when numba is installed."""
    script = (
        "import sys, numpy as np\n"
        "from beaksense.config import SensorConfig\n"
        "from beaksense.estimation import pipeline as pl\n"
        "from beaksense.recording import Recording\n"
        "cfg = SensorConfig().with_values(estimator__method='paper')\n"
        "n = 2000\n"
        "t = np.arange(n) * 0.005\n"
        "pl.run_batch(cfg, Recording.from_arrays(t, np.zeros(n), np.zeros(n), np.zeros(n)))\n"
        "print('numba' in sys.modules, pl.uses_compiled_kernels(pl.COMPILED_BREAK_EVEN_SAMPLES),"
        " pl.uses_compiled_kernels(pl.COMPILED_BREAK_EVEN_SAMPLES - 1))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, check=True
    ).stdout.split()
    assert out == ["False", str(HAS_NUMBA), "False"]
    assert pl.uses_compiled_kernels(10**9, "numpy") is False
    assert pl.uses_compiled_kernels(1, "compiled") is True


@needs_numba
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_compiled_walk_equals_the_reference_functions(cfg, seed):
    """The compiled walk is a twin of three reference functions, compared with them
    directly over random attitudes and gauges: the free-motion model
    (:meth:`FreeMotionPredictor.step`, from static equilibrium at the re-arm), the
    paper's impact rule (:func:`~beaksense.estimation.detection.beyond_threshold`) and the
    re-arm count. Tolerance of the residues: the two evaluate the same transposed direct
    form II in the same order, and differ only by g cos θ (np.cos against math.cos,
    ≤ ``ELEMENTARY_FUNCTION_ULP`` + 1 ulp of g), carried through the gravity filter with
    gain Σ|b_g|·‖h‖₁, plus the round-off of both recursions (tests/roundoff.py) and of the
    final subtraction from Γ1."""
    from beaksense.estimation import compiled_batch as cb
    from beaksense.estimation.detection import beyond_threshold
    from beaksense.model.free_motion import FreeMotionPredictor, free_motion_model
    from tests.roundoff import (
        ELEMENTARY_FUNCTION_ULP,
        UNIT_ROUNDOFF,
        gamma,
        impulse_response_l1,
        recursive_filter_bound,
    )

    rng = np.random.default_rng(seed)
    T = cfg.estimator.sample_period_s
    n, rearm = 1500, 37
    theta = np.cumsum(rng.normal(scale=0.01, size=n)) + 0.3
    g1 = rng.normal(scale=1e-3, size=n)
    ok = rng.random(n) > 0.05
    ref_p = FreeMotionPredictor(free_motion_model(cfg), T)
    # the reference: released until sample `rearm`, then free from equilibrium there
    ref_p.reset(float(theta[rearm]))
    predicted = np.array([ref_p.step(float(x)) for x in theta[rearm:].tolist()])
    ref_r = g1[rearm:] - predicted
    # the impact threshold: beyond every residue of the first 1000 free samples, and one
    # later valid sample made an impact, one invalid one before it not
    gam = 1.5 * float(np.max(np.abs(ref_r[:1000])))
    hit = rearm + 1000 + int(rng.integers(0, 300))
    g1[hit - 5] += 10 * gam
    ok[hit - 5] = False
    g1[hit] += 10 * gam
    ok[hit] = True
    ref_r = g1[rearm:] - predicted
    ref_stop = rearm + next(
        i for i, r in enumerate(ref_r.tolist()) if ok[rearm + i] and beyond_threshold(r, gam)
    )
    assert ref_stop == hit

    p = FreeMotionPredictor(free_motion_model(cfg), T)
    coef = np.array([*p.b_theta, *p.b_gravity, *p.a_den[1:], gam, p.gravity_m_s2, p.gravity_arm_kg])
    phase = np.zeros(n, dtype=np.int8)
    residue = np.full(n, -1.0)
    istate = np.array([cb.RELEASED, rearm, n], dtype=np.int64)
    fstate = np.zeros(7)
    cb.walk_block(phase, residue, theta, np.cos(theta), g1, ok, istate, fstate, coef)
    assert int(istate[2]) == ref_stop  # stopped at the impact, not at the invalid spike
    assert int(istate[0]) == cb.FREE
    assert (phase[:rearm] == cb.RELEASED).all() and (phase[rearm:ref_stop] == cb.FREE).all()
    assert np.isnan(residue[:rearm]).all()

    g = p.gravity_m_s2
    out = float(np.max(np.abs(predicted - ref_p.static_nm)))
    u_theta = float(np.max(np.abs(theta - theta[rearm])))
    u_gravity = float(np.max(np.abs(g * np.cos(theta) - g * math.cos(theta[rearm]))))
    cos_error = 2 * (ELEMENTARY_FUNCTION_ULP + 1) * UNIT_ROUNDOFF * g
    bound = (
        recursive_filter_bound(p.b_theta, p.a_den, u_theta, out)
        + recursive_filter_bound(p.b_gravity, p.a_den, u_gravity, out)
        + np.abs(p.b_gravity).sum() * impulse_response_l1(p.a_den) * cos_error
        + gamma(3) * float(np.max(np.abs(predicted)) + np.max(np.abs(g1)))
    )
    got = residue[rearm:ref_stop]
    np.testing.assert_allclose(got, ref_r[: ref_stop - rearm], rtol=0, atol=bound)
    assert bound < 1e-3 * gam  # far below the threshold: the rule decides alike
    # the model's state goes out as the reference's before the impact sample
    ref_p.reset(float(theta[rearm]))
    for x in theta[rearm:ref_stop].tolist():
        ref_p.step(x)
    np.testing.assert_allclose(
        fstate[3:], [ref_p.z0, ref_p.z1, ref_p.z2, ref_p.z3], rtol=0, atol=bound
    )
    assert fstate[0] == theta[rearm]
