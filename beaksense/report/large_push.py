"""Large pushes: both statics of the beaksense estimator on the geometrically exact beak.

The paper's experiments push 10° past the contact; a beak that grasps firmly pushes
further and bends far beyond the small-deflection hypothesis. This series simulates pushes
of 3°–20° at three contact points with the geometrically exact (co-rotational) simulator,
rigid and compliant servo, noise-free, and estimates each grasp twice on the same samples:
with the linear statics (eqs. 10–12 and the paper's 10 %-of-L deflection rule,
``[estimator] statics = "linear"``) and with the default ``"auto"`` (the linear estimate
inside its validity region, the exact elastica inverse beyond it). The truth is the
simulator's held state: the contact's arc length (it slides as the beam bends) and the
contact force.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

from beaksense.config import SensorConfig
from beaksense.estimation.contact import Reason
from beaksense.estimation.pipeline import run_streaming
from beaksense.sim.scenarios import simulate_grasp
from beaksense.sim.servo import ServoParams
from beaksense.sim.simulator import SimulationParams

#: Pushes past the contact [deg], contact points [m] and servos of the series.
LARGE_PUSHES_DEG: tuple[float, ...] = (3.0, 5.0, 10.0, 15.0, 20.0)
LARGE_PUSH_POINTS_M: tuple[float, ...] = (0.15, 0.225, 0.29)
LARGE_PUSH_SERVOS: tuple[str, ...] = ("rigid", "compliant")
#: The two statics compared (``[estimator] statics``).
STATICS: tuple[str, ...] = ("linear", "auto")


@dataclass(frozen=True)
class StaticsScore:
    """One estimator's answer on the held grasp (its last sample); NaN errors and the
    reason when that estimate is not valid."""

    valid: bool
    reason: str
    contact_point_error_mm: float
    force_error_pct: float


@dataclass(frozen=True)
class LargePushCase:
    """One simulated grasp of the series and both estimators' errors on it."""

    servo: str
    contact_point_m: float
    push_deg: float
    tip_deflection_pct: float
    true_arc_length_m: float
    true_force_n: float
    scores: dict[str, StaticsScore]

    def to_json(self) -> dict[str, Any]:
        """A JSON-safe dict (NaN as None)."""
        d = asdict(self)
        d["scores"] = {k: _json_safe(asdict(v)) for k, v in self.scores.items()}
        return d

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> LargePushCase:
        """Back from :meth:`to_json`."""
        scores = {
            k: StaticsScore(
                v["valid"],
                v["reason"],
                math.nan if v["contact_point_error_mm"] is None else v["contact_point_error_mm"],
                math.nan if v["force_error_pct"] is None else v["force_error_pct"],
            )
            for k, v in d["scores"].items()
        }
        return cls(**{**d, "scores": scores})


def _json_safe(d: dict[str, Any]) -> dict[str, Any]:
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in d.items()}


def _score(cfg: SensorConfig, statics: str, sim: Any, s_true: float, f_true: float) -> StaticsScore:
    """The estimate on the held grasp: the last sample's (valid or not, with its reason)."""

    run_cfg = cfg.with_values(estimator__statics=statics)
    res = run_streaming(run_cfg, sim.recording)
    reason = Reason(int(res.reason[-1]))
    if reason is not Reason.VALID:
        return StaticsScore(False, reason.label, math.nan, math.nan)
    return StaticsScore(
        True,
        "valid",
        (float(res.contact_point_m[-1]) - s_true) * 1e3,
        (float(res.force_n[-1]) / f_true - 1.0) * 100.0,
    )


def run_large_push(
    cfg: SensorConfig | None = None,
    pushes_deg: Sequence[float] = LARGE_PUSHES_DEG,
    points_m: Sequence[float] = LARGE_PUSH_POINTS_M,
    servos: Sequence[str] = LARGE_PUSH_SERVOS,
    progress: Callable[[], None] | None = None,
) -> list[LargePushCase]:
    """Simulate the series (geometrically exact beak, noise-free) and score both statics.

    Parameters
    ----------
    cfg : SensorConfig, optional
        The sensor (default: the prototype); its estimator method is set to ``beaksense``.
    pushes_deg, points_m, servos
        The grid (pushes past the contact [deg], contact points [m], "rigid"/"compliant").
    progress : callable, optional
        Called once per simulated grasp.
    """
    # start-up: the co-rotational beam loads numba when installed
    from beaksense.sim.corotational import static_equilibrium

    base = (cfg or SensorConfig()).with_values(estimator__method="beaksense")
    cases: list[LargePushCase] = []
    for servo in servos:
        rigid = servo == "rigid"
        params = SimulationParams(servo=ServoParams(rigid=rigid))
        # the estimator is told the servo it runs on
        run_base = base.with_values(
            estimator__servo_compliance_rad_per_nm=0.0
            if rigid
            else 1.0 / params.servo.stiffness_nm_rad
        )
        for x_c in points_m:
            for push in pushes_deg:
                sim = simulate_grasp(
                    run_base, x_c, math.radians(push), params=params, beam="nonlinear"
                )
                s_true = float(sim.contact_arc_length_m[-1])
                f_true = sim.final_force_n
                held = static_equilibrium(run_base, x_c, math.radians(push), params=params)
                tip = abs(held.tip_deflection_m)
                scores = {st: _score(run_base, st, sim, s_true, f_true) for st in STATICS}
                cases.append(
                    LargePushCase(
                        servo,
                        x_c,
                        push,
                        tip / run_base.beam.length_m * 100.0,
                        s_true,
                        f_true,
                        scores,
                    )
                )
                if progress is not None:
                    progress()
    return cases


def _cell(score: StaticsScore) -> str:
    if not score.valid:
        return f"refused: {score.reason}"
    return f"{score.contact_point_error_mm:+.2f} mm / {score.force_error_pct:+.2f} %"


def render_large_push(cases: Sequence[LargePushCase]) -> str:
    """The series as a markdown table: truth, tip deflection, both estimators' errors."""
    lines = [
        "| servo | x_c [mm] | push [°] | tip deflection [% L] | true s_c [mm] | true F [N] "
        "| linear statics: x_c / F error | auto (elastica beyond the linear region) |",
        "|---|---:|---:|---:|---:|---:|---|---|",
    ]
    for c in cases:
        lines.append(
            f"| {c.servo} | {c.contact_point_m * 1e3:.0f} | {c.push_deg:g} | "
            f"{c.tip_deflection_pct:.1f} | {c.true_arc_length_m * 1e3:.2f} | "
            f"{c.true_force_n:.3f} | {_cell(c.scores['linear'])} | {_cell(c.scores['auto'])} |"
        )
    return "\n".join(lines) + "\n"


def render_large_push_section(document: Mapping[str, Any]) -> str:
    """The report's section on the large-push series (empty when the run has none)."""
    lp = document.get("large_push")
    if not lp:
        return ""
    cases = [LargePushCase.from_json(c) for c in lp["cases"]]
    summ = summarise_large_push(cases)
    lin, auto = summ["linear"], summ["auto"]
    deflections = [c.tip_deflection_pct for c in cases]
    return "\n".join(
        [
            "## Large pushes: linear statics vs the exact inverse",
            "",
            f"{summ['grasps']} grasps on the geometrically exact (co-rotational) beak, "
            f"noise-free: pushes of {min(c.push_deg for c in cases):g}°–"
            f"{max(c.push_deg for c in cases):g}° past the contact at "
            + ", ".join(f"{x * 1e3:.0f}" for x in sorted({c.contact_point_m for c in cases}))
            + " mm, rigid and compliant servo; tip deflections "
            f"{min(deflections):.1f}–{max(deflections):.1f} % of L. Each grasp is estimated "
            "twice on the same samples; the truth is the simulator's held contact (its arc "
            "length, which slides as the beam bends) and force. With the linear statics "
            f'(`statics = "linear"`, the 10 %-of-L rule) {lin["valid"]} of {summ["grasps"]} '
            f"held grasps have a valid estimate, worst {lin['worst_contact_point_error_mm']:.2f} "
            f"mm / {lin['worst_force_error_pct']:.2f} %; with the default `auto` (the exact "
            f"elastica inverse beyond the linear region) {auto['valid']} of {summ['grasps']}, "
            f"worst {auto['worst_contact_point_error_mm']:.3f} mm / "
            f"{auto['worst_force_error_pct']:.3f} %.",
            "",
            render_large_push(cases),
            "![Contact-point and force errors of both statics over the tip deflection]"
            "(fig_large_push.png)",
        ]
    )


def fig_large_push(cases: Sequence[LargePushCase], path: Any) -> Any:
    """Errors of both statics over the tip deflection (refused estimates marked at 0)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 3.6))
    axes = fig.subplots(1, 2)
    for st, marker, label in (("linear", "o", "linear statics"), ("auto", "x", "auto (exact)")):
        for ax, key in zip(axes, ("contact_point_error_mm", "force_error_pct"), strict=True):
            ok = [c for c in cases if c.scores[st].valid]
            ax.plot(
                [c.tip_deflection_pct for c in ok],
                [abs(getattr(c.scores[st], key)) for c in ok],
                marker,
                label=label,
            )
            bad = [c for c in cases if not c.scores[st].valid]
            if bad:
                ax.plot(
                    [c.tip_deflection_pct for c in bad],
                    [0.0] * len(bad),
                    "|",
                    ms=12,
                    label=f"{label}: refused",
                )
    axes[0].set_ylabel("|x_c error| [mm]")
    axes[1].set_ylabel("|F error| [%]")
    for ax in axes:
        ax.set_xlabel("tip deflection [% of L]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return fig


def summarise_large_push(cases: Sequence[LargePushCase]) -> dict[str, Any]:
    """Counts of valid estimates and the worst errors of each statics."""
    out: dict[str, Any] = {"grasps": len(cases)}
    for st in STATICS:
        valid = [c.scores[st] for c in cases if c.scores[st].valid]
        out[st] = {
            "valid": len(valid),
            "worst_contact_point_error_mm": max(
                (abs(v.contact_point_error_mm) for v in valid), default=math.nan
            ),
            "worst_force_error_pct": max((abs(v.force_error_pct) for v in valid), default=math.nan),
        }
    return out


__all__ = [
    "LARGE_PUSHES_DEG",
    "LARGE_PUSH_POINTS_M",
    "LARGE_PUSH_SERVOS",
    "LargePushCase",
    "StaticsScore",
    "fig_large_push",
    "render_large_push",
    "render_large_push_section",
    "run_large_push",
    "summarise_large_push",
]
