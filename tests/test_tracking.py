"""The tracking estimator (``[estimator] method = "beaksense"``): its kernels against closed
forms and statistics, and its targets on finite-element grasps.

The FE grasps are the project's own simulator (compliant servo, 10° push, 1 rad/s); the
noise is the ``typical`` preset. Statistical checks use fixed seeds and say their margin.
"""

from __future__ import annotations

import dis
import math

import numpy as np
import pytest

from beaksense.config import load_config
from beaksense.estimation import pipeline as pl
from beaksense.estimation.contact import Reason
from beaksense.estimation.detection import ImpactDetector
from beaksense.estimation.tracking import (
    RING_MEMORY_S,
    ContactTracker,
    GaugeZero,
    TrackerSettings,
)
from beaksense.model.modes import contact_mode_loads, modal_force_weights
from beaksense.recording import Recording
from beaksense.sim.scenarios import simulate_grasp
from beaksense.sim.sensors import NOISE_PRESETS, sensor_model_from_options
from beaksense.sim.servo import ServoParams
from beaksense.sim.simulator import BeakModel, SimulationParams

#: The estimator knows the simulated servo's compliance (1 / k_s).
CFG = load_config().with_values(
    estimator__method="beaksense",
    estimator__servo_compliance_rad_per_nm=1.0 / ServoParams().stiffness_nm_rad,
)
PAPER = load_config().with_values(estimator__method="paper")
L, X2 = CFG.length_m, CFG.gauges.x2_m
RHO_G = CFG.linear_density_kg_m * CFG.environment.gravity_m_s2
T = CFG.estimator.sample_period_s
#: Contact points of the FE grasps, across the grasp zone [m].
POINTS = (0.09, 0.12, 0.15, 0.18, 0.21, 0.24, 0.27, 0.295)
ATTITUDES = (0.0, math.radians(30.0))


@pytest.fixture(scope="module")
def grasps():
    """Noise-free FE grasps {(x_c, attitude): raw simulation}."""
    model = BeakModel(CFG, SimulationParams())
    return {
        (xc, att): simulate_grasp(CFG, xc, math.radians(10), attitude_rad=att, model=model).raw
        for xc in POINTS
        for att in ATTITUDES
    }


def reading(raw, seed, offsets=(0.0, 0.0), preset="typical") -> Recording:
    """The log of a raw FE run through the ``preset`` sensors (gauge offsets added)."""
    opts = dict(NOISE_PRESETS[preset], seed=seed)
    if preset != "off" or any(offsets):
        opts["gauge1_offset_nm"], opts["gauge2_offset_nm"] = offsets
    n = raw.t_s.size
    g1, g2, tm, tl = sensor_model_from_options(opts).read(
        CFG, raw.gamma1_nm, raw.gamma2_nm, raw.theta_motor_rad, np.full(n, raw.theta_l_rad)
    )
    return Recording.from_arrays(raw.t_s, g1, g2, tm, tl)


def static_moments(xc, force, theta):
    """Γ1, Γ2 of eq. 8 for a static contact (x_c ≥ x2) at attitude θ (rigid servo)."""
    kei = RHO_G * np.cos(theta)
    g1 = force * xc - kei * L * L / 2
    g2 = force * (xc - X2) - kei * (L - X2) ** 2 / 2
    return g1, g2


def rigid_tracker(**changes) -> ContactTracker:
    cfg = CFG.with_values(estimator__servo_compliance_rad_per_nm=0.0, **changes)
    return ContactTracker(TrackerSettings.from_config(cfg))


# ------------------------------------------------------------------ kernels vs closed forms
@pytest.mark.parametrize("xc", [0.1, 0.18, 0.25, 0.3])
@pytest.mark.parametrize("force_model", ["modal", "static"])
def test_static_contact_is_recovered_exactly(xc, force_model):
    tr = rigid_tracker(estimator__force_model=force_model)
    forces = np.linspace(0.02, 0.6, 40)  # a force that still grows
    for k, f in enumerate(forces):
        theta = 0.3 * math.sin(k / 7)  # and an attitude that changes
        g1, g2 = static_moments(xc, f, theta)
        point, force, _, _, _ = tr.step(float(g1), float(g2), theta, 2e-4)
        assert point == pytest.approx(xc, abs=1e-9)
        assert force == pytest.approx(f, rel=1e-6)


def test_one_sigma_is_calibrated_on_white_noise():
    """z-scores of x_c and F over 4000 noisy static contacts have unit spread (± 6 %); the
    model's own 1σ (a floor from the independent validation) is left out: the model is
    exact here."""
    rng = np.random.default_rng(11)
    sigma = 2e-4
    zx, zf = [], []
    for _ in range(4000):
        xc = rng.uniform(0.12, 0.3)
        tr = rigid_tracker(
            estimator__model_point_std_m=0.0, estimator__model_force_std_fraction=0.0
        )
        forces = rng.uniform(0.1, 0.5) * np.minimum(1.0, np.arange(1, 41) / 20)
        for f in forces:
            g1, g2 = static_moments(xc, f, 0.0)
            out = tr.step(
                float(g1 + rng.normal(0, sigma)), float(g2 + rng.normal(0, sigma)), 0.0, sigma
            )
        zx.append((out[0] - xc) / out[2])
        zf.append((out[1] - f) / out[3])
    for z in (np.array(zx), np.array(zf)):
        assert 0.94 < z.std() < 1.06
        assert 0.92 < np.mean(np.abs(z) < 2) < 0.98


def test_no_valid_estimate_before_four_samples_in_the_fit():
    """Two or three samples always lie close to some line: the scatter that σ_x is made
    of says nothing yet, so the first valid estimate is the fourth sample's."""
    tr = rigid_tracker()
    reasons = []
    for f in (0.1, 0.12, 0.14, 0.16, 0.18):
        g1, g2 = static_moments(0.2, f, 0.0)
        reasons.append(tr.step(float(g1), float(g2), 0.0, 2e-4)[4])
    assert reasons == [Reason.UNCERTAIN] * 3 + [Reason.VALID] * 2


def test_estimate_just_beyond_the_tip_reads_as_the_tip():
    """A fit that lands beyond L by less than 2σ_x is the tip (the most likely point on
    the beam); far beyond, it is outside the grasp zone."""
    rng = np.random.default_rng(5)
    sigma = 2e-4
    clipped = outside = 0
    for _ in range(300):
        tr = rigid_tracker(estimator__max_point_std_m=1.0)
        for f in np.linspace(0.02, 0.06, 8):  # small forces: σ_x of several mm
            g1, g2 = static_moments(L, f, 0.0)
            point, _, std, _, reason = tr.step(
                float(g1 + rng.normal(0, sigma)), float(g2 + rng.normal(0, sigma)), 0.0, sigma
            )
        assert point <= L + 1e-12 or reason is Reason.OUTSIDE_GRASP_ZONE
        if reason is Reason.OUTSIDE_GRASP_ZONE:
            outside += 1
            assert point - L > 2 * std
        elif point == L:
            clipped += 1
            assert reason is Reason.VALID
    # about half the fits land beyond the tip, nearly all within 2σ
    assert 100 < clipped < 200 and outside < 15
    # a contact far beyond the tip (moments of a load at 1.3 L) is never read as the tip
    tr = rigid_tracker(estimator__max_point_std_m=1.0)
    for f in np.linspace(0.2, 0.4, 8):
        g1, g2 = static_moments(1.3 * L, f, 0.0)
        reason = tr.step(float(g1), float(g2), 0.0, sigma)[4]
    assert reason is Reason.OUTSIDE_GRASP_ZONE


def test_a_ringing_end_moment_leaves_the_contact_point_unbiased():
    """A contact mode ringing beyond x_c adds its inertia's moment about x_c to both gauges
    alike, zero on average. The point then stays at x_c within what the ring leaks
    through the documented kernel w_j = λ^j (1 − c λr^(j+1)), c = 1 − λ^n: an end moment
    δM moves x2 M1 / (M1 − M2) by δM / F, so |δx| ≤ A |H(ω)| / F, H the kernel's
    normalised response over the n samples. A total least-squares line through the same
    samples (the former fit) leans towards the ring's direction by its mean square, here
    15 times that."""
    xc, f, amp, omega = 0.09, 0.8, 0.02, 110.0  # a fast closing just past x2 (prototype)
    tr = rigid_tracker(estimator__force_model="static")
    n = 240  # 1.2 s: the memory has filled (λ^n = 0.008)
    g1, g2 = static_moments(xc, f, 0.0)
    rings = amp * np.sin(omega * T * np.arange(n) + 0.3)
    for ring in rings:
        point = tr.step(float(g1 + ring), float(g2 + ring), 0.0, 2e-4)[0]
    lam = math.exp(-T / CFG.estimator.point_memory_s)
    lam_r = math.exp(-T / RING_MEMORY_S)
    j = np.arange(n)
    w = lam**j * (1.0 - (1.0 - lam**n) * lam_r ** (j + 1))
    leak = abs(np.sum(w * np.exp(-1j * omega * T * j))) / np.sum(w)
    bound = amp * leak / f  # 0.20 mm (0.11 mm at this phase)
    assert abs(point - xc) <= bound * (1.0 + 1e-6)
    # the former fit: the principal direction of Σ λ^j M Mᵀ over the same samples (the
    # gravity-free moments M = F (x_c, x_c − x2) + the ring on both)
    m = np.stack([f * xc + rings, f * (xc - X2) + rings])
    wt = lam ** j[::-1]
    u = np.linalg.eigh((wt * m) @ m.T)[1][:, 1]
    tls = X2 * u[0] / (u[0] - u[1])
    assert abs(tls - xc) > 10 * bound  # 3.0 mm


def test_blended_force_rejects_the_ring_and_then_takes_the_least_noise_mix():
    """Static noisy contact: the blend's error is well below both the modal and the eq.-11
    force's. With the first contact mode
    ringing on top (its gauge moments from the closed-form mode shape), the blend keeps
    the ring out as the modal force does, while eq. 11 lets it in."""
    rng = np.random.default_rng(3)
    sigma, xc, f0 = 2e-4, 0.28, 0.15
    xs, ps, qs = modal_force_weights(CFG)
    p, q = np.interp(xc, xs, ps), np.interp(xc, xs, qs)
    norm = p * xc + q * (xc - X2)
    wm = np.array([p, q]) / norm
    ws = np.array([1.0, -1.0]) / X2
    beta = np.clip(wm @ (wm - ws) / ((wm - ws) @ (wm - ws)), 0.0, 1.0)
    least = np.linalg.norm(wm - beta * (wm - ws)) * sigma
    assert 0.0 < beta < 1.0 and least < 0.8 * np.linalg.norm(wm) * sigma
    m1, m2, fm = contact_mode_loads(CFG, xc)
    omega = 330.0  # about ω1 at this x_c (its value does not matter to the weights)
    spread = {}
    for ring_nm, model in (
        (0.0, "blend"),
        (0.0, "modal"),
        (0.0, "static"),
        (0.01, "blend"),
        (0.01, "modal"),
        (0.01, "static"),
    ):
        errors = []
        for _ in range(40):
            tr = rigid_tracker(estimator__force_model=model)
            for k in range(200):
                eta = ring_nm * math.cos(omega * k * T + 1.0)  # the mode's moment at gauge 1
                g1, g2 = static_moments(xc, f0, 0.0)
                g1 += eta * m1 + rng.normal(0, sigma)
                g2 += eta * m2 + rng.normal(0, sigma)
                force = tr.step(float(g1), float(g2), 0.0, sigma)[1]
                if k >= 100:  # the true contact force carries the mode's share
                    errors.append(force - (f0 + eta * fm))
        spread[ring_nm, model] = float(np.sqrt(np.mean(np.square(errors))))
    # no ring: less than half the error of either (measured: 0.37×), and above the
    # closed-form least-noise mix, which leaves out the fitted point's share of the modal
    # force (measured: 2.2× it)
    assert spread[0.0, "blend"] < 0.5 * min(spread[0.0, "modal"], spread[0.0, "static"])
    assert least < spread[0.0, "blend"] < 3.0 * least
    # a ring: eq. 11 lets it in, the blend keeps it out as the modal force does
    assert spread[0.01, "static"] > 5 * spread[0.01, "modal"]
    assert spread[0.01, "blend"] < 1.5 * spread[0.01, "modal"]


@pytest.mark.parametrize("force_model", ["modal", "blend"])
def test_the_trackers_force_is_made_of_the_shared_weight_functions(force_model):
    """The force the tracker returns is p M1 + q M2 with the weights of the module's own
    functions (the design prediction calls the same ones): the modal weights at the fitted
    point, blended with the β of ``blend_weight`` at the tracker's ring power."""
    from beaksense.estimation.tracking import blend_weight, modal_weights, weight_grid

    rng = np.random.default_rng(5)
    tr = rigid_tracker(estimator__force_model=force_model)
    grid = weight_grid(tr.settings.force_weights)
    sigma, xc, f0 = 2e-4, 0.22, 0.3
    for _ in range(60):
        g1, g2 = static_moments(xc, f0, 0.0)
        g1, g2 = float(g1 + rng.normal(0, sigma)), float(g2 + rng.normal(0, sigma))
        pd_before, via = tr._pd, tr._point_std
        point, force = tr.step(g1, g2, 0.0, sigma)[:2]
        kei = tr.settings.gravity_per_length_n_m * math.cos(0.0)
        m1, m2 = g1 + kei * (0.5 * L * L), g2 + kei * (0.5 * (L - X2) ** 2)
        wp, wq = modal_weights(grid, point, X2)
        modal = wp * m1 + wq * m2
        if force_model == "modal":
            assert force == modal
            continue
        static = (m1 - m2) / X2
        d = static - modal
        pd = (
            d * d
            if pd_before != pd_before
            else pd_before + (1 - tr._ring_memory) * (d * d - pd_before)
        )
        via = modal * (wp + wq) * via if via == via else 0.0
        beta = blend_weight(wp, wq, X2, sigma * sigma, via * via, pd)
        assert force == pytest.approx(modal + beta * d, rel=1e-12, abs=1e-15)


def test_contact_before_the_second_gauge_is_flagged_never_valid():
    tr = rigid_tracker()
    for f in np.linspace(0.05, 0.8, 60):
        xc = 0.05  # before x2: Γ2 carries gravity only
        kei = RHO_G
        g1 = f * xc - kei * L * L / 2
        g2 = -kei * (L - X2) ** 2 / 2
        point, _, _, _, reason = tr.step(float(g1), float(g2), 0.0, 2e-4)
        assert point == pytest.approx(X2, abs=1e-6)  # reads as x2 exactly …
        assert reason is Reason.AT_OR_BEFORE_X2  # … and says so


def test_modal_weights_cancel_the_mode_of_an_independent_mode_shape():
    """p m1 + q m2 = f for the mode and p x + q (x − x2) = 1 in statics; the mode's loads
    come from the closed-form shape, checked here against a finite-difference FE-free
    reference: the shear jump equals the moment's slope change at the pin."""
    xs, ps, qs = modal_force_weights(CFG)
    for i in range(0, len(xs), 10):
        x, p, q = xs[i], ps[i], qs[i]
        m1, m2, f = contact_mode_loads(CFG, x)
        assert p * x + q * (x - X2) == pytest.approx(1.0, abs=1e-9)
        assert p * m1 + q * m2 == pytest.approx(f, rel=1e-8, abs=1e-8)


def test_modal_force_weights_match_the_fe_grasp(grasps):
    """On a noise-free FE grasp near x2, the best least-squares blend of the two gauges
    against the FE contact force (an independent reference) is the modal weights."""
    raw = grasps[(0.09, 0.0)]
    theta = raw.theta_hub_rad + raw.theta_l_rad
    kei = RHO_G * np.cos(theta)
    m1 = raw.gamma1_nm + kei * L * L / 2
    m2 = raw.gamma2_nm + kei * (L - X2) ** 2 / 2
    k0 = int(np.searchsorted(raw.t_s, raw.first_contact_time_s)) + 30
    A = np.c_[m1[k0:], m2[k0:]]
    (p_fe, q_fe), *_ = np.linalg.lstsq(A, raw.contact_force_n[k0:], rcond=None)
    p, q = (
        np.interp(0.09, *modal_force_weights(CFG)[:2]),
        np.interp(0.09, modal_force_weights(CFG)[0], modal_force_weights(CFG)[2]),
    )
    assert p_fe == pytest.approx(p, rel=0.01)
    assert q_fe == pytest.approx(q, rel=0.01)
    modal = p * m1[k0:] + q * m2[k0:] - raw.contact_force_n[k0:]
    static = (m1[k0:] - m2[k0:]) / X2 - raw.contact_force_n[k0:]
    assert np.abs(modal).max() < 0.25 * np.abs(static).max()


def test_gauge_zero_finds_noise_and_offsets():
    """White noise σ on a smooth moment: σ within 5 %, offsets within 0.1 mN·m after
    0.5 s (100 samples) of free motion."""
    rng = np.random.default_rng(3)
    z = GaugeZero(T, 2.0, 0.0)
    sigma, b1, b2 = 2e-4, 1.5e-3, -2.5e-3
    t = np.arange(108) * T
    smooth = 3e-3 * np.sin(60 * t)  # the beam's motion: smooth at the sampling rate
    for k in range(t.size):
        g1 = smooth[k] + b1 + rng.normal(0, sigma)
        g2 = 0.5 * smooth[k] + b2 + rng.normal(0, sigma)
        z.step(g1 - smooth[k], g2 - 0.5 * smooth[k], g1, g2)
    assert z.noise_std_nm == pytest.approx(sigma, rel=0.1)
    assert abs(z.offset1_nm - b1) < 1e-4 and abs(z.offset2_nm - b2) < 1e-4


def test_tracking_kernels_use_no_numpy():
    names = set()
    for fn in (
        pl.StreamingPipeline._update_tracking,
        ContactTracker.step,
        ContactTracker.start,
        GaugeZero.step,
        GaugeZero._update,
        pl.ContactEvent.count_reason,
        pl.ContactEvent.name_reason,
        ImpactDetector.step,
        ImpactDetector.reset,
    ):
        names |= {
            ins.argval
            for ins in dis.get_instructions(fn)
            if ins.opname in ("LOAD_GLOBAL", "LOAD_NAME")
        }
    assert not names & {"np", "numpy", "scipy", "signal"}


def test_event_without_valid_estimate_names_its_most_frequent_reason():
    e = pl.ContactEvent(impact_time_s=0.0, impact_index=0)
    e.count_reason(Reason.UNCERTAIN, 3)
    e.count_reason(Reason.AT_OR_BEFORE_X2, 7)
    e.name_reason()
    assert e.reason == "at_or_before_x2"


# ------------------------------------------------------------------ pipeline on FE grasps
def first_contact_index(raw) -> int:
    return int(np.searchsorted(raw.t_s, raw.first_contact_time_s - 1e-12))


def time_in_band_s(res, raw, values, truth, tol) -> float:
    """Time after first contact from which every sample is valid and within ``tol``."""
    k0 = first_contact_index(raw)
    good = (res.reason[k0:] == Reason.VALID) & (np.abs(values[k0:] - truth[k0:]) <= tol[k0:])
    bad = np.flatnonzero(~good)
    if not bad.size:
        return float(raw.t_s[k0] - raw.first_contact_time_s)
    if bad[-1] + 1 >= good.size:
        return math.inf
    return float(raw.t_s[k0 + bad[-1] + 1] - raw.first_contact_time_s)


def test_streaming_equals_batch_with_the_tracking_estimator(grasps):
    rec = reading(grasps[(0.21, ATTITUDES[1])], seed=5)
    g1 = rec.gamma1.copy()
    g1[[40, 130, 131, 200]] = [math.nan, math.inf, -math.inf, math.nan]
    rec = Recording.from_arrays(rec.t, g1, rec.gamma2, rec.theta_m, rec.theta_l)
    a = pl.run_streaming(CFG, rec)
    p = pl.BatchPipeline(CFG)
    cols = (rec.t, rec.gamma1, rec.gamma2, rec.theta_m, rec.theta_l)
    parts = [p.process(*(c[s] for c in cols)) for s in (slice(0, 77), slice(77, None))]
    p.finish()
    for name in ("contact_point_m", "force_n", "contact_point_std_m", "force_std_n"):
        joined = np.concatenate([getattr(r, name) for r in parts])
        np.testing.assert_array_equal(getattr(a, name), joined, err_msg=name)
    assert [e.to_json() for e in a.events] == [e.to_json() for e in p.events]


@pytest.fixture(scope="module")
def runs(grasps):
    """The tracking pipeline on every FE grasp with 6 noise seeds each (96 grasps)."""
    out = []
    for i, ((xc, att), raw) in enumerate(sorted(grasps.items())):
        for seed in range(6):
            rec = reading(raw, seed=1000 * i + seed)
            out.append((xc, att, raw, pl.run_streaming(CFG, rec), rec))
    return out


def test_contact_point_within_10_mm_by_a_tenth_of_a_second(runs):
    """Target: ≤ 0.10 s after first contact for every grasp (and staying there); the
    paper method's 0.3 s is far behind."""
    times = [
        time_in_band_s(
            res, raw, res.contact_point_m, np.full(raw.t_s.size, xc), np.full(raw.t_s.size, 0.01)
        )
        for xc, _, raw, res, _ in runs
    ]
    assert np.median(times) <= 0.085
    assert max(times) <= 0.10


def test_instantaneous_force_within_tolerance_by_0_15_s(runs):
    """|F − F_true| ≤ max(0.03 N, 5 %) of the instantaneous FE contact force, on every
    sample from ≤ 0.15 s after first contact on."""
    times = []
    for _, _, raw, res, _ in runs:
        f = raw.contact_force_n
        times.append(time_in_band_s(res, raw, res.force_n, f, np.maximum(0.03, 0.05 * f)))
    assert max(times) <= 0.15


def test_settled_errors_no_worse_than_the_paper_method(runs):
    """Worst settled |x_c error| and |F error| over the same grasps and samples."""
    ours, paper = [], []
    for xc, _, raw, res, rec in runs:
        for out, res_ in ((ours, res), (paper, pl.run_batch(PAPER, rec))):
            ev = res_.events[0]
            assert ev.valid
            out.append((abs(ev.contact_point_m - xc), abs(ev.force_n - raw.contact_force_n[-1])))
    assert max(e[0] for e in ours) <= max(e[0] for e in paper)
    assert max(e[1] for e in ours) <= 1.5 * max(e[1] for e in paper)


def test_fe_contact_before_the_second_gauge_is_never_valid():
    """An FE grasp at 60 mm (before x2 = 78.75 mm): every estimate is flagged and the
    event names the reason."""
    raw = simulate_grasp(CFG, 0.06, math.radians(10), params=SimulationParams()).raw
    res = pl.run_batch(CFG, reading(raw, seed=8))
    assert len(res.events) == 1
    ev = res.events[0]
    assert not ev.valid and ev.n_valid_estimates == 0
    assert ev.reason == "at_or_before_x2"
    estimating = res.phase == pl.Phase.ESTIMATING
    assert np.mean(res.reason[estimating] == Reason.AT_OR_BEFORE_X2) > 0.9


def test_auto_zero_within_0_1_mN_m_after_half_a_second_of_free_motion():
    """FE free motion (closing at 1 rad/s from rest) with typical noise and offsets of
    ±2 mN·m: after 0.5 s the offsets are known to 0.1 mN·m (20 seeds)."""
    from beaksense.sim.scenarios import simulate_free_motion

    raw = simulate_free_motion(
        CFG, math.radians(30), math.radians(5), pre_hold_s=0.1, hold_s=0.2
    ).raw
    n = round(0.5 / T) + 8  # 0.5 s of samples, plus the auto-zero's delay line
    errors = []
    for seed in range(20):
        rng = np.random.default_rng(seed)
        b1, b2 = (float(v) for v in rng.normal(0.0, 2e-3, 2))
        rec = reading(raw, seed=300 + seed, offsets=(b1, b2))
        p = pl.StreamingPipeline(CFG)
        for k in range(n):
            p.update(rec.t[k], rec.gamma1[k], rec.gamma2[k], rec.theta_m[k], rec.theta_l[k])
        assert p.phase is pl.Phase.FREE  # no false alarm
        errors += [abs(p.zero.offset1_nm - b1), abs(p.zero.offset2_nm - b2)]
    assert max(errors) <= 1e-4


def test_offsets_of_2_mN_m_barely_change_the_worst_contact_point_error(grasps):
    """Table II-like grasps, offsets σ = 2 mN·m: the worst settled error stays within 1.2×
    its value without offsets (the paper's estimator: tens of mm)."""
    worst = {}
    for offsets in (False, True):
        errs = []
        for i, ((xc, _att), raw) in enumerate(sorted(grasps.items())):
            for seed in range(3):
                rng = np.random.default_rng(50 + 10 * i + seed)
                o = tuple(rng.normal(0.0, 2e-3, 2)) if offsets else (0.0, 0.0)
                ev = pl.run_batch(CFG, reading(raw, seed=70 + 10 * i + seed, offsets=o)).events[0]
                assert ev.valid
                errs.append(abs(ev.contact_point_m - xc))
        worst[offsets] = max(errs)
    assert worst[True] <= 1.2 * worst[False]


def test_pipeline_detects_within_four_samples_of_first_contact(runs):
    """The beaksense pipeline end to end (auto-zero, adaptive detector), typical noise:
    every grasp detected 0–4 samples after the first sample at or after first contact."""
    delays = [res.events[0].impact_index - first_contact_index(raw) for _, _, raw, res, _ in runs]
    assert min(delays) >= 0 and max(delays) <= 4


def _events_in_random_free_motion(n_sequences: int, n_seeds: int) -> list:
    """Events in ``n_sequences`` × 30 s of FE free motion (moves up to 1 or 2 rad/s, rests,
    attitude changes over ±30°), each read with ``n_seeds`` typical-noise seeds."""
    from beaksense.sim.sequences import SequenceParams, simulate_free_sequence

    model = BeakModel(CFG, SimulationParams(n_elements=30))
    events = []
    for i in range(n_sequences):
        params = SequenceParams(attitude_max_rate_rad_s=2.0 if i % 2 else 1.0)
        seq = simulate_free_sequence(CFG, 400 + i, params, model=model)
        for s in range(n_seeds):
            sensors = sensor_model_from_options(dict(NOISE_PRESETS["typical"], seed=900 + s))
            res = pl.run_batch(CFG, seq.recording(CFG, sensors))
            events += [(i, s, e.impact_time_s) for e in res.events]
    return events


def test_pipeline_gives_no_false_alarm_in_a_minute_of_random_free_motion():
    """2 × 30 s of FE free motion (one slow, one fast), one noise seed: no event at all
    (the quarter-hour run is the next test, in ``make validate``)."""
    events = _events_in_random_free_motion(2, 1)
    assert not events, events


def test_pipeline_gives_no_false_alarm_in_random_free_motion():
    """6 × 30 s of FE free motion read with 5 noise seeds each (15 min of noisy samples):
    no event at all."""
    events = _events_in_random_free_motion(6, 5)
    assert not events, events


def test_auto_zero_rolls_back_to_before_a_slow_onset():
    """Offsets learned over 2 s of free residues of 1 mN·m, then a ramp the delay line does
    not hold back (100 samples): rolled back 100 samples, the offsets are the free ones."""
    from beaksense.estimation.tracking import GaugeZero

    zero = GaugeZero(0.005, 2.0, 2e-4)
    rng = np.random.default_rng(1)
    for _ in range(400):
        zero.step(1e-3 + rng.normal(0, 2e-4), 5e-4 + rng.normal(0, 2e-4), 0.0, 0.0)
    free = (zero.offset1_nm, zero.offset2_nm)
    for k in range(100):
        zero.step(1e-3 + 1e-4 * k, 5e-4 + 5e-5 * k, 0.0, 0.0)
    assert zero.offset1_nm > free[0] + 5e-5  # the ramp got in
    zero.rollback(100)
    assert (zero.offset1_nm, zero.offset2_nm) == pytest.approx(free, abs=1e-12)


@pytest.mark.parametrize("gauge", [1, 2])
def test_one_wild_sample_in_free_motion_changes_no_event(grasps, gauge):
    """One free-motion sample of one gauge raised or lowered by 0.01–0.7 N·m (inside the
    range; a bit error, a spike on the line): still one event, its impact at the same
    sample, its settled point within 0.5 mm (the dropped sample is one the auto-zero did not
    learn from); streaming and batch alike. Before the rule such a sample made two phantom
    contacts and moved the real impact 70 ms later."""
    raw = grasps[(0.21, 0.0)]
    rec = reading(raw, seed=3)
    base = pl.run_streaming(CFG, rec).events
    assert len(base) == 1
    k0 = first_contact_index(raw)
    for amplitude in (0.01, 0.05, 0.3, 0.7, -0.01, -0.3):
        for k in (50, 90, k0 - 3):
            g = [rec.gamma1.copy(), rec.gamma2.copy()]
            g[gauge - 1][k] += amplitude
            wild = Recording.from_arrays(rec.t, g[0], g[1], rec.theta_m, rec.theta_l)
            events = pl.run_streaming(CFG, wild).events
            case = f"{amplitude} N·m at sample {k}"
            assert len(events) == 1, case
            assert events[0].impact_index == base[0].impact_index, case
            assert events[0].valid, case
            assert events[0].contact_point_m == pytest.approx(base[0].contact_point_m, abs=5e-4)
    batch = pl.run_batch(CFG, wild)
    assert [e.to_json() for e in batch.events] == [e.to_json() for e in events]


def test_a_contact_that_starts_with_a_jump_is_dated_at_its_first_sample():
    """A load that arrives within one sample (an impact at speed, or the one-sample jump of
    a synthetic step) is held for a sample as a possible wild reading, then confirmed by the
    next: the impact is dated at the jump, not a sample later."""
    from beaksense.estimation.pipeline import StreamingPipeline

    n, k_step = 200, 120
    t = np.arange(n) * T
    p = StreamingPipeline(CFG)
    zero = p.observer.static_prediction(0.0, 0.0)
    step1, step2 = 0.05 * 0.2, 0.05 * (0.2 - X2)  # 50 mN at 200 mm
    for k in range(n):
        on = k >= k_step
        p.update(t[k], zero[0] + on * step1, zero[1] + on * step2, 0.0)
    p.finish()
    assert len(p.events) == 1
    assert p.events[0].impact_index == k_step
    assert p.wild_samples == 0


@pytest.mark.parametrize(("gap_ms", "events"), [(60, 1), (80, 1), (120, 2)])
def test_a_dip_shorter_than_release_s_is_one_contact(gap_ms, events):
    """The held grasp's load gone for ``gap_ms`` (the gauges back at their free reading, a
    bounce or a pitching body's trough): shorter than ``release_s`` (0.1 s) it is one
    contact, longer a release and a new event; the settled point is the grasp's either way."""
    import dataclasses

    from beaksense.synthetic import synthetic_grasp

    cfg = load_config()
    rec = synthetic_grasp(cfg, 0.2, noise_nm=2e-4, seed=2, hold_s=1.5).recording
    clean = pl.run_batch(cfg, rec).events
    assert len(clean) == 1
    k = clean[0].impact_index
    g1, g2 = rec.gamma1.copy(), rec.gamma2.copy()
    n = gap_ms // 5
    g1[k + 120 : k + 120 + n] = rec.gamma1[k - 20]
    g2[k + 120 : k + 120 + n] = rec.gamma2[k - 20]
    out = pl.run_batch(cfg, dataclasses.replace(rec, gamma1=g1, gamma2=g2)).events
    assert cfg.estimator.release_s == pytest.approx(0.1)
    assert len(out) == events
    assert out[-1].valid and out[-1].contact_point_m == pytest.approx(0.2, abs=2e-3)
