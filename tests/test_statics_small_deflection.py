"""The elastica statics in the small-deflection limit, against an independent closed form
(first-order beam-column theory, tests/reference_small_deflection.py), on three sensor
families: the prototype, a short stiff aluminium rod and the light carbon rod of
docs/design/carbon.toml.

Small deflection here is a tip deflection of at most 2 % of L. There the exact statics
are the linear ones (eq. 8) plus the weight's axial component acting through the
deflection, a term of first order in the deflection and in ρ g L³/EI. It vanishes at
θu = 0, so there the elastica estimate must be the linear one; at other attitudes it is
the reference's, and on the prototype (ρ g L³/EI = 0.087) it moves the point by up to
0.8 mm from the linear one at ±45°, however small the load.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from beaksense.config import SensorConfig
from beaksense.estimation import large_deflection as ld
from beaksense.estimation.contact import Reason
from beaksense.estimation.large_deflection_build import large_deflection_table
from beaksense.estimation.pipeline import run_batch
from beaksense.estimation.tracking import ContactTracker, TrackerSettings
from beaksense.model.elastica import force_for_tip_deflection
from beaksense.synthetic import synthetic_grasp
from tests.reference_small_deflection import SmallDeflectionBeam
from tests.roundoff import ELEMENTARY_FUNCTION_ULP, UNIT_ROUNDOFF, gamma
from tests.sensor_families import FAMILIES

POINT_TOLERANCE_M = 0.05e-3
FORCE_TOLERANCE = 0.0005
#: the small-deflection bound of these tests: tip deflection / L
SMALL_DEFLECTION = 0.02


def _reference(cfg: SensorConfig) -> SmallDeflectionBeam:
    rho_g = cfg.linear_density_kg_m * cfg.environment.gravity_m_s2
    return SmallDeflectionBeam(cfg.length_m, cfg.gauges.x2_m, cfg.flexural_rigidity_nm2, rho_g)


def _points(cfg: SensorConfig, n: int) -> np.ndarray:
    """n contact points over the grasp zone, 5 mm in from both ends (85–295 mm on the
    prototype)."""
    x2, L = cfg.gauges.x2_m, cfg.length_m
    return np.linspace(x2 + max(0.006, 0.02 * L), L - 0.005, n)


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_the_fitted_point_does_not_follow_one_samples_force(family):
    """Noise-free moments of a held contact (the reference's, with the weight's own share)
    whose force swings by ±80 % from sample to sample: the fitted line, and so the contact,
    stay put, and every valid estimate must stay within 0.05 mm and 0.05 % of the truth.
    (The weight's free moments shift a linear point by about Δ / F at the force of the
    fitted line; taken out at each sample's own force they threw the point by millimetres
    when that force dipped.)"""
    cfg = FAMILIES[family].with_values(
        estimator__statics="elastica", estimator__force_model="static"
    )
    ref = _reference(cfg)
    tracker = ContactTracker(TrackerSettings.from_config(cfg, with_statics=True))
    L, x2 = cfg.length_m, cfg.gauges.x2_m
    rho_g = ref.rho_g
    k = np.arange(120)
    swing = 1.0 + 0.8 * np.sin(2.0 * math.pi * k / 7.0)
    worst_point = worst_force = 0.0
    for theta in (math.radians(-45.0), math.radians(30.0)):
        kei = rho_g * math.cos(theta)
        for s_c in _points(cfg, 3):
            force = float(force_for_tip_deflection(cfg, s_c, 0.5 * SMALL_DEFLECTION)) * swing
            tracker.start()
            valid = 0
            for i, f in enumerate(force):
                m1, m2 = ref.linear_moments(s_c, float(f), theta)
                point, f_est, _, _, reason = tracker.step(
                    m1 - 0.5 * kei * L * L, m2 - 0.5 * kei * (L - x2) ** 2, theta, 1e-6
                )
                if i >= 10 and reason is Reason.VALID:
                    valid += 1
                    worst_point = max(worst_point, abs(point - s_c))
                    worst_force = max(worst_force, abs(f_est / f - 1.0))
            assert valid > 100, (family, theta, s_c)
    assert worst_point <= POINT_TOLERANCE_M, worst_point
    assert worst_force <= FORCE_TOLERANCE, worst_force


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_small_deflection_grasps_match_the_closed_form(family):
    """Noise-free synthetic grasps over the grasp zone at attitudes −45°, 0° and 45°, tip
    deflections of 1 % and 2 % of L (those whose force holds above 1.3 times the release force):
    the settled elastica estimate is the closed form's exact contact for the settled linear
    estimate, and at θu = 0 the linear estimate itself, within 0.05 mm and 0.05 %."""
    base = FAMILIES[family]
    ref = _reference(base)
    L = base.length_m
    runs = {s: base.with_values(estimator__statics=s) for s in ("linear", "elastica")}
    checked = 0
    for theta_deg in (-45.0, 0.0, 45.0):
        for s_c in _points(base, 6):
            for fraction in (0.5 * SMALL_DEFLECTION, SMALL_DEFLECTION):
                push = fraction * 2.0 * L / (3.0 * L - s_c)  # F = 3 EI Δθ / x_c²
                g = synthetic_grasp(base, float(s_c), push, math.radians(theta_deg))
                if g.final_force_n < 1.3 * base.estimator.release_force_n:
                    continue  # released while the force still grows: no settled estimate
                events = {s: run_batch(c, g.recording).events for s, c in runs.items()}
                lin, ela = events["linear"][-1], events["elastica"][-1]
                assert lin.valid and ela.valid, (family, theta_deg, s_c, fraction)
                theta = float(g.recording.theta_u[ela.estimate_index])
                s_ref, f_ref = ref.invert(lin.contact_point_m, lin.force_n, theta)
                assert abs(ela.contact_point_m - s_ref) <= POINT_TOLERANCE_M
                assert abs(ela.force_n / f_ref - 1.0) <= FORCE_TOLERANCE
                if theta_deg == 0.0:
                    assert abs(ela.contact_point_m - lin.contact_point_m) <= POINT_TOLERANCE_M
                    assert abs(ela.force_n / lin.force_n - 1.0) <= FORCE_TOLERANCE
                checked += 1
    assert checked >= 15


def test_the_prototype_s_weight_moves_the_exact_contact_at_an_attitude():
    """Why the two statics part at θu ≠ 0 on the prototype even below 2 % of L: the closed
    form, not the table, puts the exact contact up to ≈ 0.5 mm from the linear point at
    ±45° (the axial weight and the free beam's own moments), and the elastica estimate
    follows it within 0.05 mm and 0.05 % wherever the force is above the release force."""
    cfg = FAMILIES["prototype"]
    ref = _reference(cfg)
    table = large_deflection_table(cfg)
    apart = 0.0
    for theta in (math.radians(-45.0), math.radians(45.0)):
        for s_c in _points(cfg, 8):
            for fraction in np.linspace(0.1, 1.0, 6) * SMALL_DEFLECTION:
                f = float(force_for_tip_deflection(cfg, s_c, fraction))
                if f < cfg.estimator.release_force_n:
                    continue
                u, f_lin = ref.linear_estimate(s_c, f, theta)
                apart = max(apart, abs(u - s_c))
                point, force, code = table.correct(u, f_lin, theta)
                assert code == ld.OK
                assert abs(point - s_c) <= POINT_TOLERANCE_M, (theta, s_c, fraction)
                assert abs(force / f - 1.0) <= FORCE_TOLERANCE, (theta, s_c, fraction)
    assert apart > 0.3e-3


def test_noisy_grasps_keep_the_elastica_point_beside_the_linear_one():
    """Noisy synthetic grasps of the prototype at small pushes (tip ≤ 4 % of L), ±45°:
    every valid elastica estimate lies beside the linear estimate of the same sample, no
    further than the closed form puts the exact contact from the linear point at these
    loads (plus 0.05 mm). A noisy sample's force near zero once threw it to 156 mm for a
    contact at 200 mm (the linear estimate of that sample: 178 mm)."""
    cfg = FAMILIES["prototype"]
    ref = _reference(cfg)
    bound = 0.0
    for theta in (math.radians(-45.0), math.radians(45.0)):
        for s_c in _points(cfg, 8):
            for fraction in np.linspace(0.1, 2.0, 8) * SMALL_DEFLECTION:
                f = float(force_for_tip_deflection(cfg, s_c, fraction))
                if f >= cfg.estimator.release_force_n:
                    bound = max(bound, abs(ref.linear_estimate(s_c, f, theta)[0] - s_c))
    bound += POINT_TOLERANCE_M
    runs = [cfg.with_values(estimator__statics=s) for s in ("linear", "elastica")]
    for push_deg in (0.5, 2.0):
        for theta_l_deg in (-45.0, 45.0):
            for seed in range(4):
                g = synthetic_grasp(
                    cfg,
                    0.2,
                    math.radians(push_deg),
                    math.radians(theta_l_deg),
                    noise_nm=1e-3,
                    seed=seed,
                )
                lin, ela = (run_batch(c, g.recording) for c in runs)
                ok = ela.reason == Reason.VALID
                apart = np.abs(ela.contact_point_m - lin.contact_point_m)[ok]
                assert apart.size == 0 or apart.max() <= bound, (push_deg, theta_l_deg, seed)


def _roundoff_bounds(
    table: ld.LargeDeflectionTable, u: float, f: float, th: float, ff: float
) -> tuple[float, float]:
    """Bounds on the difference of :meth:`correct` and its array twin at one input.

    Both form Δ1, Δ2 as a five-term series (cos, sin to a few ulp), then m1, m1 − m2
    (four operations) and u = x2 m1 / (m1 − m2): u's relative error is at most
    γ_8 (|s u| + |s (u − x2)| + |Δ1| + |Δ2|) (1/|m1| + 1/|m1 − m2|) + γ_2, with s the
    force scale. The corrections are a sum of 4 × 5 products of the table's harmonics
    (γ_30 of their absolute sum) and move with u by at most their largest slope between
    nodes. Both evaluations err, hence the factor 2.
    """
    c, s = math.cos(th), math.sin(th)
    h1, h2 = table.free_harmonics
    basis = (1.0, abs(c), abs(s), 1.0, 1.0)
    abs_d = sum(abs(a) * b for a, b in zip(h1 + h2, basis * 2, strict=True))
    trig = ELEMENTARY_FUNCTION_ULP * UNIT_ROUNDOFF * 4.0  # cos, sin and their products
    scale = ff if ff > 0.0 else f
    x2 = table.x2_m
    d1 = sum(a * b for a, b in zip(h1, (1.0, c, s, c * c - s * s, 2 * c * s), strict=True))
    d2 = sum(a * b for a, b in zip(h2, (1.0, c, s, c * c - s * s, 2 * c * s), strict=True))
    m1 = scale * u - d1
    dm = m1 - (scale * (u - x2) - d2)
    operands = abs(scale * u) + abs(scale * (u - x2)) + abs_d * (1.0 + trig / gamma(8))
    rel_u = gamma(8) * operands * (1.0 / abs(m1) + 1.0 / abs(dm)) + gamma(2)
    uc = x2 * m1 / dm
    rows = np.array(table.point_harmonics + table.force_harmonics)  # (10, nodes)
    span = np.abs(rows).max(axis=1)
    slope = np.abs(np.diff(rows.reshape(10, table.nu, table.nv), axis=1)).max() / table.du_m
    err_u = rel_u * abs(uc)
    err_dp = (gamma(30) + trig) * 4.0 * span[:5].sum() + 5.0 * slope * err_u
    err_df = (gamma(30) + trig) * 4.0 * span[5:].sum() + 5.0 * slope * err_u
    f_c = f - (d1 - d2) / x2
    err_f = gamma(4) * (abs(f) + 2.0 * abs_d / x2) + abs(f_c) * err_df * 1.01
    ulp = UNIT_ROUNDOFF * 2.0
    return 2.0 * (err_u + err_dp) + ulp * abs(uc), 2.0 * err_f + ulp * abs(f_c)


def test_scalar_and_array_twins_agree_with_a_fitted_force_scale():
    """:meth:`correct` and :meth:`correct_arrays` with ``fit_force_n``, to round-off."""
    table = large_deflection_table(FAMILIES["prototype"])
    rng = np.random.default_rng(11)
    n = 2000
    u = rng.uniform(0.06, 0.36, n)
    f = rng.uniform(0.01, 4.0, n)
    ff = np.where(rng.uniform(size=n) < 0.2, 0.0, f * rng.uniform(0.2, 3.0, n))
    th = rng.uniform(-4, 4, n)
    p, fb, code = table.correct_arrays(u, f, th, ff)
    for k in range(0, n, 3):
        args = (float(u[k]), float(f[k]), float(th[k]), float(ff[k]))
        ps, fs, cs = table.correct(*args)
        tol_p, tol_f = _roundoff_bounds(table, *args)
        assert cs == code[k]
        assert abs(ps - p[k]) <= tol_p, (k, ps - p[k], tol_p)
        assert abs(fs - fb[k]) <= tol_f, (k, fs - fb[k], tol_f)
    # the default force scale is the sample's own: the estimate of one sample's moments
    same = table.correct_arrays(u, f, th, f)
    np.testing.assert_array_equal(same[0], table.correct_arrays(u, f, th)[0])
