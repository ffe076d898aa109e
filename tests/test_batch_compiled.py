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
