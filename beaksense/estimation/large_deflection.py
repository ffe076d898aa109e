"""Contact point and force from the two moments with the exact large-deflection statics.

The linear estimator (eqs. 10–12) reads the gravity-free moments M1 = Γ1 + ρ g cos θu L²/2
and M2 = Γ2 + ρ g cos θu (L − x2)²/2 as F x_c and F (x_c − x2). On the elastica
(:mod:`beaksense.model.elastica`) this is only the first term: with the force normal to the
deformed beam, M(s) = F ∫_s^{s_c} cos(θ_c − θ) dσ, and the weight's lever arms change with
the shape. This module inverts the exact statics,

    (M1, M2, θu)  →  (s_c, F)        s_c the contact's arc length, F the normal force,

through a table built once per sensor. Its coordinates are those of the linear estimate,
u = x_c,e (eq. 12) and v = F_c,e u² (3L − u) / (6 EI L) (the linear tip deflection as a
fraction of L), on a regular grid: at every node the exact (s_c, F) is found by Newton's
method on the forward map, and the table stores the corrections δ = s_c − u and
ρ = F / F_c,e − 1. The exact moments of the unloaded beam (its weight alone, Δ1 and Δ2 off
the linear ones, ≤ 4e-5 N·m on the prototype) are taken out of the moments before u and v
are formed, so that the corrections stay regular as the force vanishes. Gravity enters
only through ρ g (sin θu, cos θu), a small load (ρ g L³ / EI = 0.087 on the prototype),
so the dependence on the attitude is a short Fourier series: the table holds harmonics
0, 1 and 2 in θu (from five attitudes; the first term it leaves out is of third order in
the weight).

Per sample (:meth:`LargeDeflectionTable.correct`) this is a bilinear interpolation of ten
plain-float tables — pure Python, no NumPy; :meth:`~LargeDeflectionTable.correct_arrays`
is its array twin and gives the same numbers. Δ1, Δ2 shift a linear point by about Δ / F
at the force of the moments it was read from: for a point fitted to many samples (the
tracker's) that is the fit's force scale, which the caller passes (``fit_force_n``), not
the sample's; the force's own share of Δ, (Δ1 − Δ2)/x2, comes off the sample's force.

At θu ≠ 0 the corrections do not vanish with the load: the weight's axial component acts
through the deflection (first order in the load and in ρ g L³/EI), a term that the linear
statics leave out, so even a small load's exact contact lies up to ≈ 0.5 mm from the linear
point on the prototype at ±45°.

Checks that come with the table:

* **Validity regions.** At each node the linear estimate's own error against the exact
  statics is known (|δ| and |ρ|), so the table also holds, for every u, the largest v up to
  which the linear estimate stays within ``POINT_TOLERANCE_M`` (1 mm) and
  ``FORCE_TOLERANCE`` (1 %) at every attitude, for forces from ``release_force_n`` up
  (nodes checked at ``BOUNDARY_MARGIN`` of the tolerances): the linear estimator's validity
  boundary.
  The large-deflection estimate is valid over the whole table (v ≤ ``max_deflection``),
  where it is exact up to the interpolation error (see ``beaksense validity``).
* **Ambiguity.** Two contacts explain the same moments where the forward map folds or where
  a contact before x2 lands: the table marks the cells that the image of the forward map
  covers more than once (over s_c ∈ (0, L], at the five attitudes), and the band next to x2
  that contacts before x2 reach. An estimate there carries ``AMBIGUOUS`` — never one of
  the two silently.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from beaksense.cache import cache_directory, cache_key, cached
from beaksense.config import SensorConfig
from beaksense.model.elastica import ElasticaBeam, ElasticaSolution

#: The validity criteria of an estimate against the exact statics.
POINT_TOLERANCE_M = 1e-3
FORCE_TOLERANCE = 0.01
#: The linear region's nodes must meet this share of the tolerances, so that the region
#: interpolated between them stays within them.
BOUNDARY_MARGIN = 0.9
#: Attitudes of the linear estimator's boundary (interpolated between them).
N_LIMIT_ATTITUDES = 24
#: Attitudes at which the table is built (harmonics 0..2 of θu).
N_ATTITUDES = 5
#: Table grid: nodes in u and in v, the u range beyond [x2, L] [m] and the largest v.
N_POINT_NODES = 41
N_DEFLECTION_NODES = 44
POINT_MARGIN_LOW_M = 0.004
POINT_MARGIN_HIGH_M = 0.09
MAX_DEFLECTION = 0.7
NEWTON_ITERATIONS = 4
#: Samples per piece of the batch path.
BATCH_CHUNK = 8192
#: Version of the table's layout, part of the cache key.
TABLE_VERSION = 5

_TWO_PI = 2.0 * math.pi
# result codes of correct(): OK, beyond the table, ambiguous
OK, BEYOND, AMBIGUOUS = 0, 1, 2

Array = NDArray[np.float64]


@dataclass(frozen=True)
class LargeDeflectionTable:
    """The inverse of the exact statics on a grid of linear estimates (plain floats).

    Attributes
    ----------
    length_m, x2_m, flexural_rigidity_nm2, gravity_per_length_n_m : float
        L, x2 [m], EI [N·m²], ρ g [N/m].
    u0_m, du_m : float
        First node and step of the u grid [m]; ``nu`` nodes.
    dv : float
        Step of the v grid (from 0); ``nv`` nodes, up to ``max_deflection``.
    point_harmonics, force_harmonics : tuple of 5 tuples
        δ = s_c − u [m] and ρ = F/F_lin − 1, each as harmonics (a0, a1, b1, a2, b2) of θu,
        flat over the nodes (index i·nv + j).
    free_harmonics : two tuples of 5 floats
        Harmonics in θu of Δ1, Δ2 [N·m]: the exact moments of the beam under its own weight
        alone less the linear ones, −ρ g cos θu L²/2 and −ρ g cos θu (L − x2)²/2.
    linear_limit : tuple of float
        Per attitude (``N_LIMIT_ATTITUDES`` of them, from 0) and u node (index m·nu + i),
        the largest v up to which the linear estimate stays within 1 mm and 1 % of the
        exact statics (from the smallest force of the map on): the boundary of the linear
        estimator's validity region.
    ambiguous_cells : frozenset of int
        Cells (index i·nv + j, lower-left node) covered twice by the forward map.
    x2_band_m : float
        Contacts before x2 read as linear u up to x2 + ``x2_band_m``.
    solved_fraction : float
        Share of the nodes where Newton's method converged inside [x2, L] (the others are
        extrapolated along u and lie outside the grasp zone).
    """

    length_m: float
    x2_m: float
    flexural_rigidity_nm2: float
    gravity_per_length_n_m: float
    u0_m: float
    du_m: float
    nu: int
    dv: float
    nv: int
    point_harmonics: tuple[tuple[float, ...], ...]
    force_harmonics: tuple[tuple[float, ...], ...]
    free_harmonics: tuple[tuple[float, ...], tuple[float, ...]]
    linear_limit: tuple[float, ...]
    ambiguous_cells: frozenset[int]
    x2_band_m: float
    solved_fraction: float

    def __post_init__(self) -> None:
        # per node: the five δ harmonics, then the five ρ harmonics (the per-sample path)
        rows = tuple(zip(*self.point_harmonics, *self.force_harmonics, strict=True))
        object.__setattr__(self, "_rows", rows)

    @property
    def max_deflection(self) -> float:
        """Largest v in the table (linear tip deflection / L)."""
        return self.dv * (self.nv - 1)

    def deflection_fraction(self, point_m: float, force_n: float) -> float:
        """v = F u² (3L − u) / (6 EI L): the linear tip deflection of (u, F) over L."""
        L = self.length_m
        return (
            force_n
            * point_m
            * point_m
            * (3.0 * L - point_m)
            / (6.0 * self.flexural_rigidity_nm2 * L)
        )

    def _coordinates(
        self, point_m: float, force_n: float, theta_u_rad: float, fit_force_n: float = 0.0
    ) -> tuple[float, float, float, float, float]:
        """(u, F, v, cos θu, sin θu) of the table for the linear estimate (u_lin, F_lin):
        the exact free moments Δ1, Δ2 of the weight are taken out first, from the point at
        the force scale ``fit_force_n`` of the moments it was read from (default
        ``force_n``) and from the force as they are (:meth:`correct`)."""
        c, s = math.cos(theta_u_rad), math.sin(theta_u_rad)
        c2, s2 = c * c - s * s, 2.0 * c * s
        h1, h2 = self.free_harmonics
        d1 = h1[0] + h1[1] * c + h1[2] * s + h1[3] * c2 + h1[4] * s2
        d2 = h2[0] + h2[1] * c + h2[2] * s + h2[3] * c2 + h2[4] * s2
        x2 = self.x2_m
        scale = fit_force_n if fit_force_n > 0.0 else force_n
        m1 = scale * point_m - d1
        m2 = scale * (point_m - x2) - d2
        u = x2 * m1 / (m1 - m2) if m1 != m2 else math.nan
        f = force_n - (d1 - d2) / x2
        L = self.length_m
        v = f * u * u * (3.0 * L - u) / (6.0 * self.flexural_rigidity_nm2 * L)
        return u, f, v, c, s

    def _cell(self, u: float, v: float) -> tuple[int, float, float, bool]:
        """(lower-left node index, fx, fy, inside) of the cell holding (u, v)."""
        x = (u - self.u0_m) / self.du_m
        y = v / self.dv
        lu, lv = self.nu - 1, self.nv - 1
        inside = 0.0 <= y <= lv
        x = 0.0 if x < 0.0 else (lu if x > lu else x)
        y = 0.0 if y < 0.0 else (lv if y > lv else y)
        i, j = int(x), int(y)
        if i == lu:
            i -= 1
        if j == lv:
            j -= 1
        return i * self.nv + j, x - i, y - j, inside

    def linear_limit_at(self, point_m: float, theta_u_rad: float) -> float:
        """The linear estimator's boundary at (u, θu): the largest linear tip deflection /
        L it stays valid up to, the lowest of the four neighbouring nodes in u and attitude
        (``N_LIMIT_ATTITUDES`` of them), so that the region never reaches between nodes
        where one of them is out; −inf outside the table."""
        x = (point_m - self.u0_m) / self.du_m
        last = self.nu - 1
        if not (0.0 <= x <= last and theta_u_rad - theta_u_rad == 0.0):
            return -math.inf
        i = int(x)
        if i == last:
            i -= 1
        m = int((theta_u_rad % _TWO_PI) * (N_LIMIT_ATTITUDES / _TWO_PI)) % N_LIMIT_ATTITUDES
        nu = self.nu
        a = m * nu + i
        b = ((m + 1) % N_LIMIT_ATTITUDES) * nu + i
        lim = self.linear_limit
        return min(lim[a], lim[a + 1], lim[b], lim[b + 1])

    def linear_valid(self, point_m: float, force_n: float, theta_u_rad: float) -> bool:
        """True if the linear estimate (u, F_lin) at attitude θu lies in its validity region:
        its linear tip deflection is at most :meth:`linear_limit_at`."""
        L = self.length_m
        v = force_n * point_m * point_m * (3.0 * L - point_m)
        v /= 6.0 * self.flexural_rigidity_nm2 * L
        return v <= self.linear_limit_at(point_m, theta_u_rad)

    def correct(
        self, point_m: float, force_n: float, theta_u_rad: float, fit_force_n: float = 0.0
    ) -> tuple[float, float, int]:
        """(s_c [m], F [N], code) from the linear estimate (u, F_lin) at attitude θu.

        Parameters
        ----------
        point_m, force_n : float
            The linear estimate: x_c,e [m] (eq. 12) and F_c,e [N] (eq. 11).
        theta_u_rad : float
            Attitude of the clamp θu [rad].
        fit_force_n : float
            The force scale of the moments that ``point_m`` was read from [N]: the
            weight's free moments Δ1, Δ2 shift a linear point by about Δ / F, at the force
            of those moments, not of this sample. For one sample's moments it is its own
            force (the default, any value ≤ 0 or nan); for the direction of a line fitted
            to many samples, Σ w F² / Σ w F over them
            (:class:`~beaksense.estimation.tracking.ContactTracker`).

        Returns
        -------
        tuple
            s_c [m], F [N] and ``code``: ``OK``, ``BEYOND`` (v outside
            [0, ``max_deflection``] or u outside the table's range: the values are the
            table's edge extrapolation) or ``AMBIGUOUS`` (two contacts fit).

        Notes
        -----
        Plain floats, no NumPy. As the load vanishes the corrections go to their values at
        v = 0 (the weight's own share: its axial component, which the linear statics leave
        out), smoothly and whatever the force of this sample.
        """
        # (_coordinates and _cell, written out: this is the per-sample path)
        c, s = math.cos(theta_u_rad), math.sin(theta_u_rad)
        c2, s2 = c * c - s * s, 2.0 * c * s
        h1, h2 = self.free_harmonics
        x2 = self.x2_m
        d1 = h1[0] + h1[1] * c + h1[2] * s + h1[3] * c2 + h1[4] * s2
        d2 = h2[0] + h2[1] * c + h2[2] * s + h2[3] * c2 + h2[4] * s2
        scale = fit_force_n if fit_force_n > 0.0 else force_n
        m1 = scale * point_m - d1
        dm = m1 - (scale * (point_m - x2) - d2)
        f = force_n - (d1 - d2) / x2
        if dm == 0.0 or not (dm - dm == 0.0 and m1 - m1 == 0.0 and f - f == 0.0):
            return math.nan, math.nan, BEYOND  # (zero or not finite)
        u = x2 * m1 / dm
        L = self.length_m
        v = f * u * u * (3.0 * L - u) / (6.0 * self.flexural_rigidity_nm2 * L)
        x = (u - self.u0_m) / self.du_m
        y = v / self.dv
        lu, lv = self.nu - 1, self.nv - 1
        code = OK if 0.0 <= y <= lv and 0.0 <= x <= lu else BEYOND
        x = 0.0 if x < 0.0 else (lu if x > lu else x)
        y = 0.0 if y < 0.0 else (lv if y > lv else y)
        i, j = int(x), int(y)
        if i == lu:
            i -= 1
        if j == lv:
            j -= 1
        fx, fy = x - i, y - j
        nv = self.nv
        k00 = i * nv + j
        rows = self._rows
        r00, r01, r10, r11 = rows[k00], rows[k00 + 1], rows[k00 + nv], rows[k00 + nv + 1]
        w11 = fx * fy
        w10 = fx - w11
        w01 = fy - w11
        w00 = 1.0 - fx - w01
        # the series in θu at the four nodes, then the bilinear weights
        dp = w00 * (r00[0] + c * r00[1] + s * r00[2] + c2 * r00[3] + s2 * r00[4])
        dp += w01 * (r01[0] + c * r01[1] + s * r01[2] + c2 * r01[3] + s2 * r01[4])
        dp += w10 * (r10[0] + c * r10[1] + s * r10[2] + c2 * r10[3] + s2 * r10[4])
        dp += w11 * (r11[0] + c * r11[1] + s * r11[2] + c2 * r11[3] + s2 * r11[4])
        df = w00 * (r00[5] + c * r00[6] + s * r00[7] + c2 * r00[8] + s2 * r00[9])
        df += w01 * (r01[5] + c * r01[6] + s * r01[7] + c2 * r01[8] + s2 * r01[9])
        df += w10 * (r10[5] + c * r10[6] + s * r10[7] + c2 * r10[8] + s2 * r10[9])
        df += w11 * (r11[5] + c * r11[6] + s * r11[7] + c2 * r11[8] + s2 * r11[9])
        if code == OK and (k00 in self.ambiguous_cells or u < x2 + self.x2_band_m):
            code = AMBIGUOUS
        return u + dp, f * (1.0 + df), code

    @functools.cached_property
    def _arrays(
        self,
    ) -> tuple[Array, Array, Array, NDArray[np.bool_], NDArray[np.bool_], Array]:
        shape = (N_ATTITUDES, self.nu, self.nv)
        p = np.array(self.point_harmonics).reshape(shape)
        f = np.array(self.force_harmonics).reshape(shape)
        free = np.array(self.free_harmonics)
        masks = []
        for cells in (self.ambiguous_cells, frozenset()):
            m = np.zeros(self.nu * self.nv, dtype=bool)
            if cells:
                m[sorted(cells)] = True
            masks.append(m.reshape(self.nu, self.nv))
        rows = np.concatenate([p.reshape(N_ATTITUDES, -1), f.reshape(N_ATTITUDES, -1)]).T.copy()
        return p, f, free, masks[0], masks[1], rows

    def correct_arrays(
        self,
        point_m: ArrayLike,
        force_n: ArrayLike,
        theta_u_rad: ArrayLike,
        fit_force_n: ArrayLike = 0.0,
    ) -> tuple[Array, Array, NDArray[np.int8]]:
        """Array twin of :meth:`correct`: (s_c, F, code) element-wise.

        Worked through in pieces of ``BATCH_CHUNK`` samples (same results), so that the
        temporaries stay in cache.
        """
        u, fl, th, ff = np.broadcast_arrays(
            np.asarray(point_m, dtype=float),
            np.asarray(force_n, dtype=float),
            np.asarray(theta_u_rad, dtype=float),
            np.asarray(fit_force_n, dtype=float),
        )
        shape = u.shape
        u, fl, th, ff = np.ravel(u), np.ravel(fl), np.ravel(th), np.ravel(ff)
        n = u.size
        point, force = np.empty(n), np.empty(n)
        code = np.empty(n, dtype=np.int8)
        for a in range(0, n, BATCH_CHUNK):
            b = min(n, a + BATCH_CHUNK)
            self._correct_chunk(
                u[a:b], fl[a:b], th[a:b], ff[a:b], point[a:b], force[a:b], code[a:b]
            )
        return point.reshape(shape), force.reshape(shape), code.reshape(shape)

    def _correct_chunk(
        self,
        u: Array,
        fl: Array,
        th: Array,
        ff: Array,
        point: Array,
        force: Array,
        code: NDArray[np.int8],
    ) -> None:
        """:meth:`correct` on 1-D arrays, into ``point``, ``force`` and ``code``."""
        _, _, free, amb, _, rows = self._arrays
        n = u.size
        basis = np.empty((n, N_ATTITUDES))
        c = np.cos(th)
        sn = np.sin(th)
        basis[:, 0] = 1.0
        basis[:, 1] = c
        basis[:, 2] = sn
        basis[:, 3] = c * c - sn * sn
        basis[:, 4] = 2.0 * c * sn
        d = basis @ free.T  # (n, 2): Δ1, Δ2
        x2, L = self.x2_m, self.length_m
        with np.errstate(invalid="ignore"):
            scale = np.where(ff > 0.0, ff, fl)
        m1 = scale * u - d[:, 0]
        dm = m1 - (scale * (u - x2) - d[:, 1])
        f = fl - (d[:, 0] - d[:, 1]) / x2
        lu, lv = self.nu - 1, self.nv - 1
        with np.errstate(invalid="ignore", divide="ignore"):
            uu = x2 * m1 / dm
            v = f * uu * uu * (3.0 * L - uu) / (6.0 * self.flexural_rigidity_nm2 * L)
            x = (uu - self.u0_m) / self.du_m
            y = v / self.dv
            inside = (y >= 0.0) & (y <= lv) & (x >= 0.0) & (x <= lu)
            bad = ~(np.isfinite(x) & np.isfinite(y))
            np.clip(np.where(bad, 0.0, x), 0.0, lu, out=x)
            np.clip(np.where(bad, 0.0, y), 0.0, lv, out=y)
            near_x2 = uu < x2 + self.x2_band_m
        i = np.minimum(x.astype(np.intp), lu - 1)
        j = np.minimum(y.astype(np.intp), lv - 1)
        fx, fy = x - i, y - j
        w11 = fx * fy
        w10 = fx - w11
        w01 = fy - w11
        w00 = 1.0 - fx - w01
        k = i * self.nv + j
        nv = self.nv
        corners = np.take(rows, k, axis=0)
        corners *= w00[:, None]
        corners += np.take(rows, k + 1, axis=0) * w01[:, None]
        corners += np.take(rows, k + nv, axis=0) * w10[:, None]
        corners += np.take(rows, k + nv + 1, axis=0) * w11[:, None]
        dp = np.einsum("ih,ih->i", corners[:, :N_ATTITUDES], basis)
        df = np.einsum("ih,ih->i", corners[:, N_ATTITUDES:], basis)
        code[:] = np.where(inside, OK, BEYOND)
        code[(code == OK) & (amb.ravel()[k] | near_x2)] = AMBIGUOUS
        np.add(uu, dp, out=point)
        np.multiply(f, 1.0 + df, out=force)
        point[bad] = np.nan
        force[bad] = np.nan
        code[bad] = BEYOND

    def linear_valid_arrays(
        self, point_m: ArrayLike, force_n: ArrayLike, theta_u_rad: ArrayLike
    ) -> NDArray[np.bool_]:
        """Array twin of :meth:`linear_valid`."""
        u, f, th = np.broadcast_arrays(
            np.asarray(point_m, dtype=float),
            np.asarray(force_n, dtype=float),
            np.asarray(theta_u_rad, dtype=float),
        )
        L = self.length_m
        v = f * u * u * (3.0 * L - u) / (6.0 * self.flexural_rigidity_nm2 * L)
        lim = np.array(self.linear_limit).reshape(N_LIMIT_ATTITUDES, self.nu)
        with np.errstate(invalid="ignore"):
            x = (u - self.u0_m) / self.du_m
            ok = (x >= 0.0) & (x <= self.nu - 1) & np.isfinite(th) & np.isfinite(v)
            x = np.where(ok, x, 0.0)
            t = np.where(ok, np.mod(th, _TWO_PI), 0.0) * (N_LIMIT_ATTITUDES / _TWO_PI)
        i = np.minimum(x.astype(np.intp), self.nu - 2)
        m = t.astype(np.intp) % N_LIMIT_ATTITUDES
        m1 = (m + 1) % N_LIMIT_ATTITUDES
        low = np.minimum(
            np.minimum(lim[m, i], lim[m, i + 1]), np.minimum(lim[m1, i], lim[m1, i + 1])
        )
        with np.errstate(invalid="ignore"):
            return ok & (v <= low)


# --- building the table ------------------------------------------------------------------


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
    with np.errstate(divide="ignore", invalid="ignore"):
        fl = (m1 - m2) / x2
        u = m1 / fl
        v = fl * u * u * (3 * L - u) / (6 * ei * L)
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
    v_min = min_force_n * ug * ug * (3 * L - ug) / (6 * beam.flexural_rigidity_nm2 * L)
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
    "AMBIGUOUS",
    "BEYOND",
    "FORCE_TOLERANCE",
    "OK",
    "POINT_TOLERANCE_M",
    "LargeDeflectionTable",
    "build_table",
    "cache_directory",
    "clear_memory_cache",
    "large_deflection_table",
]
