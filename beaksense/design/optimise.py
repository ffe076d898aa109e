"""Choose a rod: x2, diameter, length and material that minimise the worst-case predicted
total contact-point error over a grasp band, under constraints.

Design variables: the second gauge position x2, the rod diameter d (solid round), the
free length L and the material (:data:`beaksense.design.materials.MATERIALS`). For each
candidate the objective is the largest predicted total error of x_c over the requested
band [a_lo, a_hi], √(b² + σ²): b the estimator's systematic error from its statics
(:func:`beaksense.design.accuracy.predicted_bias`: the linear statics' error against the
exact large-deflection statics with ``statics = "linear"``, and inside the linear region
with ``"auto"``; none with ``"elastica"``) and σ the settled estimate's 1σ as
``beaksense design`` predicts it (:func:`beaksense.design.accuracy.point_variance`, the
estimator's averaging and the offsets its auto-zero learned over ``free_motion_s``), with
the force of the grasp from the push model (:class:`~beaksense.design.accuracy.PushForce`).

**Two stages.** The whole grid is screened with the closed forms vectorised: σ with the
offsets' white share (the gauges' noise, Σ h² σ²) and b from a dimensionless table of the
linear statics' error (the elastica without weight; the screen and the exact evaluation
are in :mod:`beaksense.design.screen`). The best :data:`EXACT_CANDIDATES` of the screen,
the best :data:`EXACT_PER_MATERIAL` of each material and the screen's Pareto front are
then evaluated exactly, each as its own sensor configuration: the offsets' covariance
through its free-motion model (the IMU's noise,
:func:`~beaksense.design.accuracy.auto_zero_offset_covariance`) and its bias from the
exact statics. The best design, the best per material and the Pareto front are taken
from these exact figures.

**Gauge noise on another rod.** The same gauges and amplifier have the same *strain*
noise. The moment noise of a section is then σ_M = σ_ε E Z with Z = π d³/32 (surface
strain ε = M/(E Z)), so the noise model, given in N·m for the reference configuration,
is scaled by (E Z)/(E Z)_ref: a stiffer rod gives more force but also more moment noise.

**Constraints** (a candidate failing any is infeasible):

* mass ρ_mat π d²/4 · L ≤ ``max_mass_kg``;
* no aliasing: the first contact mode over the grasp zone [x2, L] stays below the
  Nyquist frequency π/T;
* the cut-off: ω1,min/7 ≥ ``min_cutoff_rad_s`` (the recommended filter is at least as fast
  as required);
* deflection: at the largest expected force (the push force, or ``max_force_n``) the tip
  deflects at most 10 % of L at every contact point of the band (the estimator's
  validity check);
* geometry: x2 ≤ a_lo − t and L ≥ a_hi + t, t = ``grasp_zone_tolerance_m``: the band
  lies in the grasp zone with the estimator's allowance (a contact within t of x2 reads as
  x2, never valid; one at the very tip of a frictionless rod slides off it).

The screen is exhaustive on a grid (vectorised; ~10⁵ candidates in about a second): the
first contact mode's βL(λ) is tabulated once, since ω1 = (βL)² √(EI/ρ)/L² for every rod.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from beaksense.config import SensorConfig
from beaksense.design.accuracy import NoiseLevels, PushForce
from beaksense.design.assessment import CUTOFF_FACTOR, nyquist_rad_s
from beaksense.design.materials import MATERIALS, Material
from beaksense.design.screen import (
    BAND_POINTS,
    exact_figures,
    first_mode_table,
    screen_figures,
    section_modulus,
    section_scale,
)
from beaksense.errors import UsageError
from beaksense.extras import require

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: Candidates of the screen evaluated exactly: the best overall and per material.
EXACT_CANDIDATES = 24
EXACT_PER_MATERIAL = 4
#: Total errors within this fraction of each other count as equal (far below the
#: prediction's own accuracy): among them the lightest design wins.
TIE_FRACTION = 0.01


@dataclass(frozen=True)
class Candidate:
    """One rod design with its figures (SI units)."""

    material: str
    diameter_m: float
    length_m: float
    x2_m: float
    mass_kg: float
    worst_point_std_m: float
    omega1_min_rad_s: float
    omega1_max_rad_s: float
    max_tip_deflection_fraction: float
    feasible: bool
    worst_bias_m: float = 0.0
    worst_total_error_m: float = math.nan
    exact: bool = False

    def config(self, cfg: SensorConfig) -> SensorConfig:
        """The candidate as a sensor configuration: ``cfg`` with its rod and x2."""
        m = MATERIALS[self.material]
        return cfg.with_values(
            beam__length_m=self.length_m,
            beam__diameter_m=self.diameter_m,
            beam__second_moment_m4=None,
            beam__youngs_modulus_pa=m.youngs_modulus_pa,
            beam__mass_kg=self.mass_kg,
            beam__linear_density_kg_m=None,
            gauges__x2_m=self.x2_m,
        )

    def config_toml(self, cfg: SensorConfig) -> str:
        """The ``[beam]``, ``[gauges]`` and ``[estimator]`` lines of this design."""
        m = MATERIALS[self.material]
        return "\n".join(
            [
                f"# {m.label}: worst predicted total error of x_c "
                f"{self.worst_total_error_m * 1e3:.3g} mm (1σ "
                f"{self.worst_point_std_m * 1e3:.3g} mm, bias {self.worst_bias_m * 1e3:.3g} mm)",
                "[beam]",
                f"length_m = {self.length_m:.4g}",
                f"diameter_m = {self.diameter_m:.4g}",
                f"youngs_modulus_pa = {m.youngs_modulus_pa:.4g}",
                f"mass_kg = {self.mass_kg:.4g}   # weigh the rod and replace",
                "",
                "[gauges]",
                f"x2_m = {self.x2_m:.4g}",
                "",
                "[estimator]",
                f"sample_period_s = {cfg.estimator.sample_period_s:g}",
                f"cutoff_rad_s = {self.omega1_min_rad_s / CUTOFF_FACTOR:.4g}",
            ]
        )


@dataclass
class OptimisationResult:
    """All candidates of the grid, the best one and the Pareto front (error vs mass).

    Attributes
    ----------
    candidates : list of Candidate
        Every feasible candidate (with the screen's figures, or the exact ones where it
        was evaluated exactly: ``Candidate.exact``).
    best : Candidate or None
        Smallest worst-case total error among the exactly evaluated feasible ones.
    best_by_material : dict of str -> Candidate
    pareto : list of Candidate
        Exactly evaluated candidates no other beats in both mass and total error, by mass.
    reference : Candidate
        The reference configuration evaluated the same way (exactly).
    band_m : tuple of float
    constraints : dict
    tried : int
        Candidates on the grid.
    """

    candidates: list[Candidate]
    best: Candidate | None
    best_by_material: dict[str, Candidate]
    pareto: list[Candidate]
    reference: Candidate
    band_m: tuple[float, float]
    constraints: dict[str, Any] = field(default_factory=dict)
    tried: int = 0

    def format(self) -> str:
        """Table of the best design per material, the overall best and the reference."""
        lo, hi = self.band_m
        c = self.constraints
        lines = [
            f"# beaksense optimise: band [{lo * 1e3:.1f}, {hi * 1e3:.1f}] mm, "
            f"{self.tried} candidates, {len(self.candidates)} feasible",
            f"constraints: mass ≤ {c['max_mass_kg'] * 1e3:.3g} g, ω1,max < Nyquist "
            f"{c['nyquist_rad_s']:.0f} rad/s, ω1,min/{CUTOFF_FACTOR:g} ≥ "
            f"{c['min_cutoff_rad_s']:g} rad/s, tip deflection ≤ 10 % L at "
            f"{c['force_label']}; push {c['push_deg']:g}°, k_s = {c['servo']:g} N·m/rad",
            f"objective: the worst total error √(bias² + σ²) of x_c over the band (statics "
            f"{c['statics']!r}, offsets auto-zeroed over {c['free_motion_label']})",
            "",
            f"{'material':>8} {'d [mm]':>7} {'L [mm]':>7} {'x2 [mm]':>8} {'mass [g]':>9} "
            f"{'total [mm]':>10} {'σx [mm]':>8} {'bias [mm]':>9} {'ω1 range [rad/s]':>18} "
            f"{'defl/L':>7}",
        ]

        def row(name: str, k: Candidate) -> str:
            return (
                f"{name:>8} {k.diameter_m * 1e3:7.2f} {k.length_m * 1e3:7.1f} "
                f"{k.x2_m * 1e3:8.2f} {k.mass_kg * 1e3:9.3g} {k.worst_total_error_m * 1e3:10.3g} "
                f"{k.worst_point_std_m * 1e3:8.3g} {k.worst_bias_m * 1e3:9.3g} "
                f"{k.omega1_min_rad_s:8.0f}–{k.omega1_max_rad_s:<9.0f} "
                f"{k.max_tip_deflection_fraction:7.3f}"
            )

        for name in MATERIALS:
            if name in self.best_by_material:
                lines.append(row(name, self.best_by_material[name]))
            else:
                lines.append(f"{name:>8}   (no feasible design)")
        lines.append(row("ref", self.reference) + ("" if self.reference.feasible else "  ✗"))
        lines.append("")
        if self.best is None:
            lines.append("no feasible design: relax the constraints")
        else:
            b = self.best
            ratio = b.worst_total_error_m / self.reference.worst_total_error_m
            lines.append(
                f"best: {MATERIALS[b.material].label}, d = {b.diameter_m * 1e3:.2f} mm, "
                f"L = {b.length_m * 1e3:.1f} mm, x2 = {b.x2_m * 1e3:.2f} mm: worst total "
                f"error {b.worst_total_error_m * 1e3:.3g} mm ({ratio:.3g} × the reference's "
                f"{self.reference.worst_total_error_m * 1e3:.3g} mm)"
            )
        return "\n".join(lines)

    def figure(self) -> Figure:
        """Pareto plot: worst predicted total error of x_c against mass, every feasible
        candidate by material, the front and the reference."""

        Figure = require("matplotlib.figure", "the design figures").Figure

        fig = Figure(figsize=(7.0, 4.8))
        ax = fig.subplots()
        for name, m in MATERIALS.items():
            pts = [k for k in self.candidates if k.material == name]
            if pts:
                ax.scatter(
                    [k.mass_kg * 1e3 for k in pts],
                    [k.worst_total_error_m * 1e3 for k in pts],
                    s=4,
                    alpha=0.35,
                    label=m.label,
                )
        if self.pareto:
            ax.plot(
                [k.mass_kg * 1e3 for k in self.pareto],
                [k.worst_total_error_m * 1e3 for k in self.pareto],
                "k-",
                lw=1.2,
                label="Pareto front",
            )
        r = self.reference
        ax.plot(r.mass_kg * 1e3, r.worst_total_error_m * 1e3, "r*", ms=12, label="reference")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("beam mass [g]")
        ax.set_ylabel("worst predicted total error of x_c over the band [mm]")
        lo, hi = self.band_m
        ax.set_title(f"design candidates, band [{lo * 1e3:.0f}, {hi * 1e3:.0f}] mm", fontsize=9)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
        fig.tight_layout()
        return fig


def optimise_design(
    cfg: SensorConfig,
    noise: NoiseLevels,
    band_m: tuple[float, float],
    *,
    max_mass_kg: float,
    min_cutoff_rad_s: float | None = None,
    push: PushForce | None = None,
    max_force_n: float | None = None,
    materials: tuple[str, ...] | None = None,
    diameters_m: NDArray | None = None,
    x2_min_m: float = 0.01,
    max_length_factor: float = 1.5,
    free_motion_s: float | None = 1.0,
) -> OptimisationResult:
    """Grid search over material × d × L × x2 (see the module docstring).

    Parameters
    ----------
    cfg : SensorConfig
        Reference: its sample period, estimator (method, statics, averaging, servo model),
        gravity, and the section the noise model belongs to.
    noise : NoiseLevels
        Per-sample noise on the reference section (gauges scaled by E Z for each candidate).
    band_m : (float, float)
        Requested grasp band [a_lo, a_hi] [m].
    max_mass_kg : float
        Largest beam mass.
    min_cutoff_rad_s : float, optional
        Smallest acceptable recommended cut-off (default the reference's ``cutoff_rad_s``).
    push : PushForce, optional
        Force model (default 10°, k_s = 0.6 N·m/rad).
    max_force_n : float, optional
        Largest expected force for the deflection check (default the push force).
    materials : tuple of str, optional
        Material keys (default all).
    diameters_m : array, optional
        Diameter grid (default 0.5–8 mm, 48 log-spaced).
    x2_min_m : float
        Smallest x2 (room for the base gauge and the hub).
    max_length_factor : float
        L is searched in [a_hi + t, factor · a_hi] (t = ``grasp_zone_tolerance_m``).
    free_motion_s : float or None
        Free motion before a grasp, for the auto-zero's offsets (as ``beaksense design
        --free-motion-s``; None: a long one).

    Raises
    ------
    UsageError
        A band that is empty or non-positive, or an unknown material.
    """
    lo, hi = band_m
    if not (0 < lo < hi):
        raise UsageError(f"grasp band [{lo}, {hi}] m must have 0 < lo < hi")
    if not x2_min_m < lo - cfg.estimator.grasp_zone_tolerance_m:
        raise UsageError(
            f"the band must start beyond the smallest x2 = {x2_min_m} m plus the grasp "
            f"zone's tolerance {cfg.estimator.grasp_zone_tolerance_m} m"
        )
    if not max_mass_kg > 0:
        raise UsageError("max_mass_kg must be > 0")
    push = push or PushForce()
    names = materials or tuple(MATERIALS)
    for n in names:
        if n not in MATERIALS:
            raise UsageError(f"unknown material {n!r} (known: {', '.join(MATERIALS)})")
    cutoff = cfg.estimator.cutoff_rad_s if min_cutoff_rad_s is None else min_cutoff_rad_s
    nyq = nyquist_rad_s(cfg.estimator.sample_period_s)
    d_grid = np.geomspace(0.5e-3, 8e-3, 48) if diameters_m is None else np.asarray(diameters_m)
    # the band inside the grasp zone by the estimator's allowance: a contact closer to x2
    # reads as x2 (never valid), and one at the very tip slides off a frictionless rod
    tol = cfg.estimator.grasp_zone_tolerance_m
    L_grid = np.linspace(hi + tol, max(max_length_factor * hi, hi + tol), 11)
    x2_grid = np.linspace(x2_min_m, lo - tol, 40)
    M, D, Lg, X2 = np.meshgrid(np.arange(len(names)), d_grid, L_grid, x2_grid, indexing="ij")
    M, D, Lg, X2 = (v.ravel() for v in (M, D, Lg, X2))
    mats: list[Material] = [MATERIALS[n] for n in names]
    E = np.array([m.youngs_modulus_pa for m in mats])[M]
    rho = np.array([m.density_kg_m3 for m in mats])[M]
    table = first_mode_table()
    z_ref = cfg.beam.youngs_modulus_pa * section_modulus(cfg)

    def feasible_rows(mass: NDArray, w_min: NDArray, w_max: NDArray, defl: NDArray) -> NDArray:
        return (
            (mass <= max_mass_kg)
            & (w_max < nyq)
            & (w_min / CUTOFF_FACTOR >= cutoff)
            & (defl <= 0.1)
        )

    out = screen_figures(
        cfg,
        noise,
        z_ref,
        band_m,
        push,
        E,
        rho,
        D,
        Lg,
        X2,
        max_force_n,
        table,
        free_motion_s,
        bias_rows=feasible_rows,
    )
    feasible = feasible_rows(out["mass"], out["w_min"], out["w_max"], out["defl"])

    def candidate(i: int, ok: bool) -> Candidate:
        return Candidate(
            names[int(M[i])],
            float(D[i]),
            float(Lg[i]),
            float(X2[i]),
            float(out["mass"][i]),
            float(out["worst"][i]),
            float(out["w_min"][i]),
            float(out["w_max"][i]),
            float(out["defl"][i]),
            ok,
            worst_bias_m=float(out["bias"][i]),
            worst_total_error_m=float(out["total"][i]),
        )

    idx = np.nonzero(feasible)[0]
    cands = [candidate(int(i), True) for i in idx]

    def exact(k: Candidate) -> Candidate:
        total, sigma, bias = exact_figures(cfg, k.config(cfg), noise, band_m, push, free_motion_s)
        return replace(
            k,
            worst_total_error_m=total,
            worst_point_std_m=sigma,
            worst_bias_m=bias,
            exact=True,
        )

    # the screen's best, per material and its Pareto front, evaluated exactly
    chosen = set(
        sorted(range(len(cands)), key=lambda j: cands[j].worst_total_error_m)[:EXACT_CANDIDATES]
    )
    for name in names:
        own = [j for j, k in enumerate(cands) if k.material == name]
        chosen.update(sorted(own, key=lambda j: cands[j].worst_total_error_m)[:EXACT_PER_MATERIAL])
    chosen.update(_pareto_indices(cands))
    for j in chosen:
        cands[j] = exact(cands[j])
    evaluated = [cands[j] for j in sorted(chosen)]
    best = _lightest_best(evaluated)
    by_mat: dict[str, Candidate] = {}
    for name in names:
        lightest = _lightest_best([k for k in evaluated if k.material == name])
        if lightest is not None:
            by_mat[name] = lightest
    pareto = [evaluated[j] for j in _pareto_indices(evaluated)]
    pareto.sort(key=lambda k: k.mass_kg)
    reference = _reference(
        cfg,
        noise,
        z_ref,
        band_m,
        push,
        max_force_n,
        table,
        nyq,
        cutoff,
        max_mass_kg,
        free_motion_s,
    )
    statics = "linear" if cfg.estimator.method == "paper" else cfg.estimator.statics
    return OptimisationResult(
        cands,
        best,
        by_mat,
        pareto,
        reference,
        band_m,
        {
            "max_mass_kg": max_mass_kg,
            "nyquist_rad_s": nyq,
            "min_cutoff_rad_s": cutoff,
            "force_label": "the push force" if max_force_n is None else f"{max_force_n:g} N",
            "push_deg": math.degrees(push.push_rad),
            "servo": push.servo_stiffness_nm_rad,
            "statics": statics,
            "free_motion_label": (
                "a long free motion" if free_motion_s is None else f"{free_motion_s:g} s"
            ),
        },
        tried=int(M.size),
    )


def _lightest_best(cands: list[Candidate]) -> Candidate | None:
    """The smallest total error, the lightest design among those within
    :data:`TIE_FRACTION` of it."""
    if not cands:
        return None
    smallest = min(k.worst_total_error_m for k in cands)
    close = [k for k in cands if k.worst_total_error_m <= smallest * (1.0 + TIE_FRACTION)]
    return min(close, key=lambda k: (k.mass_kg, k.worst_total_error_m))


def _pareto_indices(cands: list[Candidate]) -> list[int]:
    """Indices of the candidates no other beats in both mass and total error (by more than
    :data:`TIE_FRACTION`), by mass."""
    order = sorted(
        range(len(cands)), key=lambda j: (cands[j].mass_kg, cands[j].worst_total_error_m)
    )
    out: list[int] = []
    for j in order:
        last = cands[out[-1]].worst_total_error_m if out else math.inf
        if cands[j].worst_total_error_m < last * (1.0 - TIE_FRACTION):
            out.append(j)
    return out


def _reference(
    cfg, noise, z_ref, band, push, max_force_n, table, nyq, cutoff, max_mass, free_motion_s
):
    """The reference configuration through the same evaluation (its own E, ρ and d), with
    the exact figures."""
    d = (64.0 * cfg.beam.second_moment / math.pi) ** 0.25
    E = np.array([cfg.beam.youngs_modulus_pa])
    rho_mat = np.array([cfg.linear_density_kg_m / (math.pi * d * d / 4.0)])
    out = screen_figures(
        cfg,
        noise,
        z_ref,
        band,
        push,
        E,
        rho_mat,
        np.array([d]),
        np.array([cfg.length_m]),
        np.array([cfg.gauges.x2_m]),
        max_force_n,
        table,
        free_motion_s,
    )
    ok = bool(
        out["mass"][0] <= max_mass * (1 + 1e-9)
        and out["w_max"][0] < nyq
        and out["w_min"][0] / CUTOFF_FACTOR >= cutoff
        and out["defl"][0] <= 0.1
    )
    total, sigma, bias = exact_figures(cfg, cfg, noise, band, push, free_motion_s)
    return Candidate(
        "reference",
        d,
        cfg.length_m,
        cfg.gauges.x2_m,
        float(out["mass"][0]),
        sigma,
        float(out["w_min"][0]),
        float(out["w_max"][0]),
        float(out["defl"][0]),
        ok,
        worst_bias_m=bias,
        worst_total_error_m=total,
        exact=True,
    )


__all__ = [
    "BAND_POINTS",
    "Candidate",
    "OptimisationResult",
    "exact_figures",
    "optimise_design",
    "section_scale",
]
