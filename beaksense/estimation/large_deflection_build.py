"""Building the large-deflection table of a sensor, and keeping it.

:func:`build_table` solves the exact statics (:mod:`beaksense.model.elastica`) at every
node of the grid of linear estimates, at the table's attitudes, and derives its validity
regions and ambiguous cells (:class:`~beaksense.estimation.large_deflection.LargeDeflectionTable`
describes them); :func:`large_deflection_table` builds it once per configuration and keeps
it in memory and in the disk cache (:mod:`beaksense.cache`).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from beaksense.cache import cache_directory, cache_key, cached
from beaksense.config import SensorConfig
from beaksense.estimation.contact import point_and_force
from beaksense.estimation.large_deflection import (
    BOUNDARY_MARGIN,
    FORCE_TOLERANCE,
    MAX_DEFLECTION,
    N_ATTITUDES,
    N_DEFLECTION_NODES,
    N_LIMIT_ATTITUDES,
    N_POINT_NODES,
    NEWTON_ITERATIONS,
    POINT_MARGIN_HIGH_M,
    POINT_MARGIN_LOW_M,
    POINT_TOLERANCE_M,
    TABLE_VERSION,
    Array,
    LargeDeflectionTable,
    tip_deflection_fraction,
)
from beaksense.model.elastica import ElasticaBeam, ElasticaSolution


def _contact_moments(beam: ElasticaBeam, sol: ElasticaSolution) -> tuple[Array, Array]:
    """The moments less those of the beam under its own weight alone (exact, F = 0)."""
    free = beam.solve(np.full_like(sol.theta_u_rad, beam.length_m), 0.0, sol.theta_u_rad)
    return sol.gamma1_nm - free.gamma1_nm, sol.gamma2_nm - free.gamma2_nm


def _free_differences(beam: ElasticaBeam, theta: Array) -> tuple[Array, Array]:
    """Δ1, Δ2: the exact moments under the weight alone less the linear ones."""
    L, x2 = beam.length_m, beam.x2_m
    free = beam.solve(np.full_like(theta, L), 0.0, theta)
    kei = beam.gravity_per_length_n_m * np.cos(theta)
    return free.gamma1_nm + kei * 0.5 * L * L, free.gamma2_nm + kei * 0.5 * (L - x2) ** 2


def _linear_coordinates(beam: ElasticaBeam, m1: Array, m2: Array) -> tuple[Array, Array, Array]:
    """(u, F_lin, v) of gravity-free moments (eqs. 11, 12 and the linear tip deflection)."""
    L, x2, ei = beam.length_m, beam.x2_m, beam.flexural_rigidity_nm2
    u, fl = point_and_force(m1, m2, x2)
    with np.errstate(invalid="ignore"):
        v = tip_deflection_fraction(fl, u, L, ei)
    return u, fl, v


def _solve_nodes(
    beam: ElasticaBeam, u: Array, fl: Array, theta: Array
) -> tuple[Array, Array, NDArray[np.bool_]]:
    """Exact (s_c, F) whose contact moments are F_lin (u, u − x2), by Newton's method on the
    forward map (finite-difference Jacobian)."""
    L, x2 = beam.length_m, beam.x2_m
    t1, t2 = fl * u, fl * (u - x2)
    sc = start_sc = np.clip(u, x2, L)
    f = start_f = np.maximum(fl, 1e-12)
    failed = np.zeros(sc.shape, dtype=bool)
    free = beam.solve(np.full_like(sc, L), 0.0, theta)

    def moments(a: Array, b: Array, guess: Array | None = None) -> tuple[Array, Array, Array]:
        sol = beam.solve(a, b, theta, guess, strict=False)
        return sol.gamma1_nm - free.gamma1_nm, sol.gamma2_nm - free.gamma2_nm, sol.tip_angle_rad

    tip = None
    for _ in range(NEWTON_ITERATIONS):
        hs = 1e-7 * L
        hf = 1e-7 * f
        sign = np.where(sc + hs <= L, 1.0, -1.0)
        m1, m2, tip = moments(sc, f, tip)
        a1, a2, _ = moments(sc + sign * hs, f, tip)
        b1, b2, _ = moments(sc, f + hf, tip)
        j11, j21 = sign * (a1 - m1) / hs, sign * (a2 - m2) / hs
        j12, j22 = (b1 - m1) / hf, (b2 - m2) / hf
        r1, r2 = m1 - t1, m2 - t2
        with np.errstate(invalid="ignore", divide="ignore"):
            det = j11 * j22 - j12 * j21
            sc = np.clip(sc - (j22 * r1 - j12 * r2) / det, x2, L)
            f = np.maximum(f - (j11 * r2 - j21 * r1) / det, 1e-12)
        lost = ~(np.isfinite(sc) & np.isfinite(f))  # a diverged case: restart, never ok
        failed |= lost
        sc[lost], f[lost] = start_sc[lost], start_f[lost]
    m1, m2, _ = moments(sc, f, tip)
    scale = np.abs(t1)
    with np.errstate(invalid="ignore"):
        ok = (np.abs(m1 - t1) < 1e-8 * scale) & (np.abs(m2 - t2) < 1e-8 * scale) & ~failed
    return sc, f, ok


def _extrapolate_rows(values: Array, ok: NDArray[np.bool_]) -> Array:
    """Fill the unsolved nodes of each row (along axis 1, u) linearly from the solved ones."""
    out = values.copy()
    a_n, n_u, n_v = values.shape
    idx = np.arange(n_u)
    for a in range(a_n):
        for j in range(n_v):
            good = ok[a, :, j]
            if good.sum() < 2:
                out[a, :, j] = np.nan
                continue
            gi = idx[good]
            lo, hi = gi[0], gi[-1]
            row = out[a, :, j]
            row[~good & (idx > lo) & (idx < hi)] = np.interp(
                idx[~good & (idx > lo) & (idx < hi)], gi, row[good]
            )
            s_hi = row[hi] - row[hi - 1]
            s_lo = row[lo + 1] - row[lo]
            row[idx > hi] = row[hi] + (idx[idx > hi] - hi) * s_hi
            row[idx < lo] = row[lo] - (lo - idx[idx < lo]) * s_lo
    return out


def _ambiguous_cells(
    beam: ElasticaBeam, attitudes: Array, u0: float, du: float, nu: int, dv: float, nv: int
) -> tuple[frozenset[int], float]:
    """Cells of the (u, v) grid covered more than once by the forward map's image, and the
    width of the band beyond x2 that contacts before x2 reach."""
    L, x2, ei = beam.length_m, beam.x2_m, beam.flexural_rigidity_nm2
    vmax = dv * (nv - 1)
    s_grid = np.concatenate([np.linspace(0.25 * x2, x2, 8)[:-1], np.linspace(x2, L, 45)])
    w_grid = np.linspace(0.0, 1.1 * vmax, 30)
    cells: set[int] = set()
    band = 0.0
    centers_u = u0 + du * (np.arange(nu - 1) + 0.5)
    centers_v = dv * (np.arange(nv - 1) + 0.5)
    cu, cv = np.meshgrid(centers_u, centers_v, indexing="ij")
    for th in attitudes:
        S, W = np.meshgrid(s_grid, w_grid, indexing="ij")
        F = W * L * 6 * ei / (S * S * (3 * L - S))
        sol = beam.solve(S, F, th, strict=False)
        u, _, v = _linear_coordinates(beam, *_contact_moments(beam, sol))
        before = x2 > S
        with np.errstate(invalid="ignore"):
            reach = u[before & (W > 0)] - x2
        if reach.size:
            band = max(band, float(np.nanmax(reach)))
        u[:, 0], v[:, 0] = S[:, 0], 0.0  # zero load: the linear point is undefined
        count = np.zeros(cu.shape, dtype=int)
        # forward quads (in-zone part) as two triangles; count the centres inside each
        rows = np.flatnonzero(~before[:, 0])
        for a in rows[:-1]:
            for b in range(w_grid.size - 1):
                quad = ((a, b), (a + 1, b), (a + 1, b + 1), (a, b + 1))
                pts = [(u[p], v[p]) for p in quad]
                for tri in ((0, 1, 2), (0, 2, 3)):
                    count += _inside(pts[tri[0]], pts[tri[1]], pts[tri[2]], cu, cv)
        for i, j in zip(*np.nonzero(count > 1), strict=True):
            cells.add(int(i) * nv + int(j))
    return frozenset(cells), band


def _inside(
    p: tuple[float, float], q: tuple[float, float], r: tuple[float, float], x: Array, y: Array
) -> NDArray[np.int_]:
    """1 where (x, y) lies strictly inside the triangle p, q, r."""
    d1 = (x - q[0]) * (p[1] - q[1]) - (p[0] - q[0]) * (y - q[1])
    d2 = (x - r[0]) * (q[1] - r[1]) - (q[0] - r[0]) * (y - r[1])
    d3 = (x - p[0]) * (r[1] - p[1]) - (r[0] - p[0]) * (y - p[1])
    pos = (d1 > 0) & (d2 > 0) & (d3 > 0)
    neg = (d1 < 0) & (d2 < 0) & (d3 < 0)
    return (pos | neg).astype(int)


def build_table(cfg: SensorConfig) -> LargeDeflectionTable:
    """Build the inverse table of ``cfg`` (a few seconds; see :func:`large_deflection_table`).

    The linear estimator's validity map starts at ``[estimator] release_force_n``, the
    smallest force of a contact: below it the weight's own nonlinearity (the exact moments
    of the unloaded beam differ from the linear ones by ≤ 4e-5 N·m on the prototype) is a
    large part of a vanishing force.
    """
    min_force_n = cfg.estimator.release_force_n
    beam = ElasticaBeam.from_config(cfg)
    L, x2 = beam.length_m, beam.x2_m
    u0 = x2 - POINT_MARGIN_LOW_M
    du = (L + POINT_MARGIN_HIGH_M - u0) / (N_POINT_NODES - 1)
    dv = MAX_DEFLECTION / (N_DEFLECTION_NODES - 1)
    ug = u0 + du * np.arange(N_POINT_NODES)
    vg = dv * np.arange(N_DEFLECTION_NODES)
    att = 2.0 * np.pi * np.arange(N_ATTITUDES) / N_ATTITUDES
    A, U, V = np.meshgrid(att, ug, vg, indexing="ij")
    V = np.where(V == 0.0, 1e-4 * dv, V)  # zero load: the limit of a vanishing one
    fl = V * L * 6.0 * beam.flexural_rigidity_nm2 / (U * U * (3 * L - U))
    sc, f, ok = _solve_nodes(beam, U.ravel(), fl.ravel(), A.ravel())
    shape = A.shape
    sc, f, ok = sc.reshape(shape), f.reshape(shape), ok.reshape(shape)
    inside = ok & (sc > x2 + 1e-9 * L) & (sc < L - 1e-9 * L)
    delta = _extrapolate_rows(np.where(inside, sc - U, np.nan), inside)
    ratio = _extrapolate_rows(np.where(inside, f / fl - 1.0, np.nan), inside)
    # harmonics of the five attitudes (exact for harmonics 0..2)
    basis = [np.ones(N_ATTITUDES), np.cos(att), np.sin(att), np.cos(2 * att), np.sin(2 * att)]
    weights = [b / np.dot(b, b) for b in basis]

    def harmonics(values: Array) -> tuple[tuple[float, ...], ...]:
        return tuple(
            tuple(np.atleast_1d(np.tensordot(w, values, axes=(0, 0))).ravel().tolist())
            for w in weights
        )

    d1, d2 = _free_differences(beam, att)
    free = (tuple(x[0] for x in harmonics(d1)), tuple(x[0] for x in harmonics(d2)))
    # the linear estimator's boundary, attitude by attitude: at every node and attitude the
    # table gives the exact (s_c, F), and the linear estimator sees the contact moments
    # plus Δ1, Δ2
    phi = 2.0 * np.pi * np.arange(N_LIMIT_ATTITUDES) / N_LIMIT_ATTITUDES
    pb = np.stack([np.ones_like(phi), np.cos(phi), np.sin(phi), np.cos(2 * phi), np.sin(2 * phi)])
    dh = np.tensordot(np.array(weights), delta, axes=(1, 0))  # (5, nu, nv) harmonics
    rh = np.tensordot(np.array(weights), ratio, axes=(1, 0))
    sc_phi = U[0] + np.tensordot(pb.T, dh, axes=(1, 0))  # (m, nu, nv)
    f_phi = fl[0] * (1.0 + np.tensordot(pb.T, rh, axes=(1, 0)))
    e1 = pb.T @ np.array(free[0])
    e2 = pb.T @ np.array(free[1])

    def linear_good(sc_x: Array, f_x: Array, u_x: Array, fl_x: Array) -> NDArray[np.bool_]:
        """The linear estimate of the contact (s_c, F) at table coordinates (u, F_lin) is
        within the tolerances (× ``BOUNDARY_MARGIN``), attitude by attitude."""
        u_l, f_l, _ = _linear_coordinates(
            beam, fl_x * u_x + e1[:, None, None], fl_x * (u_x - x2) + e2[:, None, None]
        )
        with np.errstate(invalid="ignore"):
            good = np.abs(u_l - sc_x) <= BOUNDARY_MARGIN * POINT_TOLERANCE_M
            return good & (np.abs(f_l / f_x - 1.0) <= BOUNDARY_MARGIN * FORCE_TOLERANCE)

    good = inside.all(axis=0) & linear_good(sc_phi, f_phi, U[0], fl[0])
    # and at the smallest force of the map (the release force), where the weight's own
    # nonlinearity weighs most: one more row of nodes, solved as the others
    v_min = tip_deflection_fraction(min_force_n, ug, L, beam.flexural_rigidity_nm2)
    fl_min = np.full(ug.shape, min_force_n)
    A2, U2 = np.meshgrid(att, ug, indexing="ij")
    F2 = np.broadcast_to(fl_min, U2.shape)
    sc2, f2, ok2 = _solve_nodes(beam, U2.ravel(), F2.ravel(), A2.ravel())
    sc2, f2, ok2 = sc2.reshape(U2.shape), f2.reshape(U2.shape), ok2.reshape(U2.shape)
    ok2 &= (sc2 > x2 + 1e-9 * L) & (sc2 < L - 1e-9 * L)
    w = np.array(weights)
    d_min = pb.T @ (w @ np.where(ok2, sc2 - U2, np.nan))  # (m, nu)
    r_min = pb.T @ (w @ np.where(ok2, f2 / F2 - 1.0, np.nan))
    good_min = linear_good(
        (ug + d_min)[:, :, None],
        (fl_min * (1.0 + r_min))[:, :, None],
        ug[None, :, None],
        fl_min[None, :, None],
    )[:, :, 0]
    # from the smallest force up, the last node before the first miss
    limit = []
    for m in range(N_LIMIT_ATTITUDES):
        for i in range(N_POINT_NODES):
            j0 = int(np.searchsorted(vg, v_min[i]))
            miss = np.flatnonzero(~good[m, i, j0:])
            j = j0 + (miss[0] if miss.size else vg.size - j0) - 1
            limit.append(float(vg[j]) if (j >= j0 and good_min[m, i]) else 0.0)
    cells, band = _ambiguous_cells(beam, att, u0, du, N_POINT_NODES, dv, N_DEFLECTION_NODES)
    return LargeDeflectionTable(
        length_m=L,
        x2_m=x2,
        flexural_rigidity_nm2=beam.flexural_rigidity_nm2,
        gravity_per_length_n_m=beam.gravity_per_length_n_m,
        u0_m=float(u0),
        du_m=float(du),
        nu=N_POINT_NODES,
        dv=float(dv),
        nv=N_DEFLECTION_NODES,
        point_harmonics=harmonics(delta),
        force_harmonics=harmonics(ratio),
        free_harmonics=free,
        linear_limit=tuple(limit),
        ambiguous_cells=cells,
        x2_band_m=band,
        solved_fraction=float(inside.mean()),
    )


def _cache_inputs(cfg: SensorConfig) -> tuple[float | int, ...]:
    """Everything the table of ``cfg`` depends on (its key in :mod:`beaksense.cache`)."""
    return (
        cfg.length_m,
        cfg.gauges.x2_m,
        cfg.flexural_rigidity_nm2,
        cfg.linear_density_kg_m * cfg.environment.gravity_m_s2,
        cfg.estimator.release_force_n,
        N_ATTITUDES,
        N_LIMIT_ATTITUDES,
        N_POINT_NODES,
        N_DEFLECTION_NODES,
        POINT_MARGIN_LOW_M,
        POINT_MARGIN_HIGH_M,
        MAX_DEFLECTION,
    )


def _cache_key(cfg: SensorConfig) -> str:
    return cache_key(_CACHE_NAME, TABLE_VERSION, _cache_inputs(cfg))


#: Tables in memory, by :func:`_cache_key` (configurations differing only in keys the table
#: does not depend on share one).
_TABLES: dict[str, LargeDeflectionTable] = {}

#: The table's name in the disk cache.
_CACHE_NAME = "large-deflection"


def large_deflection_table(cfg: SensorConfig) -> LargeDeflectionTable:
    """The table of ``cfg``: built once, then kept in memory and in :func:`cache_directory`
    (an unreadable, corrupt or unwritable cache only costs the rebuild)."""
    key = _cache_key(cfg)
    table = _TABLES.get(key)
    if table is None:
        table = _TABLES[key] = cached(
            _CACHE_NAME,
            TABLE_VERSION,
            _cache_inputs(cfg),
            lambda: _to_arrays(build_table(cfg)),
            _from_arrays,
        )
    return table


def clear_memory_cache() -> None:
    """Forget the tables kept in memory (the disk cache stays)."""
    _TABLES.clear()


_FLOATS = (
    "length_m",
    "x2_m",
    "flexural_rigidity_nm2",
    "gravity_per_length_n_m",
    "u0_m",
    "du_m",
    "dv",
    "x2_band_m",
    "solved_fraction",
)


def _to_arrays(t: LargeDeflectionTable) -> dict[str, NDArray[np.float64]]:
    out = {k: np.array(getattr(t, k)) for k in _FLOATS}
    out["nu"], out["nv"] = np.array(t.nu), np.array(t.nv)
    out["point_harmonics"] = np.array(t.point_harmonics)
    out["force_harmonics"] = np.array(t.force_harmonics)
    out["free_harmonics"] = np.array(t.free_harmonics)
    out["linear_limit"] = np.array(t.linear_limit)
    out["ambiguous_cells"] = np.array(sorted(t.ambiguous_cells), dtype=np.int64)
    return out


def _from_arrays(z: Mapping[str, NDArray[np.float64]]) -> LargeDeflectionTable:
    return LargeDeflectionTable(
        **{k: float(z[k]) for k in _FLOATS},
        nu=int(z["nu"]),
        nv=int(z["nv"]),
        point_harmonics=tuple(tuple(r.tolist()) for r in z["point_harmonics"]),
        force_harmonics=tuple(tuple(r.tolist()) for r in z["force_harmonics"]),
        free_harmonics=tuple(tuple(r.tolist()) for r in z["free_harmonics"]),  # type: ignore[arg-type]
        linear_limit=tuple(z["linear_limit"].tolist()),
        ambiguous_cells=frozenset(int(c) for c in z["ambiguous_cells"].tolist()),
    )


__all__ = [
    "build_table",
    "cache_directory",
    "clear_memory_cache",
    "large_deflection_table",
]
