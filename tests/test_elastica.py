"""Large-deflection statics and its inverse, against an independent collocation solution
of the elastica (``scipy.integrate.solve_bvp``, tests/reference_elastica_bvp.py) and the
closed forms of the linear theory."""

from __future__ import annotations

import dis
import math

import numpy as np
import pytest

from beaksense.cache import cache_path, write_arrays
from beaksense.config import SensorConfig
from beaksense.estimation import large_deflection as ld
from beaksense.estimation import large_deflection_build as ldb
from beaksense.estimation.contact import ContactEstimator
from beaksense.estimation.tracking import ContactTracker
from beaksense.model.elastica import ElasticaBeam, force_for_tip_deflection
from beaksense.model.statics import gauge_moments
from tests.reference_elastica_bvp import elastica_bvp

CFG = SensorConfig()
L = CFG.length_m
X2 = CFG.gauges.x2_m
BEAM = ElasticaBeam.from_config(CFG)


def reference(sc: float, force: float, theta: float) -> dict[str, float]:
    return elastica_bvp(
        L, X2, CFG.flexural_rigidity_nm2, BEAM.gravity_per_length_n_m, sc, force, theta
    )


@pytest.fixture(scope="module")
def table() -> ld.LargeDeflectionTable:
    return ldb.large_deflection_table(CFG)


# ------------------------------------------------------------------ forward map
@pytest.mark.parametrize(
    ("sc", "tip_fraction", "theta"),
    [(0.1, 0.05, 0.0), (0.15, 0.2, 0.7), (0.22, 0.4, -1.2), (0.3, 0.2, 2.6), (0.3, 0.4, 0.0)],
)
def test_forward_map_matches_collocation_reference(sc, tip_fraction, theta):
    force = float(force_for_tip_deflection(CFG, sc, tip_fraction))
    ref = reference(sc, force, theta)
    sol = BEAM.solve(sc, force, theta)
    for key in ("gamma1_nm", "gamma2_nm"):
        assert float(getattr(sol, key)) == pytest.approx(ref[key], rel=1e-6)
    for key in ("tip_x_m", "tip_y_m", "contact_x_m", "contact_y_m"):
        assert float(getattr(sol, key)) == pytest.approx(ref[key], abs=1e-7 * L)
    assert abs(ref["tip_y_m"]) > 0.7 * tip_fraction * L  # a large deflection indeed


def test_small_load_limit_is_the_linear_closed_form():
    # weightless: M(s) → F (s_c − s), eq. 8 with K = 0, as F → 0
    beam = ElasticaBeam.from_config(CFG.with_values(environment__gravity_m_s2=0.0))
    sc = np.array([0.09, 0.15, 0.3])
    force = 1e-4
    sol = beam.solve(sc, force, 0.4)
    np.testing.assert_allclose(sol.gamma1_nm, force * sc, rtol=1e-6)
    np.testing.assert_allclose(sol.gamma2_nm, force * (sc - X2), rtol=1e-6)
    # the weight alone: −ρ g cos θu L²/2 up to its own (tiny) nonlinearity
    theta = 0.4
    free = BEAM.solve(L, 0.0, theta)
    g1, g2 = gauge_moments(CFG, L, 0.0, theta)
    assert float(free.gamma1_nm) == pytest.approx(g1, rel=1e-2)
    assert float(free.gamma2_nm) == pytest.approx(g2, rel=1e-2)
    # at small load the tip deflection is the linear one, F s_c² (3L − s_c)/(6 EI)
    lin = force * sc**2 * (3 * L - sc) / (6 * CFG.flexural_rigidity_nm2)
    np.testing.assert_allclose(sol.tip_y_m, lin, rtol=1e-6)


def test_mesh_convergence_is_fourth_order():
    sc, force, theta = 0.2, float(force_for_tip_deflection(CFG, 0.2, 0.35)), 0.3
    exact = reference(sc, force, theta)["gamma1_nm"]
    errors = [
        abs(float(ElasticaBeam.from_config(CFG, n).solve(sc, force, theta).gamma1_nm) - exact)
        for n in (4, 8)
    ]
    assert 10.0 < errors[0] / errors[1] < 25.0  # 2⁴ = 16 for a fourth-order integrator


# ------------------------------------------------------------------ inverse
def _reference_cases(n: int, seed: int) -> list[tuple[float, float, float]]:
    rng = np.random.default_rng(seed)
    cases = []
    for _ in range(n):
        sc = float(rng.uniform(X2 + 0.002, L))
        frac = float(rng.uniform(0.02, 0.31))
        cases.append(
            (sc, float(force_for_tip_deflection(CFG, sc, frac)), float(rng.uniform(-3, 3)))
        )
    return cases


def test_inverse_meets_its_targets_against_the_reference(table):
    """x_c over the grasp zone, tip deflection up to 30 % of L: ≤ 0.5 mm and ≤ 0.5 %."""
    lin = ContactEstimator.from_config(CFG)
    worst_lin = 0.0
    for sc, force, theta in _reference_cases(14, 5):
        ref = reference(sc, force, theta)
        if abs(ref["tip_y_m"]) > 0.3 * L:
            continue
        u, f_lin, _ = lin.evaluate(ref["gamma1_nm"], ref["gamma2_nm"], theta)
        point, f, code = table.correct(u, f_lin, theta)
        assert code == ld.OK
        assert abs(point - sc) <= 0.5e-3
        assert abs(f / force - 1.0) <= 0.005
        worst_lin = max(worst_lin, abs(u - sc))
    assert worst_lin > 2e-3  # the linear estimate is not within the targets there


def test_linear_region_holds_inside_and_ends_at_its_boundary(table):
    lin = ContactEstimator.from_config(CFG)
    for theta in (0.0, 0.5, -1.4):
        for sc in (0.12, 0.2, 0.28):
            limit = table.linear_limit_at(sc, theta)
            assert limit > 0.02
            for frac, inside in ((0.8 * limit, True), (limit + 0.08, False)):
                force = float(force_for_tip_deflection(CFG, sc, frac))
                ref = reference(sc, force, theta)
                u, f_lin, _ = lin.evaluate(ref["gamma1_nm"], ref["gamma2_nm"], theta)
                within = abs(u - sc) <= 1e-3 and abs(f_lin / force - 1) <= 0.01
                assert table.linear_valid(u, f_lin, theta) == inside
                assert within == inside


def test_linear_region_is_within_tolerance_everywhere(table):
    """Wherever the cached boundary keeps the linear estimate (forces from the release
    force on), it is within 1 mm and 1 % of the exact statics, at any attitude."""
    rng = np.random.default_rng(8)
    n = 20000
    sc = rng.uniform(X2 + 0.002, L, n)
    force = force_for_tip_deflection(CFG, sc, rng.uniform(0.0, 0.3, n))
    force = np.maximum(force, CFG.estimator.release_force_n)
    th = rng.uniform(-np.pi, np.pi, n)
    sol = BEAM.solve(sc, force, th)
    u, f_lin, _ = ContactEstimator.from_config(CFG).evaluate_arrays(
        sol.gamma1_nm, sol.gamma2_nm, th
    )
    keep = table.linear_valid_arrays(u, f_lin, th)
    assert 0.2 < keep.mean() < 0.9
    assert np.abs(u - sc)[keep].max() <= 1e-3
    assert np.abs(f_lin / force - 1)[keep].max() <= 0.01


def test_scalar_and_batch_agree(table):
    rng = np.random.default_rng(2)
    u = rng.uniform(0.06, 0.36, 3000)
    f = rng.uniform(-0.2, 4.0, 3000)
    th = rng.uniform(-4, 4, 3000)
    p, fb, code = table.correct_arrays(u, f, th)
    lv = table.linear_valid_arrays(u, f, th)
    for k in range(0, 3000, 7):
        ps, fs, cs = table.correct(float(u[k]), float(f[k]), float(th[k]))
        assert cs == code[k]
        assert ps == pytest.approx(p[k], abs=1e-12) and fs == pytest.approx(fb[k], rel=1e-12)
        assert table.linear_valid(float(u[k]), float(f[k]), float(th[k])) == lv[k]


def test_beyond_the_table_is_flagged(table):
    u = 0.2
    force = (ld.MAX_DEFLECTION + 0.1) * 6 * CFG.flexural_rigidity_nm2 * L / (u * u * (3 * L - u))
    assert table.correct(u, force, 0.0)[2] == ld.BEYOND
    assert table.correct(math.nan, 1.0, 0.0)[2] == ld.BEYOND


@pytest.mark.parametrize("s_c", [0.15, 0.25, 0.29])
@pytest.mark.parametrize("v", [0.5, 0.65])
def test_table_holds_at_large_deflection_against_the_exact_statics(table, s_c, v):
    """Up to the table's largest linear tip deflection (0.7 L: the exact tip deflection is
    then about 45 % of L): the corrected estimate against an independent exact solve."""
    force = v * 6 * CFG.flexural_rigidity_nm2 * L / (s_c * s_c * (3 * L - s_c))
    lin = ContactEstimator.from_config(CFG)
    for theta in (-0.5, 0.0, 0.5):
        sol = BEAM.solve(s_c, force, theta)
        u, f_lin, _ = lin.evaluate(float(sol.gamma1_nm), float(sol.gamma2_nm), theta)
        point, f, code = table.correct(u, f_lin, theta)
        assert code == ld.OK
        assert abs(point - s_c) <= 2e-4 and abs(f / force - 1) <= 1e-3, (theta, point, f)


def test_beyond_the_tables_point_range_is_flagged_not_clamped(table):
    """A linear estimate whose point lies past the table's last column (a small
    deflection, so v is inside) is BEYOND: the table's edge is no answer for it."""
    u = L + ld.POINT_MARGIN_HIGH_M + 0.02
    force = 0.05 * 6 * CFG.flexural_rigidity_nm2 * L / (u * u * (3 * L - u))
    assert table.correct(u, force, 0.0)[2] == ld.BEYOND
    codes = table.correct_arrays(np.array([u, 0.2]), np.array([force, 0.3]), 0.0)[2]
    assert codes.tolist() == [ld.BEYOND, ld.OK]


def test_contact_before_x2_is_ambiguous_never_silently_x2(table):
    # a contact before the second gauge gives the same moments as one at x2
    lin = ContactEstimator.from_config(CFG)
    sol = BEAM.solve(0.05, 3.0, 0.2)
    u, f_lin, _ = lin.evaluate(float(sol.gamma1_nm), float(sol.gamma2_nm), 0.2)
    assert table.correct(u, f_lin, 0.2)[2] == ld.AMBIGUOUS
    sol = BEAM.solve(0.2, 0.5, 0.2)
    u, f_lin, _ = lin.evaluate(float(sol.gamma1_nm), float(sol.gamma2_nm), 0.2)
    assert table.correct(u, f_lin, 0.2)[2] == ld.OK
    # on the prototype the forward map does not fold: no other ambiguous cells
    assert table.ambiguous_cells == frozenset()


def test_table_survives_the_disk_cache(tmp_path, monkeypatch, table):
    monkeypatch.setenv("BEAKSENSE_CACHE_DIR", str(tmp_path))
    path = cache_path("large-deflection", ld.TABLE_VERSION, ldb._cache_inputs(CFG))
    assert write_arrays(path, ldb._cache_key(CFG), ldb._to_arrays(table))
    ldb.clear_memory_cache()

    def rebuild(cfg):
        raise AssertionError("rebuilt")

    monkeypatch.setattr(ldb, "build_table", rebuild)
    try:
        assert ldb.large_deflection_table(CFG) == table  # read back, not rebuilt
    finally:
        ldb.clear_memory_cache()


def test_per_sample_path_uses_no_numpy():
    names = set()
    for fn in (
        ld.LargeDeflectionTable.correct,
        ld.LargeDeflectionTable.linear_valid,
        ld.tip_deflection_fraction,
        ContactTracker.step,
    ):
        names |= {
            ins.argval
            for ins in dis.get_instructions(fn)
            if ins.opname in ("LOAD_GLOBAL", "LOAD_NAME")
        }
    assert not names & {"np", "numpy", "scipy"}
