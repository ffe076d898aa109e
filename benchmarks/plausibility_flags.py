"""How often the contact plausibility rules fire on genuine grasps (the answer must be 0).

Runs the streaming pipeline (files and live alike; the beaksense method, then the paper
method) over

* the synthetic grasps (``beaksense.synthetic.synthetic_grasp``) at every 10 mm of the
  grasp zone, noise-free and with 2e-4 N·m of gauge noise on three seeds;
* the FE simulator's grasps (``beaksense.sim.scenarios.simulate_grasp``) at five points;
* the independent PyElastica validation sets (``validation/cosserat``,
  ``validation/cosserat-fresh``), noise-free and with the typical sensor noise on seeds
  0, 1, 2, as ``beaksense validate`` reads them;

and counts, among the samples of held contacts (estimating), those held for a sample
(flagged ``non_finite_input``: a jump beyond the alarm level, or moments no load gives) and,
of those, the ones dropped because the next sample came straight back (wild), and the
dropped ones that no load gives (inconsistent); and, over all samples, those whose motor
angle jumped beyond the servo's reach (``[control] max_rate_rad_s``: flagged invalid), and
the free-motion samples held for a jump and dropped (the paper method: a residue beyond γ
that the next sample did not confirm; the beaksense method: innovations at the alarm level
from rest, or a jump in the re-arm time). A
held sample that the next one confirms enters the fit late: the events are those without
the rule, only it carries no estimate.
Writes benchmarks/plausibility-flags.md.

Usage: ``python benchmarks/plausibility_flags.py [--quick]``.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np

from beaksense.config import SensorConfig
from beaksense.estimation.pipeline import StreamingPipeline
from beaksense.recording import Recording

ROOT = Path(__file__).resolve().parent.parent
OUT = Path(__file__).resolve().parent / "plausibility-flags.md"


def count(cfg: SensorConfig, rec: Recording) -> tuple[int, int, int, int, int, int]:
    """(estimating samples, dropped that no load gives, held, dropped, motor jumps, free
    samples dropped) of one recording."""
    p = StreamingPipeline(cfg)
    update = p.update
    estimating = 0
    rows = zip(
        rec.t.tolist(),
        rec.gamma1.tolist(),
        rec.gamma2.tolist(),
        rec.theta_m.tolist(),
        rec.theta_l.tolist(),
        strict=True,
    )
    for row in rows:
        if int(update(*row)) == 3:
            estimating += 1
    p.finish()
    return (
        estimating,
        p.inconsistent_samples,
        p.contact_holds,
        p.contact_wild_samples,
        p.conditioner.motor_jumps,
        p.wild_samples - p.contact_wild_samples,
    )


def main() -> None:
    quick = "--quick" in sys.argv
    from beaksense.report.validation import load_set
    from beaksense.sim.scenarios import simulate_grasp
    from beaksense.synthetic import synthetic_grasp

    cfg = SensorConfig()
    rows: list[tuple[str, str, int, int, int, int, int, int, int]] = []

    def paper(c: SensorConfig) -> SensorConfig:
        return dataclasses.replace(c, estimator=dataclasses.replace(c.estimator, method="paper"))

    def add(name: str, runs: list[tuple[SensorConfig, Recording]]) -> None:
        for method, to in (("beaksense", lambda c: c), ("paper", paper)):
            totals = np.zeros(6, dtype=int)
            for c, r in runs:
                totals += np.array(count(to(c), r))
            rows.append((name, method, len(runs), *totals.tolist()))
            print(rows[-1], flush=True)

    points = np.arange(0.09, 0.301, 0.03 if quick else 0.01)
    add(
        "synthetic grasps, noise-free",
        [(cfg, synthetic_grasp(cfg, x, noise_nm=0.0, seed=0).recording) for x in points],
    )
    add(
        "synthetic grasps, 2e-4 N·m noise, seeds 0–2",
        [
            (cfg, synthetic_grasp(cfg, x, noise_nm=2e-4, seed=s).recording)
            for x in points
            for s in range(3)
        ],
    )
    fe_points = (0.12, 0.18, 0.24, 0.29) if quick else (0.10, 0.15, 0.20, 0.25, 0.29)
    add(
        "FE simulator grasps (simulate_grasp, push 3°, its default sensors)",
        [(cfg, simulate_grasp(cfg, x, np.radians(3.0)).recording) for x in fe_points],
    )
    seeds = (0,) if quick else (0, 1, 2)
    for name in ("cosserat", "cosserat-fresh"):
        vset = load_set(ROOT / "validation" / name)
        grasps = [r for r in vset.records if r.kind == "grasp"]
        add(
            f"validation/{name} grasps ({len(grasps)}), noise-free",
            [(r.cfg, r.recording("off", 0)) for r in grasps],
        )
        add(
            f"validation/{name} grasps, typical noise, seeds {', '.join(map(str, seeds))}",
            [(r.cfg, r.recording("typical", s)) for r in grasps for s in seeds],
        )
    lines = [
        "# Contact plausibility flags on genuine grasps",
        "",
        "`python benchmarks/plausibility_flags.py` (streaming pipeline, both methods). "
        "Samples of held contacts held for a sample (a jump beyond 11σ of the contact's "
        "one-sample changes, or moments 5σ from any load's), of those dropped as wild (the "
        "next sample came straight back), and of the dropped ones those no load gives. A "
        "held sample the next one confirms enters the fit late: the events are those "
        "without the rule; only that sample carries no estimate of its own. Motor jumps: "
        "samples (of all, free or in contact) whose motor angle moved farther from the last "
        "valid one than the servo's top speed (`[control] max_rate_rad_s`) allows, flagged "
        "invalid. Free samples dropped: held for a jump outside a contact and not confirmed "
        "by the next (the paper method: a residue beyond γ followed by one within γ/2, "
        "mostly a genuine impact's first sample before its ring swings back, the impact "
        "then found at its next crossing; the beaksense method: innovations at the alarm "
        "level from rest, or a jump in the re-arm time).",
        "",
        "| set | method | recordings | estimating samples | held | dropped (wild) "
        "| of them no load | motor jumps | free samples dropped |",
        "|---|---|---|---|---|---|---|---|---|",
        *(
            f"| {n} | {a} | {k} | {e} | {j} | {w} | {i} | {m} | {f} |"
            for n, a, k, e, i, j, w, m, f in rows
        ),
        "",
    ]
    if not quick:
        OUT.write_text("\n".join(lines), encoding="utf-8")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
