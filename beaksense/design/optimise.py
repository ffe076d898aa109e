"""Choose a rod: x2, diameter, length and material that minimise the worst-case predicted
contact-point error over a grasp band, under constraints.

Design variables: the second gauge position x2, the rod diameter d (solid round), the
free length L and the material (:data:`beaksense.design.materials.MATERIALS`). For each
candidate the objective is the largest predicted 1σ of x_c over the requested band
[a_lo, a_hi] (:func:`beaksense.design.accuracy.point_variance_per_sample` with the
estimator's averaging), with the force of the grasp from the push model
(:class:`~beaksense.design.accuracy.PushForce`).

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
* geometry: x2 ≤ a_lo (the band lies in the grasp zone) and L ≥ a_hi.

The search is exhaustive on a grid (vectorised; ~10⁵ candidates in about a second): the
first contact mode's βL(λ) is tabulated once, since ω1 = (βL)² √(EI/ρ)/L² for every rod.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from beaksense.config import SensorConfig
from beaksense.design.accuracy import (
    NoiseLevels,
    PushForce,
    averaging_fraction,
    point_variance_per_sample,
)
from beaksense.design.assessment import CUTOFF_FACTOR, nyquist_rad_s
from beaksense.design.materials import MATERIALS, Material
from beaksense.errors import UsageError

if TYPE_CHECKING:
    from matplotlib.figure import Figure

_LAMBDA_TABLE_POINTS = 400
BAND_POINTS = 25


def _first_mode_table() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    from beaksense.model.modes import contact_mode_roots

    lam = np.linspace(0.01, 1.0, _LAMBDA_TABLE_POINTS)
    return lam, np.array([contact_mode_roots(x, 1)[0] ** 2 for x in lam])


def _section_modulus(cfg: SensorConfig) -> float:
    d = cfg.beam.diameter_m
    if cfg.beam.second_moment_m4 is not None or d is None:
        d = (64.0 * cfg.beam.second_moment / math.pi) ** 0.25
    return math.pi * d**3 / 32.0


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

    def config_toml(self, cfg: SensorConfig) -> str:
        """The ``[beam]``, ``[gauges]`` and ``[estimator]`` lines of this design."""
        m = MATERIALS[self.material]
        return "\n".join(
            [
                f"# {m.label}: worst predicted 1σ of x_c {self.worst_point_std_m * 1e3:.3g} mm",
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
        Every feasible candidate.
    best : Candidate or None
        Smallest worst-case error among the feasible ones.
    best_by_material : dict of str -> Candidate
    pareto : list of Candidate
        Feasible candidates no other beats in both mass and error, by mass.
    reference : Candidate
        The reference configuration evaluated the same way.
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
            "",
            f"{'material':>8} {'d [mm]':>7} {'L [mm]':>7} {'x2 [mm]':>8} {'mass [g]':>9} "
            f"{'worst σx [mm]':>13} {'ω1 range [rad/s]':>18} {'defl/L':>7}",
        ]

        def row(name: str, k: Candidate) -> str:
            return (
                f"{name:>8} {k.diameter_m * 1e3:7.2f} {k.length_m * 1e3:7.1f} "
                f"{k.x2_m * 1e3:8.2f} {k.mass_kg * 1e3:9.3g} {k.worst_point_std_m * 1e3:13.3g} "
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
            ratio = b.worst_point_std_m / self.reference.worst_point_std_m
            lines.append(
                f"best: {MATERIALS[b.material].label}, d = {b.diameter_m * 1e3:.2f} mm, "
                f"L = {b.length_m * 1e3:.1f} mm, x2 = {b.x2_m * 1e3:.2f} mm: worst 1σ "
                f"{b.worst_point_std_m * 1e3:.3g} mm ({ratio:.3g} × the reference's "
                f"{self.reference.worst_point_std_m * 1e3:.3g} mm)"
            )
        return "\n".join(lines)

    def figure(self) -> Figure:
        """Pareto plot: worst predicted 1σ of x_c against mass, every feasible candidate
        by material, the front and the reference."""
        from beaksense.extras import require

        Figure = require("matplotlib.figure", "the design figures").Figure

        fig = Figure(figsize=(7.0, 4.8))
        ax = fig.subplots()
        for name, m in MATERIALS.items():
            pts = [k for k in self.candidates if k.material == name]
            if pts:
                ax.scatter(
                    [k.mass_kg * 1e3 for k in pts],
                    [k.worst_point_std_m * 1e3 for k in pts],
                    s=4,
                    alpha=0.35,
                    label=m.label,
                )
        if self.pareto:
            ax.plot(
                [k.mass_kg * 1e3 for k in self.pareto],
                [k.worst_point_std_m * 1e3 for k in self.pareto],
                "k-",
                lw=1.2,
                label="Pareto front",
            )
        r = self.reference
        ax.plot(r.mass_kg * 1e3, r.worst_point_std_m * 1e3, "r*", ms=12, label="reference")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("beam mass [g]")
        ax.set_ylabel("worst predicted 1σ of x_c over the band [mm]")
        lo, hi = self.band_m
        ax.set_title(f"design candidates, band [{lo * 1e3:.0f}, {hi * 1e3:.0f}] mm", fontsize=9)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
        fig.tight_layout()
        return fig


def _evaluate(
    cfg: SensorConfig,
    noise_ref: NoiseLevels,
    z_ref: float,
    band: tuple[float, float],
    push: PushForce,
    mat_E: NDArray,
    mat_rho: NDArray,
    d: NDArray,
    L: NDArray,
    x2: NDArray,
    max_force_n: float | None,
    table: tuple[NDArray, NDArray],
) -> dict[str, NDArray]:
    """Vectorised figures of candidates (1-D arrays of equal length)."""
    g = cfg.environment.gravity_m_s2
    EI = mat_E * math.pi * d**4 / 64.0
    rho = mat_rho * math.pi * d**2 / 4.0
    mass = rho * L
    # moment noise scales with E Z (same strain noise)
    scale = mat_E * math.pi * d**3 / 32.0 / z_ref
    a = np.linspace(band[0], band[1], BAND_POINTS)[None, :]
    F = push.force_n(EI[:, None], a)
    # attitude noise: horizontal grasp, its first-order effect is zero
    gauges = NoiseLevels(noise_ref.gauge1_std_nm, noise_ref.gauge2_std_nm, 0.0)
    var = point_variance_per_sample(a, F, x2[:, None], L[:, None], (rho * g)[:, None], gauges)
    var = var * (scale**2)[:, None]
    worst = np.sqrt(np.max(var, axis=1) * averaging_fraction(cfg, cfg.estimator.method))
    # first contact mode over [x2, L]
    lam, beta2 = table
    freq_scale = np.sqrt(EI / rho) / L**2
    in_zone = lam[None, :] >= (x2 / L)[:, None] - 1e-12
    b = np.where(in_zone, beta2[None, :], np.nan)
    w_min = np.nanmin(b, axis=1) * freq_scale
    w_max = np.nanmax(b, axis=1) * freq_scale
    # tip deflection at the largest expected force, every point of the band
    Fd = F if max_force_n is None else np.full_like(F, max_force_n)
    Lc = L[:, None]
    tip = Fd * a * a * (3.0 * Lc - a) / (6.0 * EI[:, None]) - (rho * g)[:, None] * Lc**4 / (
        8.0 * EI[:, None]
    )
    defl = np.max(np.abs(tip) / Lc, axis=1)
    return {
        "mass": mass,
        "worst": worst,
        "w_min": w_min,
        "w_max": w_max,
        "defl": defl,
    }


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
) -> OptimisationResult:
    """Grid search over material × d × L × x2 (see the module docstring).

    Parameters
    ----------
    cfg : SensorConfig
        Reference: its sample period, estimator method and averaging, gravity, and the
        section the noise model belongs to.
    noise : NoiseLevels
        Per-sample noise on the reference section (scaled by E Z for each candidate).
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
        L is searched in [a_hi, factor · a_hi].

    Raises
    ------
    UsageError
        A band that is empty or non-positive, or an unknown material.
    """
    lo, hi = band_m
    if not (0 < lo < hi):
        raise UsageError(f"grasp band [{lo}, {hi}] m must have 0 < lo < hi")
    if not x2_min_m < lo:
        raise UsageError(f"the band must start beyond the smallest x2 = {x2_min_m} m")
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
    L_grid = np.linspace(hi, max_length_factor * hi, 11)
    x2_grid = np.linspace(x2_min_m, lo, 40)
    M, D, Lg, X2 = np.meshgrid(np.arange(len(names)), d_grid, L_grid, x2_grid, indexing="ij")
    M, D, Lg, X2 = (v.ravel() for v in (M, D, Lg, X2))
    mats: list[Material] = [MATERIALS[n] for n in names]
    E = np.array([m.youngs_modulus_pa for m in mats])[M]
    rho = np.array([m.density_kg_m3 for m in mats])[M]
    table = _first_mode_table()
    z_ref = cfg.beam.youngs_modulus_pa * _section_modulus(cfg)
    out = _evaluate(cfg, noise, z_ref, band_m, push, E, rho, D, Lg, X2, max_force_n, table)
    feasible = (
        (out["mass"] <= max_mass_kg)
        & (out["w_max"] < nyq)
        & (out["w_min"] / CUTOFF_FACTOR >= cutoff)
        & (out["defl"] <= 0.1)
    )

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
        )

    idx = np.nonzero(feasible)[0]
    cands = [candidate(int(i), True) for i in idx]
    best = min(cands, key=lambda k: k.worst_point_std_m) if cands else None
    by_mat: dict[str, Candidate] = {}
    for k in cands:
        if k.material not in by_mat or k.worst_point_std_m < by_mat[k.material].worst_point_std_m:
            by_mat[k.material] = k
    pareto: list[Candidate] = []
    for k in sorted(cands, key=lambda k: (k.mass_kg, k.worst_point_std_m)):
        if not pareto or k.worst_point_std_m < pareto[-1].worst_point_std_m:
            pareto.append(k)
    reference = _reference(
        cfg, noise, z_ref, band_m, push, max_force_n, table, nyq, cutoff, max_mass_kg
    )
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
        },
        tried=int(M.size),
    )


def _reference(cfg, noise, z_ref, band, push, max_force_n, table, nyq, cutoff, max_mass):
    """The reference configuration through the same evaluation (its own E, ρ and d)."""
    d = (64.0 * cfg.beam.second_moment / math.pi) ** 0.25
    E = np.array([cfg.beam.youngs_modulus_pa])
    rho_mat = np.array([cfg.linear_density_kg_m / (math.pi * d * d / 4.0)])
    out = _evaluate(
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
    )
    ok = bool(
        out["mass"][0] <= max_mass * (1 + 1e-9)
        and out["w_max"][0] < nyq
        and out["w_min"][0] / CUTOFF_FACTOR >= cutoff
        and out["defl"][0] <= 0.1
    )
    return Candidate(
        "reference",
        d,
        cfg.length_m,
        cfg.gauges.x2_m,
        float(out["mass"][0]),
        float(out["worst"][0]),
        float(out["w_min"][0]),
        float(out["w_max"][0]),
        float(out["defl"][0]),
        ok,
    )


__all__ = ["Candidate", "OptimisationResult", "optimise_design"]
