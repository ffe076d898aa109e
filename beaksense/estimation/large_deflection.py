"""Contact point and force from the two moments with the exact large-deflection statics.

The linear estimator (eqs. 10–12) reads the gravity-free moments M1 = Γ1 + ρ g cos θu L²/2
and M2 = Γ2 + ρ g cos θu (L − x2)²/2 as F x_c and F (x_c − x2). On the elastica
(:mod:`beaksense.model.elastica`) this is only the first term: with the force normal to the
deformed beam, M(s) = F ∫_s^{s_c} cos(θ_c − θ) dσ, and the weight's lever arms change with
the shape. This module inverts the exact statics,

    (M1, M2, θu)  →  (s_c, F)        s_c the contact's arc length, F the normal force,

through a table built once per sensor (by :mod:`beaksense.estimation.large_deflection_build`).
Its coordinates are those of the linear estimate, u = x_c,e (eq. 12) and
v = F_c,e u² (3L − u) / (6 EI L) (the linear tip deflection as a fraction of L), on a
regular grid: at every node the exact (s_c, F) is found by Newton's method on the forward
map, and the table stores the corrections δ = s_c − u and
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
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from beaksense.estimation.linear_deflection import tip_deflection_fraction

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
    # per node, set per instance by __post_init__ (ClassVar: not a dataclass field)
    _rows: ClassVar[tuple[tuple[float, ...], ...]]

    def __post_init__(self) -> None:
        # per node: the five δ harmonics, then the five ρ harmonics (the per-sample path)
        rows = tuple(zip(*self.point_harmonics, *self.force_harmonics, strict=True))
        object.__setattr__(self, "_rows", rows)

    @property
    def max_deflection(self) -> float:
        """Largest v in the table (linear tip deflection / L)."""
        return self.dv * (self.nv - 1)

    def deflection_fraction(self, point_m: float, force_n: float) -> float:
        """v = F u² (3L − u) / (6 EI L): the linear tip deflection of (u, F) over L
        (:func:`tip_deflection_fraction`)."""
        return tip_deflection_fraction(force_n, point_m, self.length_m, self.flexural_rigidity_nm2)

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
        v = tip_deflection_fraction(force_n, point_m, self.length_m, self.flexural_rigidity_nm2)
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
            force (the default, any value ≤ 0 or nan); for the direction of the mean of
            many samples' moments, Σ w F / Σ w over them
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
        # (the cell lookup written out: this is the per-sample path; correct_arrays is
        # its array twin)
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
        v = tip_deflection_fraction(f, u, self.length_m, self.flexural_rigidity_nm2)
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
            v = tip_deflection_fraction(f, uu, L, self.flexural_rigidity_nm2)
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
        v = tip_deflection_fraction(f, u, self.length_m, self.flexural_rigidity_nm2)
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


__all__ = [
    "AMBIGUOUS",
    "BEYOND",
    "FORCE_TOLERANCE",
    "OK",
    "POINT_TOLERANCE_M",
    "LargeDeflectionTable",
    "tip_deflection_fraction",
]
