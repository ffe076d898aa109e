"""Command-line interface: ``beaksense SUBCOMMAND``."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import click
import numpy as np

from beaksense import __version__
from beaksense.cli.options import config_option, load_config_or_exit
from beaksense.config import format_config
from beaksense.errors import BeaksenseError

CONFIG_OPTION = config_option()
_load = load_config_or_exit


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="beaksense")
def cli() -> None:
    """Contact events, contact point and force from two strain gauges on a flexible beam."""


@cli.group("config")
def config_group() -> None:
    """Sensor configuration files."""


@config_group.command("show")
@click.argument("file", required=False, type=click.Path(dir_okay=False, path_type=Path))
def config_show(file: Path | None) -> None:
    """Print the resolved configuration of FILE (or the prototype) with derived quantities."""
    click.echo(format_config(_load(file)))


@cli.command()
@CONFIG_OPTION
@click.option("--points", default=15, show_default=True, help="Number of λ values in the table.")
@click.option("--factor", default=7.0, show_default=True, help="ω1,min / ωc ratio for the cut-off.")
def frequencies(config_path: Path | None, points: int, factor: float) -> None:
    """Contact-mode frequencies ω1..ω3 over λ = x_c/L and the recommended low-pass cut-off."""
    from beaksense.model.modes import (
        contact_frequency_table,
        first_mode_range,
        free_cantilever_frequencies,
    )

    cfg = _load(config_path)
    L = cfg.length_m
    x2 = cfg.gauges.x2_m
    ratios = np.linspace(x2 / L, 1.0, points)
    table = contact_frequency_table(cfg, ratios, 3)
    click.echo(f"# contact-mode natural frequencies, beam pinned at x_c ({cfg.source})")
    click.echo(
        f"{'lambda':>8} {'x_c [mm]':>9} {'w1 [rad/s]':>11} {'w2 [rad/s]':>11} {'w3 [rad/s]':>11}"
    )
    for r, row in zip(ratios, table, strict=True):
        click.echo(f"{r:8.4f} {r * L * 1e3:9.2f} {row[0]:11.2f} {row[1]:11.2f} {row[2]:11.2f}")
    free = free_cantilever_frequencies(cfg, 3)
    click.echo(f"free cantilever: w1..w3 = {free[0]:.2f}, {free[1]:.2f}, {free[2]:.2f} rad/s")
    lo, hi, lam_hi = first_mode_range(cfg, 0.3, 1.0)
    click.echo(
        f"w1 over lambda in [0.3, 1]: [{lo:.1f}, {hi:.1f}] rad/s (max at lambda = {lam_hi:.4f})"
    )
    glo, ghi, _ = first_mode_range(cfg, x2 / L, 1.0)
    click.echo(
        f"w1 over the grasp zone [x2, L] = [{x2 * 1e3:.2f}, {L * 1e3:.1f}] mm: "
        f"[{glo:.1f}, {ghi:.1f}] rad/s"
    )
    click.echo(
        f"recommended low-pass cut-off: w1,min / {factor:g} = {glo / factor:.2f} rad/s "
        f"(configured: {cfg.estimator.cutoff_rad_s:g} rad/s)"
    )


def _fmt(value: float | None, scale: float = 1.0, spec: str = ".2f") -> str:
    if value is None or not math.isfinite(value):
        return "-"
    return format(value * scale, spec)


@cli.command()
@click.argument("log", type=click.Path(dir_okay=False, path_type=Path))
@CONFIG_OPTION
@click.option(
    "--json", "as_json", is_flag=True, help="Print the DESIGN §4 JSON instead of a table."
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
    "--batch/--streaming",
    default=False,
    show_default=True,
    help="Vectorised batch path or sample-by-sample streaming path (same results).",
)
@click.option(
    "--out",
    "out_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write an MCAP with the raw samples, the valid estimates and the events.",
)
def estimate(
    log: Path,
    config_path: Path | None,
    as_json: bool,
    plot_path: Path | None,
    no_gravity: bool,
    threshold: float | None,
    batch: bool,
    out_path: Path | None,
) -> None:
    """Detect contacts in LOG and estimate contact point and force.

    LOG may be a §4 CSV, a raw CSV (converted with the config's [calibration]), Parquet or
    MCAP. Without --plot or --batch the file is streamed in constant memory.
    """
    from beaksense.estimation.pipeline import run_batch, run_streaming
    from beaksense.io.formats import iter_samples, read_recording

    cfg = _load(config_path)
    gravity = not no_gravity
    rec = None
    try:
        if batch or plot_path is not None:
            rec = read_recording(log, cfg)
            run = run_batch if batch else run_streaming
            result = run(cfg, rec, gravity_compensation=gravity, threshold_nm=threshold)
            events = result.events
            n_samples = len(rec)
            if out_path is not None:
                from beaksense.io.mcap_io import write_mcap_with_estimates

                write_mcap_with_estimates(rec, result, out_path)
        else:
            from beaksense.io.streaming import stream_estimate

            n_samples, events = stream_estimate(
                cfg, iter_samples(log, cfg), gravity, threshold, out_path, str(log)
            )
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    if as_json:
        doc = {"events": [e.to_json() for e in events]}
        click.echo(json.dumps(doc, indent=2, allow_nan=False))
    else:
        click.echo(
            f"# {log}: {n_samples} samples, {len(events)} contact event(s), "
            f"estimator: {'K = 0 baseline' if no_gravity else 'gravity-aware (eqs. 10-12)'}"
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
    if plot_path is not None:
        from beaksense.plotting import plot_estimate

        plot_estimate(rec, result, plot_path)
        click.echo(f"plot written to {plot_path}", err=as_json)


@cli.command()
@click.option("--contact-mm", default=240.0, show_default=True, help="Contact point x_c [mm].")
@click.option(
    "--push-deg", default=3.0, show_default=True, help="Motor push past first contact [deg]."
)
@click.option(
    "--theta-l-deg", default=0.0, show_default=True, help="Lower-mandible attitude [deg]."
)
@click.option("--noise-nm", default=0.0, show_default=True, help="Gauge white-noise σ [N·m].")
@click.option("--seed", default=0, show_default=True)
@CONFIG_OPTION
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), required=True)
def synthesize(
    contact_mm: float,
    push_deg: float,
    theta_l_deg: float,
    noise_nm: float,
    seed: int,
    config_path: Path | None,
    out: Path,
) -> None:
    """Write a synthetic grasp built from the model (not the FE simulator) as a §4 log."""
    from beaksense.io.logs import write_log_csv
    from beaksense.synthetic import synthetic_grasp

    cfg = _load(config_path)
    try:
        g = synthetic_grasp(
            cfg,
            contact_mm / 1e3,
            math.radians(push_deg),
            math.radians(theta_l_deg),
            noise_nm=noise_nm,
            seed=seed,
        )
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    write_log_csv(
        g.recording,
        out,
        comments=[
            "synthetic grasp from the beaksense model (quasi-static eq. 8 + decaying contact mode)",
            f"true contact point {g.contact_point_m} m, final force {g.final_force_n:.6g} N, "
            f"first contact at {g.contact_time_s:.6g} s",
        ],
    )
    click.echo(f"wrote {len(g.recording)} samples to {out}")


@cli.command()
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("demo-output"),
    show_default=True,
)
def demo(out_dir: Path) -> None:
    """The main job on the built-in prototype: simulated grasps across the grasp zone."""
    from beaksense.demo import run_demo

    out_dir.mkdir(parents=True, exist_ok=True)
    run_demo(out_dir)


def _register_commands() -> None:
    """Add the commands defined in the other ``beaksense.cli`` modules."""
    from beaksense.cli import io, report, simulate

    io.register(cli)
    simulate.register(cli)
    report.register(cli)


_register_commands()


def main() -> None:
    """Console-script entry point."""
    try:
        cli(standalone_mode=True)
    except BeaksenseError as exc:  # pragma: no cover - commands convert these already
        click.echo(f"error: {exc}", err=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
