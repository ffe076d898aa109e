"""The validity map: where each estimator stays within 1 mm and 1 % of the exact statics.

Over contact point × load, the exact large-deflection statics
(:mod:`beaksense.model.elastica`) gives the moments that two noise-free gauges would read;
the linear estimator (eqs. 10–12, :class:`~beaksense.estimation.contact.ContactEstimator`)
and the large-deflection one (:mod:`beaksense.estimation.large_deflection`) turn them back
into a contact point and a force, and their errors against the exact (s_c, F) are mapped.
A point of the map is *valid* for an estimator when both errors are within
``POINT_TOLERANCE_M`` (1 mm) and ``FORCE_TOLERANCE`` (1 %). The estimators' own deflection
checks come from the same comparison, cached in the large-deflection table; this module
recomputes it on a finer grid, plots it and tabulates it (``beaksense validity``).

It also holds the quasi-static *push*: the clamp turns by Δθ past first contact while the
object stays a fixed point in space, so the beam slides over it and the contact's arc
length changes (:func:`quasi_static_push`, :func:`push_recording`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from beaksense.config import SensorConfig
from beaksense.errors import ModelError
from beaksense.estimation.contact import ContactEstimator
from beaksense.estimation.large_deflection import (
    FORCE_TOLERANCE,
    POINT_TOLERANCE_M,
    LargeDeflectionTable,
)
from beaksense.estimation.large_deflection_build import large_deflection_table
from beaksense.model.elastica import ElasticaBeam
from beaksense.recording import Recording

if TYPE_CHECKING:
    from matplotlib.figure import Figure

Array = NDArray[np.float64]
ESTIMATORS = ("linear", "elastica")


@dataclass(frozen=True)
class ValidityMap:
    """Errors of the estimators over contact point × tip deflection (one attitude).

    Attributes
    ----------
    contact_arc_m : ndarray (n,)
        Exact contact arc lengths s_c [m] (rows).
    load_fraction : ndarray (m,)
        Load scale: the linear tip deflection F s_c² (3L − s_c)/(6 EI) over L (columns).
    force_n, tip_deflection : ndarray (n, m)
        Exact normal force F [N] and exact tip deflection over L.
    point_error_m, force_error : dict of str to ndarray (n, m)
        Per estimator (``"linear"``, ``"elastica"``): estimated − exact contact point [m] and
        estimated / exact force − 1.
    theta_u_rad : float
        Attitude of the clamp.
    """

    contact_arc_m: Array
    load_fraction: Array
    force_n: Array
    tip_deflection: Array
    point_error_m: dict[str, Array]
    force_error: dict[str, Array]
    theta_u_rad: float

    def valid(self, estimator: str) -> NDArray[np.bool_]:
        """Where ``estimator`` stays within 1 mm and 1 %."""
        return (np.abs(self.point_error_m[estimator]) <= POINT_TOLERANCE_M) & (
            np.abs(self.force_error[estimator]) <= FORCE_TOLERANCE
        )

    def boundary(self, estimator: str, min_force_n: float = 0.0) -> Array:
        """Per contact point, the largest exact tip deflection / L up to which ``estimator``
        stays valid at every load from ``min_force_n`` up (0 if already invalid there)."""
        ok = self.valid(estimator) | (self.force_n < min_force_n)
        out = np.zeros(self.contact_arc_m.size)
        for i in range(out.size):
            miss = np.flatnonzero(~ok[i])
            j = (miss[0] if miss.size else ok.shape[1]) - 1
            out[i] = self.tip_deflection[i, j] if j >= 0 else 0.0
        return out

    def worst_errors(self, estimator: str, max_tip_deflection: float) -> tuple[float, float]:
        """(max |point error| [m], max |force error|) over the map up to a tip deflection
        (nan if no point of the map is that small)."""
        m = np.abs(self.tip_deflection) <= max_tip_deflection
        if not m.any():
            return math.nan, math.nan
        return (
            float(np.abs(self.point_error_m[estimator])[m].max()),
            float(np.abs(self.force_error[estimator])[m].max()),
        )


def validity_map(
    cfg: SensorConfig,
    theta_u_rad: float = 0.0,
    points: int = 45,
    loads: int = 41,
    max_load_fraction: float = 0.42,
) -> ValidityMap:
    """Compute the map over s_c ∈ [x2, L] (``points``) × linear tip deflection ∈
    (0, ``max_load_fraction``] (``loads``), noise-free, at attitude θu."""
    x2, L = cfg.grasp_zone_m
    beam = ElasticaBeam.from_config(cfg)
    table = large_deflection_table(cfg)
    sc = np.linspace(x2 + 1e-3, L, points)
    w = np.linspace(max_load_fraction / loads, max_load_fraction, loads)
    S, W = np.meshgrid(sc, w, indexing="ij")
    F = W * L * 6.0 * cfg.flexural_rigidity_nm2 / (S * S * (3 * L - S))
    sol = beam.solve(S, F, theta_u_rad)
    lin = ContactEstimator.from_config(cfg)
    th = np.full_like(S, theta_u_rad)
    u, f_lin, _ = lin.evaluate_arrays(sol.gamma1_nm, sol.gamma2_nm, th)
    p_ela, f_ela, _ = table.correct_arrays(u, f_lin, th)
    return ValidityMap(
        contact_arc_m=sc,
        load_fraction=w,
        force_n=F,
        tip_deflection=sol.tip_y_m / L,
        point_error_m={"linear": u - S, "elastica": p_ela - S},
        force_error={"linear": f_lin / F - 1.0, "elastica": f_ela / F - 1.0},
        theta_u_rad=theta_u_rad,
    )


def plot_validity(
    vm: ValidityMap, min_force_n: float = 0.0, table: LargeDeflectionTable | None = None
) -> Figure:
    """Four panels: |point error| [mm] and |force error| [%] of each estimator over contact
    point × tip deflection, with the 1 mm / 1 % contours and the validity boundary (and,
    given the ``table``, the linear estimator's cached check, in its own coordinates)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 8), constrained_layout=True)
    axes = fig.subplots(2, 2, sharex=True, sharey=True)
    x = np.repeat(vm.contact_arc_m[:, None] * 1e3, vm.load_fraction.size, axis=1)
    y = vm.tip_deflection * 100.0
    for row, name in enumerate(ESTIMATORS):
        panels = (
            (np.abs(vm.point_error_m[name]) * 1e3, POINT_TOLERANCE_M * 1e3, "mm", "contact point"),
            (np.abs(vm.force_error[name]) * 100.0, FORCE_TOLERANCE * 100.0, "%", "force"),
        )
        bound = vm.boundary(name, min_force_n) * 100.0
        for col, (err, level, unit, what) in enumerate(panels):
            ax = axes[row, col]
            mesh = ax.contourf(x, y, np.log10(np.maximum(err, 1e-6)), levels=24)
            ax.contour(x, y, err, levels=[level], colors="w", linewidths=1.5)
            ax.plot(vm.contact_arc_m * 1e3, bound, "r--", lw=1.2, label="valid below")
            if name == "linear" and table is not None:  # the pipeline's cached check
                grid = np.linspace(vm.contact_arc_m[0], vm.contact_arc_m[-1], 200)
                lim = [table.linear_limit_at(float(u), vm.theta_u_rad) for u in grid]
                ax.plot(grid * 1e3, np.array(lim) * 100, "k:", lw=1.2, label="pipeline's check")
            ax.set_title(f"{name}: |{what} error| (log10 {unit}); white: {level:g} {unit}")
            fig.colorbar(mesh, ax=ax)
            if row == 1:
                ax.set_xlabel("contact arc length s_c [mm]")
            if col == 0:
                ax.set_ylabel("tip deflection [% of L]")
            ax.legend(loc="upper right", fontsize=8)
    fig.suptitle(
        f"Validity map against the exact large-deflection statics (θu = "
        f"{math.degrees(vm.theta_u_rad):g}°): within 1 mm and 1 %"
    )
    return fig


def format_validity_tables(
    vm: ValidityMap,
    min_force_n: float = 0.0,
    deflections: tuple[float, ...] = (0.05, 0.1, 0.2, 0.3),
) -> str:
    """Markdown: the validity boundary per contact point and the worst errors by deflection."""
    lines = [
        f"# Validity map (θu = {math.degrees(vm.theta_u_rad):g}°, noise-free, exact statics)",
        "",
        "Largest tip deflection (% of L) up to which each estimator stays within 1 mm and 1 %"
        f" (forces from {min_force_n:g} N):",
        "",
        "| s_c (mm) | " + " | ".join(ESTIMATORS) + " |",
        "|---|" + "---|" * len(ESTIMATORS),
    ]
    bounds = {name: vm.boundary(name, min_force_n) for name in ESTIMATORS}
    step = max(1, vm.contact_arc_m.size // 12)
    for i in range(0, vm.contact_arc_m.size, step):
        cells = " | ".join(f"{bounds[n][i] * 100:.1f}" for n in ESTIMATORS)
        lines.append(f"| {vm.contact_arc_m[i] * 1e3:.1f} | {cells} |")
    lines += [
        "",
        "Worst errors over the grasp zone up to each tip deflection:",
        "",
        "| tip deflection ≤ | linear point (mm) | linear force (%) "
        "| elastica point (mm) | elastica force (%) |",
        "|---|---|---|---|---|",
    ]
    for d in deflections:
        lp, lf = vm.worst_errors("linear", d)
        ep, ef = vm.worst_errors("elastica", d)
        lines.append(
            f"| {d * 100:.0f} % | {lp * 1e3:.3f} | {lf * 100:.3f} | {ep * 1e3:.4f} | "
            f"{ef * 100:.4f} |"
        )
    return "\n".join(lines) + "\n"


# --- the quasi-static push ---------------------------------------------------------------


def quasi_static_push(
    cfg: SensorConfig,
    contact_point_m: float,
    push_rad: Array,
    theta_u0_rad: float = 0.0,
) -> tuple[Array, Array, Array, Array, Array]:
    """Exact statics while the clamp turns by Δθ (``push_rad``, ≥ 0, towards the object)
    past first contact, the object a fixed point in space.

    At first contact (Δθ = 0) the object touches the unloaded beam at arc length
    ``contact_point_m``; the clamp then turns down by Δθ (θu = θu0 − Δθ), so in the
    clamp's frame the object turns up by Δθ about the clamp. For each Δθ, Newton's method
    finds (s_c, F) whose contact position r(s_c) is the object's.

    Returns
    -------
    contact_arc_m, force_n, gamma1_nm, gamma2_nm, tip_deflection_m : ndarray
    """
    beam = ElasticaBeam.from_config(cfg)
    x2, L = cfg.grasp_zone_m
    if not (x2 < contact_point_m <= L):
        raise ModelError(f"push: the contact point must lie in (x2, L] = ({x2}, {L}] m")
    dth = np.asarray(push_rad, dtype=float)
    th = theta_u0_rad - dth
    first = beam.solve(contact_point_m, 0.0, theta_u0_rad)
    px0, py0 = float(first.contact_x_m), float(first.contact_y_m)
    c, s = np.cos(dth), np.sin(dth)
    px, py = c * px0 - s * py0, s * px0 + c * py0  # the object in the clamp's frame
    sc = np.full_like(dth, contact_point_m)
    f = 3.0 * cfg.flexural_rigidity_nm2 * dth / contact_point_m**2  # linear theory
    for _ in range(8):
        h_s, h_f = 1e-7 * L, 1e-7 * f + 1e-9
        sign = np.where(sc + h_s <= L, 1.0, -1.0)
        a = beam.solve(sc, f, th)
        b = beam.solve(sc + sign * h_s, f, th, a.tip_angle_rad)
        d = beam.solve(sc, f + h_f, th, a.tip_angle_rad)
        r1, r2 = a.contact_x_m - px, a.contact_y_m - py
        j11, j21 = (
            sign * (b.contact_x_m - a.contact_x_m) / h_s,
            sign * (b.contact_y_m - a.contact_y_m) / h_s,
        )
        j12, j22 = (d.contact_x_m - a.contact_x_m) / h_f, (d.contact_y_m - a.contact_y_m) / h_f
        det = j11 * j22 - j12 * j21
        sc = np.clip(sc - (j22 * r1 - j12 * r2) / det, x2, L)
        f = np.maximum(f - (j11 * r2 - j21 * r1) / det, 0.0)
    a = beam.solve(sc, f, th)
    miss = np.hypot(a.contact_x_m - px, a.contact_y_m - py)
    if not np.all(miss < 1e-9):
        raise ModelError(
            "push: no static contact found (the beam slides off the object's tip); "
            f"largest miss {miss.max():.3g} m"
        )
    return sc, f, a.gamma1_nm, a.gamma2_nm, a.tip_y_m


def push_recording(
    cfg: SensorConfig,
    contact_point_m: float,
    push_deg: float = 10.0,
    rest_s: float = 0.5,
    ramp_s: float = 0.5,
    hold_s: float = 1.0,
    theta_u0_rad: float = 0.0,
) -> tuple[Recording, Array, Array, Array]:
    """A noise-free recording of a slow push with a rigid servo, moments from the exact
    statics (quasi-static: the beam's inertia is left out, so the ramp should be slow).

    The beak rests touching the object for ``rest_s``, turns ``push_deg`` towards it over
    ``ramp_s`` (smooth, cosine ramp) and holds for ``hold_s``. Returns the recording and the
    exact contact arc length [m] and normal force [N] of every sample.
    """
    T = cfg.estimator.sample_period_s
    n = round((rest_s + ramp_s + hold_s) / T)
    t = np.arange(n) * T
    phase = np.clip((t - rest_s) / ramp_s, 0.0, 1.0)
    dth = math.radians(push_deg) * 0.5 * (1.0 - np.cos(math.pi * phase))
    sc, f, g1, g2, tip = quasi_static_push(cfg, contact_point_m, dth, theta_u0_rad)
    rec = Recording.from_arrays(
        t, g1, g2, theta_u0_rad - dth, source=f"push {push_deg:g} deg at {contact_point_m} m"
    )
    return rec, sc, f, tip


__all__ = [
    "ESTIMATORS",
    "ValidityMap",
    "format_validity_tables",
    "plot_validity",
    "push_recording",
    "quasi_static_push",
    "validity_map",
]
