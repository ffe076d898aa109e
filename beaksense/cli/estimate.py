"""Contact events, contact point and force from a recording: ``estimate``."""

from __future__ import annotations

import glob
import math
import sys
from pathlib import Path
from typing import Any

import click

from beaksense.cli.options import (
    POSITIVE,
    check_outputs_or_exit,
    config_option,
    echo_info,
    echo_json,
    format_needs,
    is_stdout,
    load_config_or_exit,
    load_user_config_or_exit,
    output_path,
    require_extras_or_exit,
    stamp_start_option,
    topic_option,
    view_needs,
)
from beaksense.cli.views import view_options, view_sinks
from beaksense.errors import BeaksenseError

CONFIG_OPTION = config_option(
    "Sensor configuration TOML (default: the one the recording carries, else the paper's "
    "prototype); its sensor keys must agree with the recording's (see --force)."
)
_load = load_config_or_exit


def _fmt(value: float | None, scale: float = 1.0, spec: str = ".2f") -> str:
    if value is None or not math.isfinite(value):
        return "-"
    return format(value * scale, spec)


def _estimator_name(method: str, no_gravity: bool) -> str:
    if method == "beaksense":
        return "beaksense (tracking, auto-zero, 1σ)"
    return "paper, K = 0 baseline" if no_gravity else "paper, gravity-aware (eqs. 10-12)"


@click.command()
@click.argument(
    "logs",
    nargs=-1,
    required=True,
    metavar="LOG...",
    type=click.Path(allow_dash=True, path_type=Path),  # a directory: a rosbag2 bag
)
@CONFIG_OPTION
@click.option(
    "--force",
    is_flag=True,
    help="Replace outputs that already exist (never an input), and use --config even where "
    "it disagrees with the configuration the recording carries (a warning, not an error).",
)
@click.option(
    "--json",
    "as_json",
    is_flag=True,
    help="Print the events JSON (docs/log-format.md) instead of a table.",
)
@click.option(
    "--plot",
    "plot_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write a plot (.png, .pdf or .svg) of raw/filtered moments, the impact and the "
    "estimates (one LOG).",
)
@click.option("--no-gravity", is_flag=True, help="Use the K = 0 baseline estimator.")
@click.option(
    "--threshold",
    type=POSITIVE,
    default=None,
    help="Impact threshold γ [N·m], > 0 (overrides config).",
)
@click.option(
    "--blocks",
    "mode",
    flag_value="blocks",
    default=True,
    help="Read the file in blocks through the vectorised pipeline, in constant memory "
    "(the default).",
)
@click.option(
    "--streaming", "mode", flag_value="streaming", help="Sample by sample (the on-board path)."
)
@click.option("--batch", "mode", flag_value="whole", help="The whole file in memory at once.")
@click.option(
    "--out",
    "out_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write an MCAP (.mcap) with the raw samples, the valid estimates and the events "
    "(one LOG); - writes the MCAP to standard output.",
)
@click.option(
    "--samples",
    "samples_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write one row per sample (t, phase, reason, x_c, F and their 1σ, filtered "
    "moments, residue, threshold) to a .csv or .parquet file (one LOG); - writes the CSV "
    "to standard output.",
)
@click.option(
    "--jobs",
    "-j",
    type=click.IntRange(min=1),
    default=1,
    show_default=True,
    help="Estimate this many recordings in parallel (processes), for several LOGs.",
)
@click.option(
    "--replay",
    "replay_speed",
    type=POSITIVE,
    is_flag=False,
    flag_value=1.0,
    default=None,
    metavar="[SPEED]",
    help="Play the file sample by sample at SPEED times its own pace (default 1, real time), "
    "for a live view; --foxglove and --plot-live imply it.",
)
@topic_option
@stamp_start_option("--out")
@view_options
def estimate(
    logs: tuple[Path, ...],
    config_path: Path | None,
    force: bool,
    as_json: bool,
    plot_path: Path | None,
    no_gravity: bool,
    threshold: float | None,
    mode: str,
    out_path: Path | None,
    samples_path: Path | None,
    jobs: int,
    replay_speed: float | None,
    topic: str | None,
    stamp_start_ns: int,
    foxglove_port: int | None,
    foxglove_host: str,
    plot_live: bool,
) -> None:
    """Detect contacts in LOG... and estimate contact point and force.

    LOG may be a log CSV (docs/log-format.md), a raw CSV (converted with the config's
    [calibration]), Parquet, MCAP or a rosbag2 directory; quoted glob patterns
    (\"runs/*.csv\") are expanded; ``-`` reads a CSV from standard input. The three
    reading modes give the same events. Each recording is estimated with the configuration
    it carries unless --config is given; a --config whose sensor keys disagree with the
    recording's is an error naming them (--force: a warning). With several LOGs, one
    summary table (or one JSON document) covers them all. Outputs are checked before
    anything is read: the extension gives the format, an input or an existing file is
    never overwritten (--force replaces an existing output). --replay, --foxglove and
    --plot-live show one LOG as if live. --topic chooses the samples topic of an MCAP or
    rosbag2 LOG (a ROS 2 namespace); --stamp-start puts the --out MCAP on a UNIX clock.
    """
    paths = _expand(logs)
    if stamp_start_ns and out_path is None:
        raise click.UsageError("--stamp-start sets the stamps of the --out MCAP; give --out")
    check_outputs_or_exit(
        [
            ("--out", out_path, "estimate-mcap"),
            ("--samples", samples_path, "samples"),
            ("--plot", plot_path, "plot"),
        ],
        [*paths, config_path],
        force,
    )
    outputs = (("--out", out_path), ("--samples", samples_path))
    piped = next((option for option, value in outputs if is_stdout(value)), None)
    if piped is not None and as_json:
        raise click.UsageError(
            f"{piped} - and --json both write to standard output; give {piped} a file"
        )
    if len(paths) > 1:
        for option, value in (("--out", out_path), ("--samples", samples_path)):
            if value is not None:
                raise click.UsageError(f"{option} takes one LOG, got {len(paths)}")
        if plot_path is not None:
            raise click.UsageError(f"--plot takes one LOG, got {len(paths)}")
    require_extras_or_exit(  # before any work, not after the whole estimate
        None if plot_path is None else ("matplotlib", "--plot"),
        *format_needs(out_path, "estimate-mcap", "--out"),
        *format_needs(samples_path, "samples", "--samples"),
        *view_needs(foxglove_port, plot_live),
    )
    from beaksense.batch import BatchOptions

    user_cfg = load_user_config_or_exit(config_path)
    extra: list[Any] = []
    if replay_speed is not None or foxglove_port is not None or plot_live:
        if len(paths) > 1:
            raise click.UsageError(
                f"--replay, --foxglove and --plot-live take one LOG, got {len(paths)}"
            )
        from beaksense.io.foxglove import ReplayPacer

        try:
            extra.append(ReplayPacer(1.0 if replay_speed is None else replay_speed))
        except BeaksenseError as exc:
            raise click.ClickException(str(exc)) from exc
        extra += view_sinks(foxglove_port, foxglove_host, plot_live)
        mode = "streaming"  # sample by sample, every sink in step
    options = BatchOptions(user_cfg, force, mode, not no_gravity, threshold, topic)
    if len(paths) == 1:
        _single(
            paths[0], options, as_json, plot_path, out_path, samples_path, extra, stamp_start_ns
        )
        return
    _many(paths, options, as_json, jobs)


def _expand(logs: tuple[Path, ...]) -> list[Path]:
    """The LOG arguments, quoted glob patterns expanded (sorted); an unmatched one is an error.

    A match that is the metadata sidecar of a CSV recording (``run.csv.toml`` beside
    ``run.csv``) is left out: it belongs to its recording; so is a sidecar named beside its
    recording (``beaksense estimate runs/*`` expanded by the shell). A ``.toml`` named
    alone stays, and is refused as not a recording.
    """
    from beaksense.io.provenance import SIDECAR_SUFFIX  # start-up: kept out of --help

    paths: list[Path] = []
    for log in logs:
        text = str(log)
        if not log.exists() and glob.has_magic(text):
            found = sorted(glob.glob(text))
            if not found:
                raise click.UsageError(f"LOG pattern {text!r} matches no file")
            kept = [
                Path(f)
                for f in found
                if not (
                    f.lower().endswith(".csv" + SIDECAR_SUFFIX)
                    and Path(f[: -len(SIDECAR_SUFFIX)]).is_file()
                )
            ]
            if not kept:
                raise click.UsageError(
                    f"LOG pattern {text!r} matches only metadata sidecars of recordings"
                )
            paths.extend(kept)
        else:
            paths.append(log)
    # a shell expands runs/* itself: a sidecar listed beside its own recording belongs to it
    named = {p.absolute() for p in paths}
    paths = [
        p
        for p in paths
        if not (
            p.name.lower().endswith(".csv" + SIDECAR_SUFFIX)
            and p.with_name(p.name[: -len(SIDECAR_SUFFIX)]).absolute() in named
        )
    ]
    return paths


def _single(
    log: Path,
    options: Any,
    as_json: bool,
    plot_path: Path | None,
    out_path: Path | None,
    samples_path: Path | None,
    extra: list[Any] | None = None,
    stamp_start_ns: int = 0,
) -> None:
    """One LOG: the events as a table (or JSON), the outputs written; an output given as
    ``-`` goes to standard output, and the table then to stderr."""
    from beaksense.batch import run_file

    piped = is_stdout(out_path) or is_stdout(samples_path)
    try:
        with (
            output_path(out_path, ".mcap") as out_file,
            output_path(samples_path, ".csv") as samples_file,
        ):
            cfg, run, notes = run_file(
                log,
                options,
                out_mcap=out_file,
                keep=plot_path is not None,
                samples_path=samples_file,
                sinks=extra or [],
                stamp_start_ns=stamp_start_ns,
            )
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    echo = echo_info(as_json or piped)
    for note in [*notes, *run.warnings]:
        click.echo(f"warning: {note}", err=True)
    events, n_samples = run.events, run.n_samples
    if as_json:
        echo_json({"events": [e.to_json() for e in events]})
    else:
        name = "<stdin>" if str(log) == "-" else log
        echo(
            f"# {name}: {n_samples} samples, {len(events)} contact event(s), "
            f"estimator: {_estimator_name(cfg.estimator.method, not options.gravity_compensation)}"
        )
        echo(f"# sensor configuration: {cfg.source}")
        echo(
            f"{'#':>3} {'impact [s]':>10} {'estimate [s]':>12} {'x_c [mm]':>9} "
            f"{'F_c [N]':>8} {'valid':>5} {'release [s]':>11}"
        )
        for i, e in enumerate(events, 1):
            echo(
                f"{i:>3} {_fmt(e.impact_time_s, 1, '.3f'):>10} "
                f"{_fmt(e.estimate_time_s, 1, '.3f'):>12} "
                f"{_fmt(e.contact_point_m, 1e3):>9} {_fmt(e.force_n, 1, '.4f'):>8} "
                f"{'yes' if e.valid else 'no':>5} {_fmt(e.release_time_s, 1, '.3f'):>11}"
            )
    where = {"-": "standard output"}
    if out_path is not None:
        click.echo(f"MCAP written to {where.get(str(out_path), out_path)}", err=as_json or piped)
    if samples_path is not None:
        click.echo(
            f"per-sample outputs written to {where.get(str(samples_path), samples_path)}",
            err=as_json or piped,
        )
    if plot_path is not None:
        from beaksense.io.output import atomic_path  # start-up: kept out of --help
        from beaksense.plotting import plot_estimate

        assert run.recording is not None and run.result is not None  # kept for the plot
        with atomic_path(plot_path) as tmp:
            plot_estimate(run.recording, run.result, tmp)
        click.echo(f"plot written to {plot_path}", err=as_json or piped)


def _many(paths: list[Path], options: Any, as_json: bool, jobs: int) -> None:
    """Every recording, ``jobs`` at a time, then one table (or JSON document)."""
    from beaksense.batch import estimate_files

    results = estimate_files(paths, options, jobs=jobs, progress=_progress)
    for r in results:
        for note in r["warnings"]:
            click.echo(f"warning: {r['path']}: {note}", err=True)
    failed = [r for r in results if "error" in r]
    if as_json:
        echo_json({"files": results})
    else:
        _summary_table(results)
    if failed:
        for r in failed:
            click.echo(f"error: {r['error']}", err=True)
        raise click.exceptions.Exit(1)


def _progress(items: Any) -> Any:
    """The items, with a progress bar on a terminal's stderr.

    A click progress bar must be entered as a context manager: the generator enters it
    and closes it when the items are exhausted (or the loop is left).
    """

    if not sys.stderr.isatty():
        yield from items
        return
    with click.progressbar(items, label="estimating", file=sys.stderr) as bar:
        yield from bar


def _summary_table(results: list[dict[str, Any]]) -> None:
    """One row per contact event of every recording (a row of dashes for none)."""
    width = max(len("file"), *(len(r["path"]) for r in results))
    n_events = sum(len(r.get("events", [])) for r in results)
    click.echo(f"# {len(results)} recordings, {n_events} contact event(s)")
    click.echo(
        f"{'file':<{width}} {'samples':>8} {'#':>3} {'impact [s]':>10} {'x_c [mm]':>9} "
        f"{'F_c [N]':>8} {'valid':>5} {'release [s]':>11}"
    )
    for r in results:
        if "error" in r:
            click.echo(f"{r['path']:<{width}} {'error':>8}")
            continue
        if not r["events"]:
            click.echo(f"{r['path']:<{width}} {r['samples']:>8} {'-':>3}")
        for i, e in enumerate(r["events"], 1):
            click.echo(
                f"{r['path']:<{width}} {r['samples']:>8} {i:>3} "
                f"{_fmt(e['impact_time_s'], 1, '.3f'):>10} "
                f"{_fmt(e['contact_point_m'], 1e3):>9} {_fmt(e['force_n'], 1, '.4f'):>8} "
                f"{'yes' if e['valid'] else 'no':>5} {_fmt(e['release_time_s'], 1, '.3f'):>11}"
            )
