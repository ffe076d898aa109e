"""Validation on an independent set of simulated records: ``validate``."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from beaksense.cli.options import echo_json, refuse_stdout, require_extras_or_exit
from beaksense.errors import BeaksenseError
from beaksense.worksize import MAX_VALIDATION_RUNS, check_work_size

#: Where the repository keeps its set (``validation/generate.py`` writes it).
REPOSITORY_SET = Path(__file__).resolve().parents[2] / "validation" / "cosserat"


def _seeds(text: str) -> tuple[int, ...]:
    try:
        seeds = tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise click.BadParameter(f"{text!r} is not a comma-separated list of integers") from None
    if not seeds or any(s < 0 for s in seeds):
        raise click.BadParameter("give at least one seed, each >= 0")
    return seeds


@click.command("validate")
@click.argument(
    "set_dir",
    metavar="[SET]",
    required=False,
    type=click.Path(file_okay=False, path_type=Path),
)
@click.option(
    "--seeds",
    default="0,1,2",
    show_default=True,
    help="Noise seeds of the typical sensor noise, comma-separated (each record is also read "
    "noise-free).",
)
@click.option(
    "--only",
    multiple=True,
    help="Run only these records (repeatable).",
)
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("validation-results"),
    show_default=True,
    help="Directory for validation.md, validation.json and fig_validation.png.",
)
@click.option("--no-figure", is_flag=True, help="Skip the figure (no matplotlib needed).")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON on stdout.")
@click.option(
    "--force",
    is_flag=True,
    help="Run more estimator runs (records × methods × (seeds + 1)) than "
    "beaksense.worksize.MAX_VALIDATION_RUNS (100000).",
)
def validate_cmd(
    set_dir: Path | None,
    seeds: str,
    only: tuple[str, ...],
    out_dir: Path,
    no_figure: bool,
    as_json: bool,
    force: bool,
) -> None:
    """Run both estimators on a validation set and measure them against its truth.

    SET is a directory of sensor families, a manifest and noise-free records (default: the
    repository's validation/cosserat, simulated by PyElastica's Cosserat rod): per record
    the time the contact becomes detectable, the detection delay, the time until the point
    and the force stay in their bands, the settled errors, 1σ and 2σ coverage, for the
    beaksense and the paper's estimator, tuning and held-out records apart
    (docs/results/validation.md is this command's output for the repository's set).
    """
    from beaksense.report.progress import ProgressBar
    from beaksense.report.validation import (
        METHODS,
        load_set,
        run_validation,
        statics_comparison,
    )
    from beaksense.report.validation_report import summarise, write_results

    seed_list = _seeds(seeds)
    root = set_dir if set_dir is not None else REPOSITORY_SET
    refuse_stdout("--out", out_dir, "a directory")
    require_extras_or_exit(  # the extra before any work
        None if no_figure else ("matplotlib", "the validation figure (or give --no-figure)")
    )
    try:
        vset = load_set(root, only or None)
        runs = len(vset.records) * len(METHODS) * (len(seed_list) + 1)
        check_work_size(
            f"validate: {len(vset.records)} records × {len(METHODS)} methods × "
            f"({len(seed_list)} seeds + noise-free)",
            runs,
            MAX_VALIDATION_RUNS,
            "runs",
            force,
        )
        bar = ProgressBar(runs, enabled=not as_json, label="validating")
        grasps, free = run_validation(
            vset, seed_list, progress=lambda done, total, name: bar.step(name)
        )
        bar.close()
        statics = statics_comparison(vset)
        argv = " ".join(sys.argv[1:]) if sys.argv and sys.argv[0].endswith("beaksense") else ""
        command = f"beaksense {argv}".strip() if argv else "beaksense validate"
        paths = write_results(
            out_dir, vset, grasps, free, command, figure=not no_figure, statics=statics
        )
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    rows = [
        summarise(grasps, free, split, method, noise)
        for split in vset.splits
        for noise in ("typical", "off")
        for method in METHODS
    ]
    if as_json:
        echo_json({"summary": rows, "files": [str(p) for p in paths]})
        return
    for r in rows:
        if r["noise"] != "typical":
            continue
        click.echo(
            f"{r['split']:>8} {r['method']:>9}: missed {r['missed']}/{r['must_detect']}, "
            f"delay median {1e3 * r['delay_median_s']:.0f} ms max {1e3 * r['delay_max_s']:.0f} "
            f"ms, false alarms {r['false_alarms_grasps']} + {r['false_alarms_free']} free, "
            f"2σ coverage x {_percent(r['point_coverage'])} F {_percent(r['force_coverage'])}"
        )
    click.echo("wrote " + ", ".join(str(p) for p in paths))


def _percent(share: float) -> str:
    """A share as "95 %", or "–" where the method reports no uncertainty (nan)."""
    return "–" if share != share else f"{100 * share:.0f} %"
