"""Contact events, contact point and force from a recording: ``estimate``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import click

from beaksense.cli.io import view_options, view_sinks
from beaksense.cli.options import config_option, load_config_or_exit
from beaksense.errors import BeaksenseError

CONFIG_OPTION = config_option()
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
@click.argument("log", type=click.Path(path_type=Path))
@CONFIG_OPTION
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
    help="Write a PNG of raw/filtered moments, the impact and the estimates.",
)
@click.option("--no-gravity", is_flag=True, help="Use the K = 0 baseline estimator.")
@click.option(
    "--threshold", type=float, default=None, help="Impact threshold γ [N·m] (overrides config)."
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
    help="Write an MCAP with the raw samples, the valid estimates and the events.",
)
@click.option(
    "--samples",
    "samples_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write one row per sample (t, phase, reason, x_c, F and their 1σ, filtered "
    "moments, residue, threshold) to a .csv or .parquet file.",
)
@click.option(
    "--replay",
    "replay_speed",
    type=float,
    is_flag=False,
    flag_value=1.0,
    default=None,
    metavar="[SPEED]",
    help="Play the file sample by sample at SPEED times its own pace (default 1, real time), "
    "for a live view; --foxglove and --plot-live imply it.",
)
@view_options
def estimate(
    log: Path,
    config_path: Path | None,
    as_json: bool,
    plot_path: Path | None,
    no_gravity: bool,
    threshold: float | None,
    mode: str,
    out_path: Path | None,
    samples_path: Path | None,
    replay_speed: float | None,
    foxglove_port: int | None,
    foxglove_host: str,
    plot_live: bool,
) -> None:
    """Detect contacts in LOG and estimate contact point and force.

    LOG may be a log CSV (docs/log-format.md), a raw CSV (converted with the config's
    [calibration]), Parquet, MCAP or a rosbag2 directory. The three reading modes give the
    same events.
    """
    from beaksense.runner import estimate_file

    cfg = _load(config_path)
    extra: list = []
    if replay_speed is not None or foxglove_port is not None or plot_live:
        from beaksense.io.foxglove import ReplayPacer

        try:
            extra.append(ReplayPacer(1.0 if replay_speed is None else replay_speed))
        except BeaksenseError as exc:
            raise click.ClickException(str(exc)) from exc
        extra += view_sinks(foxglove_port, foxglove_host, plot_live)
        mode = "streaming"  # sample by sample, every sink in step
    try:
        run = estimate_file(
            log,
            cfg,
            mode,
            gravity_compensation=not no_gravity,
            threshold_nm=threshold,
            out_mcap=out_path,
            keep=plot_path is not None,
            samples_path=samples_path,
            sinks=extra,
        )
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    events, n_samples = run.events, run.n_samples
    if as_json:
        doc = {"events": [e.to_json() for e in events]}
        click.echo(json.dumps(doc, indent=2, allow_nan=False))
    else:
        click.echo(
            f"# {log}: {n_samples} samples, {len(events)} contact event(s), "
            f"estimator: {_estimator_name(cfg.estimator.method, no_gravity)}"
        )
        click.echo(
            f"{'#':>3} {'impact [s]':>10} {'estimate [s]':>12} {'x_c [mm]':>9} "
            f"{'F_c [N]':>8} {'valid':>5} {'release [s]':>11}"
        )
        for i, e in enumerate(events, 1):
            click.echo(
                f"{i:>3} {_fmt(e.impact_time_s, 1, '.3f'):>10} "
                f"{_fmt(e.estimate_time_s, 1, '.3f'):>12} "
                f"{_fmt(e.contact_point_m, 1e3):>9} {_fmt(e.force_n, 1, '.4f'):>8} "
                f"{'yes' if e.valid else 'no':>5} {_fmt(e.release_time_s, 1, '.3f'):>11}"
            )
    if out_path is not None:
        click.echo(f"MCAP written to {out_path}", err=as_json)
    if samples_path is not None:
        click.echo(f"per-sample outputs written to {samples_path}", err=as_json)
    if plot_path is not None:
        from beaksense.plotting import plot_estimate

        plot_estimate(run.recording, run.result, plot_path)
        click.echo(f"plot written to {plot_path}", err=as_json)
