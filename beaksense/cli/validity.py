"""The validity map of the estimators: ``validity``."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from beaksense.cli.options import (
    config_option,
    echo_info,
    echo_json,
    json_option,
    load_config_or_exit,
    refuse_stdout,
    require_extras_or_exit,
)
from beaksense.config import SensorConfig
from beaksense.errors import BeaksenseError
from beaksense.worksize import MAX_VALIDITY_CELLS, check_work_size

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: Contact points [m] of the push demonstration written beside the map.
PUSH_POINTS_M = (0.15, 0.225)


@click.command("validity")
@config_option()
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("validity"),
    show_default=True,
    help="Directory for validity.png and validity.md.",
)
@click.option(
    "--attitude-deg", default=0.0, show_default=True, help="Attitude θu of the clamp [deg]."
)
@click.option("--points", default=45, show_default=True, help="Contact points in the map.")
@click.option("--loads", default=41, show_default=True, help="Load steps in the map.")
@click.option(
    "--push-deg",
    default=10.0,
    show_default=True,
    help="Rigid-servo push past first contact for the demonstration beside the map [deg].",
)
@click.option(
    "--force",
    is_flag=True,
    help="Compute a map of more cells (points × loads) than "
    "beaksense.worksize.MAX_VALIDITY_CELLS (1000000).",
)
@json_option("the validity boundary, the worst errors and the push rows")
def validity_cmd(
    config_path: Path | None,
    out_dir: Path,
    attitude_deg: float,
    points: int,
    loads: int,
    push_deg: float,
    force: bool,
    as_json: bool,
) -> None:
    """Error of the linear and the large-deflection estimator against the exact statics over
    contact point × tip deflection, the region where each stays within 1 mm and 1 %, and a
    rigid-servo push through the real-time pipeline (figure + markdown table)."""
    if points < 2 or loads < 2:
        raise click.BadParameter("need at least 2", param_hint="--points/--loads")
    try:
        check_work_size(
            f"validity --points {points} --loads {loads}",
            points * loads,
            MAX_VALIDITY_CELLS,
            "map cells",
            force,
        )
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    refuse_stdout("--out", out_dir, "a directory")
    require_extras_or_exit(("matplotlib", "validity (validity.png)"))
    cfg = load_config_or_exit(config_path)
    try:
        text, fig, doc = _compute(cfg, math.radians(attitude_deg), points, loads, push_deg)
        out_dir.mkdir(parents=True, exist_ok=True)
        fig.savefig(out_dir / "validity.png", dpi=90)
        (out_dir / "validity.md").write_text(text + "\n![validity map](validity.png)\n")
    except (BeaksenseError, OSError) as exc:
        raise click.ClickException(str(exc)) from exc
    if as_json:
        echo_json(doc)
    else:
        click.echo(text)
    echo_info(as_json)(f"wrote {out_dir / 'validity.png'} and {out_dir / 'validity.md'}")


def _compute(
    cfg: SensorConfig, theta_u_rad: float, points: int, loads: int, push_deg: float
) -> tuple[str, Figure, dict[str, Any]]:
    """The map's tables, the push rows and the figure; the same numbers as a JSON
    document (SI units, fractions as fractions)."""
    from beaksense.estimation.contact import REASONS
    from beaksense.estimation.large_deflection_build import large_deflection_table
    from beaksense.estimation.pipeline import run_streaming
    from beaksense.report.validity import (
        ESTIMATORS,
        format_validity_tables,
        plot_validity,
        push_recording,
        validity_map,
    )

    click.echo("validity: large-deflection table (built once per beam, then cached)", err=True)
    table = large_deflection_table(cfg)
    click.echo("validity: map", err=True)
    vm = validity_map(cfg, theta_u_rad, points, loads)
    floor = cfg.estimator.release_force_n
    deflections = (0.05, 0.1, 0.2, 0.3)  # the rows of the worst-error table
    text = format_validity_tables(vm, floor, deflections)
    bounds = {name: vm.boundary(name, floor) for name in ESTIMATORS}
    doc: dict[str, Any] = {
        "theta_u_rad": theta_u_rad,
        "min_force_n": floor,
        "boundary": [
            {
                "contact_arc_m": vm.contact_arc_m[i],
                **{f"{n}_max_tip_deflection_fraction": bounds[n][i] for n in ESTIMATORS},
            }
            for i in range(vm.contact_arc_m.size)
        ],
        "worst_errors": [
            {
                "max_tip_deflection_fraction": d,
                **{
                    f"{n}_{what}": value
                    for n in ESTIMATORS
                    for what, value in zip(
                        ("point_error_m", "force_error_fraction"),
                        vm.worst_errors(n, d),
                        strict=True,
                    )
                },
            }
            for d in deflections
        ],
        "push_deg": push_deg,
        "push": [],
    }
    rows = [
        "",
        f"{push_deg:g}° push with a rigid servo (0.5 s ramp, 2 s hold), exact statics "
        "(noise-free), through the pipeline: the event's settled estimate against the exact "
        "contact at the end",
        "",
        "| x_c at first contact (mm) | tip deflection (% of L) | statics | event valid "
        "| settled x_c,e − s_c (mm) | settled F_e / F − 1 (%) | last sample |",
        "|---|---|---|---|---|---|---|",
    ]
    for x0 in PUSH_POINTS_M:
        if not (cfg.gauges.x2_m < x0 <= cfg.length_m):
            continue
        click.echo(f"validity: push at {x0 * 1e3:.0f} mm", err=True)
        rec, sc, f, tip = push_recording(cfg, x0, push_deg, hold_s=2.0, theta_u0_rad=theta_u_rad)
        head = f"| {x0 * 1e3:.0f} | {tip[-1] / cfg.length_m * 100:.1f}"
        for statics in ("auto", "linear"):
            c = cfg.with_values(estimator__statics=statics, estimator__method="beaksense")
            res = run_streaming(c, rec)
            push: dict[str, Any] = {
                "first_contact_m": x0,
                "tip_deflection_fraction": tip[-1] / cfg.length_m,
                "statics": statics,
                "event": bool(res.events),
                "valid": None,
                "point_error_m": None,
                "force_error_fraction": None,
                "last_sample": None,
            }
            doc["push"].append(push)
            if not res.events:
                rows.append(f"{head} | {statics} | no event | — | — | — |")
                continue
            e = res.events[0]
            if e.valid and e.contact_point_m is not None and e.force_n is not None:
                dx = (e.contact_point_m - sc[-1]) * 1e3
                err = f"{dx:+.3f} | {(e.force_n / f[-1] - 1) * 100:+.3f}"
                push["point_error_m"] = e.contact_point_m - sc[-1]
                push["force_error_fraction"] = e.force_n / f[-1] - 1
            else:
                err = "— | —"
            last = REASONS[int(res.reason[-1])]
            push["valid"], push["last_sample"] = e.valid, last
            rows.append(f"{head} | {statics} | {e.valid} | {err} | {last} |")
    rows.append("")
    rows.append(
        "The linear statics keeps the paper's 10 %-of-L check: at the end of the push it "
        "refuses the estimate, and the event's settled one is the last before the push "
        "passed 10 %."
    )
    return text + "\n".join(rows) + "\n", plot_validity(vm, floor, table), doc
