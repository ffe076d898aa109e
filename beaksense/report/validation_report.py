"""The validation's results written out: the summary per split and method, the Markdown
tables and report, the JSON of every outcome and the figure (``beaksense validate``).

The outcomes are those of :func:`beaksense.report.validation.run_validation`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from beaksense.report.validation import (
    DETECTABLE_SIGMAS,
    DETECTABLE_WINDOW_S,
    FORCE_BAND_FRACTION,
    FORCE_BAND_N,
    METHODS,
    MIN_FORCE_N,
    POINT_BAND_M,
    RESIDUAL_OFFSET_NM,
    FreeOutcome,
    GraspOutcome,
    StaticsComparison,
    ValidationSet,
    gauge_noise_nm,
)


def statics_table(rows: Sequence[StaticsComparison], small: float = 0.05) -> str:
    """Markdown: the grasps whose tip deflects at most ``small`` of L."""
    lines = [
        f"Grasps with a tip deflection ≤ {100 * small:g} % of L, noise-free: the settled "
        "point's error with each statics and their difference.",
        "",
        "| record | attitude [°] | tip [% of L] | elastica \\|x err\\| [mm] | linear \\|x err\\| "
        "[mm] | \\|elastica − linear\\| [mm] | elastica / linear \\|F err\\| [%] |",
        "|" + "---|" * 7,
    ]
    for c in rows:
        if not (c.tip_deflection_fraction <= small) or not math.isfinite(c.difference_m):
            continue
        lines.append(
            f"| {c.record} | {c.attitude_deg:.0f} | {100 * c.tip_deflection_fraction:.2f} "
            f"| {_mm(abs(c.elastica_point_error_m))} | {_mm(abs(c.linear_point_error_m))} "
            f"| {_mm(c.difference_m)} | {_pct(abs(c.elastica_force_error))} / "
            f"{_pct(abs(c.linear_force_error))} |"
        )
    return "\n".join(lines) + "\n"


# --- summaries, tables, figure ------------------------------------------------------------------


def _finite(values: Iterable[float]) -> NDArray[np.float64]:
    x = np.asarray(list(values), dtype=float)
    return x[np.isfinite(x)]


def summarise(
    grasps: Sequence[GraspOutcome], free: Sequence[FreeOutcome], split: str, method: str, noise: str
) -> dict[str, Any]:
    """The figures of one split, method and noise (plain numbers; nan where none)."""
    g = [o for o in grasps if o.split == split and o.method == method and o.noise == noise]
    f = [o for o in free if o.split == split and o.method == method and o.noise == noise]
    must = [o for o in g if o.must_detect]
    delays = _finite(o.delay_s for o in must if not o.missed)
    seen_delays = _finite(o.seen_delay_s for o in must if not o.missed)
    pz = [o.point_zone_s for o in must]
    fz = [o.force_zone_s for o in must]
    xe = _finite(abs(o.settled_point_error_m) for o in g)
    fe = _finite(abs(o.settled_force_relative_error) for o in g)
    pc = [o.point_covered for o in g if o.point_covered is not None]
    fc = [o.force_covered for o in g if o.force_covered is not None]

    def stat(x: NDArray[np.float64], fn: Callable[..., Any]) -> float:
        return float(fn(x)) if x.size else math.nan

    def worst(values: list[float]) -> float:
        x = np.asarray(values, dtype=float)
        return math.inf if np.any(np.isnan(x)) else (float(x.max()) if x.size else math.nan)

    return {
        "split": split,
        "method": method,
        "noise": noise,
        "grasp_runs": len(g),
        "must_detect": len(must),
        "missed": sum(o.missed for o in must),
        "delay_median_s": stat(delays, np.median),
        "delay_max_s": stat(delays, np.max),
        "seen_delay_median_s": stat(seen_delays, np.median),
        "seen_delay_max_s": stat(seen_delays, np.max),
        "false_alarms_grasps": sum(o.false_alarms for o in g),
        "free_runs": len(f),
        "free_hours": sum(o.duration_s for o in f) / 3600.0,
        "false_alarms_free": sum(o.false_alarms for o in f),
        "point_zone_max_s": worst(pz),
        "force_zone_max_s": worst(fz),
        "point_zone_missing": int(np.sum(~np.isfinite(np.asarray(pz, dtype=float)))),
        "force_zone_missing": int(np.sum(~np.isfinite(np.asarray(fz, dtype=float)))),
        "settled_point_error_max_m": stat(xe, np.max),
        "settled_force_error_max": stat(fe, np.max),
        "point_coverage": float(np.mean(pc)) if pc else math.nan,
        "force_coverage": float(np.mean(fc)) if fc else math.nan,
        "extra_events": sum(max(0, o.events_in_contact - 1) for o in g),
    }


def _ms(x: float) -> str:
    return "–" if not math.isfinite(x) else f"{1e3 * x:.0f}"


def _mm(x: float) -> str:
    return "–" if not math.isfinite(x) else f"{1e3 * x:.2f}"


def _pct(x: float) -> str:
    return "–" if not math.isfinite(x) else f"{100 * x:.1f}"


def summary_table(rows: Sequence[dict[str, Any]]) -> str:
    """The summaries as a Markdown table."""
    head = (
        "| split | method | noise | missed / must | delay median / max [ms] | delay after "
        "gauge-seen median / max [ms] | false alarms "
        "grasps / free (h) | point zone max [ms] | force zone max [ms] | settled max "
        "\\|x\\| [mm] / \\|F\\| [%] | 2σ coverage x / F [%] | extra events |"
    )
    lines = [head, "|" + "---|" * 12]
    for r in rows:
        fz = (
            _ms(r["force_zone_max_s"])
            if math.isfinite(r["force_zone_max_s"])
            else (f"never in {r['force_zone_missing']}" if r["force_zone_missing"] else "–")
        )
        pz = (
            _ms(r["point_zone_max_s"])
            if math.isfinite(r["point_zone_max_s"])
            else (f"never in {r['point_zone_missing']}" if r["point_zone_missing"] else "–")
        )
        lines.append(
            f"| {r['split']} | {r['method']} | {r['noise']} | {r['missed']} / {r['must_detect']} "
            f"| {_ms(r['delay_median_s'])} / {_ms(r['delay_max_s'])} "
            f"| {_ms(r['seen_delay_median_s'])} / {_ms(r['seen_delay_max_s'])} "
            f"| {r['false_alarms_grasps']} / {r['false_alarms_free']} ({r['free_hours']:.2f} h) "
            f"| {pz} | {fz} | {_mm(r['settled_point_error_max_m'])} / "
            f"{_pct(r['settled_force_error_max'])} | {_pct(r['point_coverage'])} / "
            f"{_pct(r['force_coverage'])} | {r['extra_events']} |"
        )
    return "\n".join(lines) + "\n"


def record_table(grasps: Sequence[GraspOutcome], noise: str) -> str:
    """Per grasp (seeds pooled: worst over seeds), both methods side by side."""
    by: dict[tuple[str, str], list[GraspOutcome]] = {}
    order: list[str] = []
    for o in grasps:
        if o.noise != noise:
            continue
        by.setdefault((o.record, o.method), []).append(o)
        if o.record not in order:
            order.append(o.record)
    lines = [
        "| record | split | detectable / gauge-seen [s] | delay b / p [ms] | delay after "
        "gauge-seen b / p [ms] | point zone b / p [ms] | "
        "force zone b / p [ms] | settled \\|x\\| b / p [mm] | settled \\|F\\| b / p [%] "
        "| σx / σF b | covered x / F b |",
        "|" + "---|" * 11,
    ]

    def worst(xs: list[float]) -> float:
        x = np.asarray(xs, dtype=float)
        if x.size == 0:
            return math.nan
        return math.inf if np.any(np.isnan(x)) else float(np.max(np.abs(x)))

    for name in order:
        b = by.get((name, "beaksense"), [])
        p = by.get((name, "paper"), [])
        ref = (b or p)[0]
        cov_x = sum(bool(o.point_covered) for o in b)
        cov_f = sum(bool(o.force_covered) for o in b)

        def cell(xs: list[GraspOutcome], attr: str, fmt: Callable[[float], str]) -> str:
            v = worst([getattr(o, attr) for o in xs])
            return (
                "missed"
                if math.isinf(v) and attr in ("delay_s", "seen_delay_s")
                else ("never" if math.isinf(v) else fmt(v))
            )

        lines.append(
            f"| {name} | {ref.split} | {ref.detectable_s:.3f} / {ref.seen_s:.3f} "
            f"| {cell(b, 'delay_s', _ms)} / {cell(p, 'delay_s', _ms)} "
            f"| {cell(b, 'seen_delay_s', _ms)} / {cell(p, 'seen_delay_s', _ms)} "
            f"| {cell(b, 'point_zone_s', _ms)} / {cell(p, 'point_zone_s', _ms)} "
            f"| {cell(b, 'force_zone_s', _ms)} / {cell(p, 'force_zone_s', _ms)} "
            f"| {cell(b, 'settled_point_error_m', _mm)} / {cell(p, 'settled_point_error_m', _mm)} "
            f"| {cell(b, 'settled_force_relative_error', _pct)} / "
            f"{cell(p, 'settled_force_relative_error', _pct)} "
            f"| {_mm(np.nanmax([o.point_std_m for o in b]) if b else math.nan)} / "
            f"{np.nanmax([o.force_std_n for o in b]) if b else math.nan:.4f} "
            f"| {cov_x}/{len(b)} · {cov_f}/{len(b)} |"
        )
    return "\n".join(lines) + "\n"


def _shown(path: Path) -> str:
    """``path`` relative to the working directory where it lies below it."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def report_markdown(
    vset: ValidationSet,
    grasps: Sequence[GraspOutcome],
    free: Sequence[FreeOutcome],
    command: str,
    statics: Sequence[StaticsComparison] | None = None,
) -> str:
    """The whole report: definitions, the summary per split and the per-record tables."""
    rows = [
        summarise(grasps, free, split, method, noise)
        for split in vset.splits
        for noise in ("typical", "off")
        for method in METHODS
        if any(o.method == method and o.noise == noise for o in grasps)
    ]
    n_grasps = len(vset.select(kind="grasp"))
    n_free = len(vset.select(kind="free"))
    families = sorted({r.family for r in vset.records})
    text = [
        "# Validation on the independent set",
        "",
        f"`{command}` on `{_shown(vset.root)}`: {n_grasps} grasps and {n_free} object-free "
        "records "
        f"of {len(families)} sensor families ({', '.join(families)}), simulated by "
        "PyElastica's Cosserat rod; `typical` sensor noise (plus residual gauge offsets of "
        f"σ {RESIDUAL_OFFSET_NM * 1e3:g} mN·m), seeds as listed, and noise-free. b: the "
        "beaksense method (the default), p: the paper's.",
        "",
        f"Definitions: *detectable* — the contact's base moment averaged over "
        f"{DETECTABLE_WINDOW_S * 1e3:g} ms reaches {DETECTABLE_SIGMAS:g}σ of the gauge "
        f"noise (σ = {gauge_noise_nm('typical') * 1e3:g} mN·m); *gauge-seen* — the "
        "contact's share of a gauge (the grasp's reading less its object-free twin's: the "
        "same motor, attitude and body motion without the object) averaged over "
        f"{DETECTABLE_WINDOW_S * 1e3:g} ms reaches {DETECTABLE_SIGMAS:g}σ at either gauge "
        "(a light touch first sets the beam ringing: the base strain lags the contact "
        "force); *delay* — detected − detectable (and − gauge-seen); a contact holding "
        f"≥ {MIN_FORCE_N:g} N must be detected; *point / force "
        f"zone* — from detectable until every later sample has a valid estimate within "
        f"±{POINT_BAND_M * 1e3:g} mm / max({FORCE_BAND_N:g} N, "
        f"{FORCE_BAND_FRACTION * 100:g} %) of the instantaneous truth, both averaged over "
        f"{DETECTABLE_WINDOW_S * 1e3:g} ms (an intermittent contact from its last episode); "
        "*settled* — the last event's settled estimate against the truth through the "
        "estimator's own average "
        "(the tracker's memory, the paper's filter); *extra events* — further events "
        "during a contact (an intermittent one, or a split).",
        "",
        "## Summary",
        "",
        summary_table(rows),
    ]
    for split in vset.splits:
        for noise in ("typical", "off"):
            sel = [o for o in grasps if o.split == split]
            if not any(o.noise == noise for o in sel):
                continue
            text += [f"## Grasps, {split}, noise {noise} (worst over seeds)", ""]
            text.append(record_table(sel, noise))
    if statics:
        text += ["## Elastica and linear statics", "", statics_table(statics)]
    alarms = [o for o in free if o.false_alarms]
    text += ["## Object-free records", ""]
    for o in sorted({(o.record, o.split) for o in free}):
        runs = [f for f in free if f.record == o[0]]
        counts = ", ".join(
            f"{m}: {sum(f.false_alarms for f in runs if f.method == m)}" for m in METHODS
        )
        text.append(
            f"- {o[0]} ({o[1]}, {runs[0].duration_s:.0f} s × {len(runs) // len(METHODS)} "
            f"runs): false alarms {counts}"
        )
    if alarms:
        text += [
            "",
            "False-alarm times [s]: "
            + "; ".join(
                f"{o.record}/{o.method}/{o.noise}/{o.seed}: "
                + ", ".join(f"{t:.2f}" for t in o.alarm_times_s[:5])
                for o in alarms
            ),
        ]
    return "\n".join(text) + "\n"


def write_results(
    out_dir: str | Path,
    vset: ValidationSet,
    grasps: Sequence[GraspOutcome],
    free: Sequence[FreeOutcome],
    command: str,
    figure: bool = True,
    statics: Sequence[StaticsComparison] | None = None,
) -> list[Path]:
    """``validation.md``, ``validation.json`` (every outcome) and ``fig_validation.png``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "validation.md", out / "validation.json"]
    paths[0].write_text(report_markdown(vset, grasps, free, command, statics), encoding="utf-8")

    def clean(d: dict[str, Any]) -> dict[str, Any]:
        return {
            k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()
        }

    doc = {
        "grasps": [clean(asdict(o)) for o in grasps],
        "free": [clean(asdict(o)) for o in free],
        "statics": [clean(asdict(c)) for c in statics or ()],
    }
    paths[1].write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    if figure:
        paths.append(plot_validation(grasps, out / "fig_validation.png"))
    return paths


def plot_validation(grasps: Sequence[GraspOutcome], path: str | Path) -> Path:
    """Delays and zone times per record, both methods, typical noise; settled errors
    against 2σ."""
    from beaksense.extras import figures

    plt = figures()
    fig, axes = plt.subplots(3, 1, figsize=(11, 9.5))
    sel = [o for o in grasps if o.noise == "typical"]
    names = list(dict.fromkeys(o.record for o in sel))
    x = np.arange(len(names))
    for ax, attr, label in (
        (axes[0], "delay_s", "detection delay after detectable [ms]"),
        (axes[1], "point_zone_s", "point within ±10 mm, after detectable [ms]"),
    ):
        for k, (method, marker) in enumerate((("beaksense", "o"), ("paper", "s"))):
            for j, name in enumerate(names):
                vals = [
                    1e3 * getattr(o, attr) for o in sel if o.record == name and o.method == method
                ]
                vals = [v if math.isfinite(v) else 1e3 for v in vals]
                ax.scatter(
                    np.full(len(vals), j + (k - 0.5) * 0.25),
                    vals,
                    marker=marker,
                    s=14,
                    color="C0" if method == "beaksense" else "C1",
                    label=method if j == 0 else None,
                )
        ax.set_ylabel(label)
        ax.set_yscale("symlog", linthresh=10)
        ax.set_xticks(x, [])
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize=8)
    b = [o for o in sel if o.method == "beaksense" and math.isfinite(o.point_std_m)]
    axes[2].scatter(
        [names.index(o.record) for o in b],
        [o.settled_point_error_m / o.point_std_m for o in b],
        s=12,
        label="x error / σx",
    )
    axes[2].scatter(
        [names.index(o.record) + 0.2 for o in b],
        [o.settled_force_error_n / o.force_std_n for o in b],
        s=12,
        label="F error / σF",
    )
    for v in (-2, 2):
        axes[2].axhline(v, color="k", lw=0.8, ls="--")
    axes[2].set_ylabel("settled error / 1σ (beaksense)")
    axes[2].set_xticks(x, names, rotation=90, fontsize=6)
    axes[2].grid(alpha=0.3)
    axes[2].legend(fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


__all__ = [
    "plot_validation",
    "record_table",
    "report_markdown",
    "statics_table",
    "summarise",
    "summary_table",
    "write_results",
]
