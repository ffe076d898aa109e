"""The ``control-report`` command: the grasp force controller's targets measured in closed
loop (the FE beak under the controller), written as a table and a figure.

Examples::

    beaksense control-report --out control --quick
    beaksense control-report --out control --seeds 10 --json
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

import click

from beaksense.cli.options import (
    config_option,
    echo_json,
    json_option,
    load_config_or_exit,
    refuse_stdout,
    require_extras_or_exit,
)
from beaksense.errors import BeaksenseError
from beaksense.worksize import MAX_CONTROL_RUNS, check_work_size


@click.command("control-report")
@click.option(
    "--out",
    "out_dir",
    required=True,
    type=click.Path(file_okay=False, path_type=Path),
    help="Directory for control.md and control-force.png.",
)
@click.option(
    "--seeds", default=10, show_default=True, help="Noise seeds per (x_c, F_ref) pair (>= 1)."
)
@click.option(
    "--quick", is_flag=True, help="A small grid (3 contact points, 2 setpoints) for a look."
)
@click.option(
    "--rigid-seeds",
    default=0,
    show_default=True,
    type=click.IntRange(0, 100),
    help="Also run the regulated grasps on a rigid servo with this many seeds (0: not).",
)
@click.option(
    "--force",
    is_flag=True,
    help="Run more closed-loop runs than beaksense.worksize.MAX_CONTROL_RUNS (100000).",
)
@config_option()
@json_option("the targets, every run's metrics and the capped pairs")
def control_report(
    out_dir: Path,
    seeds: int,
    quick: bool,
    rigid_seeds: int,
    force: bool,
    config_path: Path | None,
    as_json: bool,
) -> None:
    """Measure the force-control targets in closed loop and write the table and figure.

    Compliant servo, typical sensor noise; x_c = 90…290 mm, F_ref = 0.1…1.0 N, setpoint
    steps and an object moving ±5 mm (docs/control.md). Grasps beyond 10 % tip deflection
    run on the geometrically exact beam. About 0.2–0.5 s of CPU per run.
    """
    refuse_stdout("--out", out_dir, "a directory")
    require_extras_or_exit(("matplotlib", "control-report (control-force.png)"))
    from beaksense.report.control import run_study, study_runs, write_report

    if seeds < 1:
        raise click.BadParameter("must be >= 1", param_hint="--seeds")
    kw: dict[str, Any] = {}
    if quick:
        kw = {
            "contact_points_m": (0.09, 0.19, 0.29),
            "setpoints_n": (0.1, 0.3),
            "step_points_m": (0.19,),
            "moving_points_m": (0.19,),
        }
    try:
        check_work_size(
            f"control-report --seeds {seeds} --rigid-seeds {rigid_seeds}",
            study_runs(seeds, rigid_seeds, **kw),
            MAX_CONTROL_RUNS,
            "runs",
            force,
        )
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    cfg = load_config_or_exit(config_path)
    study = run_study(cfg, seeds=seeds, progress=True, rigid_seeds=rigid_seeds, **kw)
    command = f"beaksense control-report --out {out_dir} --seeds {seeds}" + (
        " --quick" if quick else ""
    )
    if rigid_seeds:
        command += f" --rigid-seeds {rigid_seeds}"
    path = write_report(study, out_dir, command)
    if as_json:
        echo_json(control_report_json(study, out_dir))
        click.echo(f"wrote {path} and {out_dir / 'control-force.png'}", err=True)
    else:
        click.echo(path.read_text(encoding="utf-8"))


def control_report_json(study: Any, out_dir: Path) -> dict[str, Any]:
    """``control-report --json``: the target table (each value with its unit: ``s``, a
    ``fraction`` of F_ref, a ``ratio`` to force_limit_n or a ``count`` of runs), every
    run's metrics in SI units, the capped pairs."""

    from beaksense.report.control import target_rows

    def unit(name: str) -> str:
        if "[s]" in name:
            return "s"
        if "released" in name:
            return "count"
        return "ratio" if "force_limit" in name else "fraction"

    def targets(grasps: Any = None) -> list[dict[str, Any]]:
        return [
            {
                "target": name,
                "required": limit,
                "unit": unit(name),
                "median": med,
                "worst": worst,
                "met": None if limit == "(info)" else met,
                "runs_outside": None if limit == "(info)" else n_out,
            }
            for name, limit, med, worst, met, n_out in target_rows(study, grasps)
        ]

    doc: dict[str, Any] = {
        "out": str(out_dir),
        "seeds": study.seeds,
        "targets": targets(),
        "grasps": [asdict(r) for r in study.grasps],
        "steps": [asdict(r) for r in study.steps],
        "moving": [asdict(r) for r in study.moving],
        "capped": [asdict(c) for c in study.capped],
    }
    if study.rigid:
        doc["rigid"] = {
            "seeds": study.rigid_seeds,
            "closing_rate_rad_s": study.rigid_closing_rate_rad_s,
            "targets": targets(study.rigid),
            "grasps": [asdict(r) for r in study.rigid],
        }
    return doc
