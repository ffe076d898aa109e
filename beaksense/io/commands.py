"""I/O subcommands: ``convert``, ``info``, ``live``, ``emulate``, ``calibrate-gauges``,
``rezero``, ``threshold``. Registered on the main group by :func:`register`."""

from __future__ import annotations

from pathlib import Path

import click

from beaksense.config import SensorConfig, load_config
from beaksense.errors import BeaksenseError

_CONFIG = click.option(
    "--config",
    "config_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Sensor configuration TOML; its [calibration] converts raw readings.",
)


def _load(config_path: Path | None) -> SensorConfig:
    try:
        return load_config(config_path)
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc


@click.command("convert")
@click.argument("src", type=click.Path(dir_okay=False, path_type=Path))
@click.argument("dst", type=click.Path(dir_okay=False, path_type=Path))
@_CONFIG
@click.option(
    "--raw", is_flag=True, help="Write DST as a raw CSV (gauge1_raw, ...) instead of a §4 log."
)
def convert_cmd(src: Path, dst: Path, config_path: Path | None, raw: bool) -> None:
    """Convert a recording between §4 CSV, raw CSV, Parquet and MCAP (by extension)."""
    from beaksense.io.formats import read_recording, write_recording

    cfg = _load(config_path)
    try:
        rec = read_recording(src, cfg)
        write_recording(rec, dst, cfg, fmt="raw-csv" if raw else None)
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    click.echo(f"{src} -> {dst}: {len(rec)} samples, {len(rec.extras)} extra column(s)")


@click.command("info")
@click.argument("path", type=click.Path(dir_okay=False, path_type=Path))
@_CONFIG
def info_cmd(path: Path, config_path: Path | None) -> None:
    """Format, sample count and time span of a recording; topics and types of an MCAP."""
    from beaksense.io.formats import detect_format, iter_samples
    from beaksense.io.mcap_io import mcap_summary

    cfg = _load(config_path)
    try:
        fmt = detect_format(path)
        n, t0, t1 = 0, None, None
        for s in iter_samples(path, cfg, fmt):
            if t0 is None:
                t0 = s[0]
            t1 = s[0]
            n += 1
        click.echo(f"{path}: format {fmt}, {n} samples, t = {t0} .. {t1} s")
        if fmt == "mcap":
            click.echo(f"{'topic':<30} {'message type':<36} {'messages':>9}")
            for topic, schema, count in mcap_summary(path):
                click.echo(f"{topic:<30} {schema:<36} {count:>9}")
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc


def register(group: click.Group) -> None:
    """Add the I/O commands to the ``beaksense`` group."""
    for cmd in _COMMANDS:
        group.add_command(cmd)


_COMMANDS: list[click.Command] = [convert_cmd, info_cmd]
