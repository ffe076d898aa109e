"""The paper reproduced and the demo: ``reproduce``, ``demo``."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from beaksense.cli.options import check_outputs_or_exit, force_option, require_extras_or_exit
from beaksense.errors import BeaksenseError


@click.command("reproduce")
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    required=True,
    help="Output directory for report.md, metrics.json, summary.md and the figures.",
)
@click.option(
    "--quick",
    is_flag=True,
    help="Fewer noise seeds, motor positions and free motions, no sensitivity sweep.",
)
@click.option(
    "--readme",
    type=click.Path(dir_okay=False, exists=True, path_type=Path),
    default=None,
    help="Also rewrite the summary table between the reproduce markers of this README.",
)
@click.option("--no-progress", is_flag=True, help="Hide the progress bar.")
@force_option
def reproduce(
    out_dir: Path, quick: bool, readme: Path | None, no_progress: bool, force: bool
) -> None:
    """Regenerate the paper's Tables I, II and Figs. 2, 4-7 beside its numbers."""
    check_outputs_or_exit([("--out", out_dir, "dir")], [readme], force)
    require_extras_or_exit(("matplotlib", "reproduce (the report's figures)"))
    from beaksense.report import render_summary, run_reproduction, update_readme

    try:
        metrics = run_reproduction(out_dir, quick=quick, progress=not no_progress)
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    click.echo(render_summary(metrics))
    click.echo(
        f"\nreport: {out_dir / 'report.md'}  metrics: {out_dir / 'metrics.json'}  "
        f"({metrics['meta']['wall_time_s']:.0f} s)"
    )
    if readme is not None:
        if update_readme(readme, metrics):
            click.echo(f"summary table updated in {readme}")
        else:
            raise click.ClickException(f"{readme}: no reproduce summary markers found")


@click.command()
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("demo-output"),
    show_default=True,
    help="Output directory (must be empty unless --force).",
)
@force_option
def demo(out_dir: Path, force: bool) -> None:
    """The main job on the built-in prototype: simulated grasps across the grasp zone."""
    check_outputs_or_exit([("--out", out_dir, "dir")], [], force)
    require_extras_or_exit(("matplotlib", "demo (its figures)"))
    from beaksense.demo import DEMO_POINTS, run_demo

    # one step for the threshold calibration, one per grasp, one for the large pushes
    with click.progressbar(
        length=DEMO_POINTS + 2,
        label="simulating",
        show_pos=True,
        file=sys.stderr,
    ) as bar:
        table = run_demo(out_dir, DEMO_POINTS, progress=lambda _label: bar.update(1))
    click.echo(table)
