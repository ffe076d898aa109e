"""Recordings on disk: ``convert`` (between log CSV, raw CSV, Parquet and MCAP) and
``info`` (format, samples, time span, configuration and topics of a recording)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from beaksense.cli.options import (
    CALIBRATION_CONFIG_HELP,
    check_outputs_or_exit,
    config_option,
    echo_json,
    force_option,
    format_needs,
    is_stdout,
    json_option,
    load_user_config_or_exit,
    output_path,
    require_extras_or_exit,
    resolve_config_or_exit,
    shown,
    stamp_start_option,
    topic_option,
)
from beaksense.errors import BeaksenseError

_CONFIG = config_option(CALIBRATION_CONFIG_HELP)


@click.command("convert")
@click.argument("src", type=click.Path(allow_dash=True, path_type=Path))  # a dir: rosbag2
@click.argument("dst", type=click.Path(dir_okay=False, path_type=Path))
@_CONFIG
@click.option(
    "--raw", is_flag=True, help="Write DST as a raw CSV (gauge1_raw, ...) instead of a log CSV."
)
@topic_option
@stamp_start_option("DST")
@force_option
def convert_cmd(
    src: Path,
    dst: Path,
    config_path: Path | None,
    raw: bool,
    topic: str | None,
    stamp_start_ns: int,
    force: bool,
) -> None:
    """Convert a recording between log CSV, raw CSV, Parquet and MCAP (by extension).

    SRC may also be a rosbag2 directory. DST carries the configuration SRC carries (checked
    against --config, if given); when SRC carries none, DST carries --config, or none
    without it. Block by block, in constant memory; DST is written to a temporary file and
    renamed when complete, so a failure leaves no cut file. ``-`` as SRC reads a CSV from
    standard input; ``-`` as DST writes a log CSV (--raw: a raw CSV) to standard output,
    without the sidecar. --topic chooses the samples topic of an MCAP or rosbag2 SRC;
    --stamp-start puts an MCAP DST on a UNIX clock.
    """
    from beaksense.io.formats import convert_recording, is_stream

    check_outputs_or_exit([("DST", dst, "recording")], [src, config_path], force)
    if stamp_start_ns and (is_stdout(dst) or dst.suffix.lower() != ".mcap"):
        raise click.UsageError(f"--stamp-start sets the stamps of an MCAP DST, and {dst} is not")
    require_extras_or_exit(*format_needs(dst, "recording", "DST"))
    if raw and dst.suffix.lower() != ".csv" and not is_stdout(dst):
        raise click.ClickException(f"--raw: DST {dst} must end in .csv (a raw CSV)")
    _check_source(src)
    user = load_user_config_or_exit(config_path)
    if is_stream(src):  # nothing recorded: --config, or no configuration at all
        cfg = user
    else:
        cfg, recorded = resolve_config_or_exit(src, user, force)
        if not recorded:  # DST carries --config, else none: never the prototype's as if recorded
            cfg = user
    try:
        with output_path(dst, ".csv") as target:
            n, n_extras = convert_recording(
                src,
                target,
                cfg,
                fmt="raw-csv" if raw else None,
                topic=topic,
                stamp_start_ns=stamp_start_ns,
            )
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    click.echo(
        f"{src} -> {shown(dst)}: {n} samples, {n_extras} extra column(s)", err=is_stdout(dst)
    )


def _check_source(path: Path) -> None:
    """A recording to read: it exists, and is a rosbag2 directory if it is a directory."""
    if str(path) == "-":
        return
    from beaksense.io.formats import detect_format

    if not path.exists():
        raise click.ClickException(f"{path}: no such recording")
    if path.is_dir():
        try:
            detect_format(path)
        except BeaksenseError as exc:
            raise click.ClickException(str(exc)) from exc


@click.command("info")
@click.argument("path", type=click.Path(path_type=Path))
@_CONFIG
@click.option(
    "--force",
    is_flag=True,
    help="Use --config even where it disagrees with the configuration the recording "
    "carries (a warning, not an error).",
)
@topic_option
@json_option("the format, sample count, time span, configuration and topics")
def info_cmd(
    path: Path, config_path: Path | None, force: bool, topic: str | None, as_json: bool
) -> None:
    """Format, sample count and time span of a recording, the sensor configuration it
    carries; the topics (name, message type, message count) of an MCAP or a rosbag2 bag.

    PATH may also be a rosbag2 directory (sqlite3 or MCAP storage). The samples are counted
    on --topic (default /beaksense/samples, else the one topic ending in it). A --config
    whose sensor keys disagree with the configuration the recording carries is an error
    naming them (--force: a warning).
    """
    from beaksense.io.formats import detect_format, is_stream, iter_samples, read_provenance
    from beaksense.io.mcap_io import mcap_summary
    from beaksense.io.rosbag import rosbag_topics

    user = load_user_config_or_exit(config_path)
    cfg = user
    if user is not None and not is_stream(path):
        cfg = resolve_config_or_exit(path, user, force)[0]

    def listing(fmt: str) -> list[tuple[str, str, int]]:
        if fmt == "mcap":
            return list(mcap_summary(path))
        return rosbag_topics(path) if fmt == "rosbag2" else []

    early: list[tuple[str, str, int]] | None = None
    try:
        fmt = detect_format(path)
        try:  # listed first: they help choose --topic when the samples cannot be read
            # (not for a pipe or device: iter_samples refuses it before any open, which
            # for a FIFO without a writer would block)
            early = None if is_stream(path) else listing(fmt)
        except BeaksenseError:
            early = None  # the samples' reading names the problem
        n, t0, t1 = 0, None, None
        for s in iter_samples(path, cfg, fmt, topic=topic):
            if t0 is None:
                t0 = s[0]
            t1 = s[0]
            n += 1
        prov = read_provenance(path, fmt)
        topics = early if early is not None else listing(fmt)
    except BeaksenseError as exc:
        if early and not as_json:
            _echo_topics(early)
        raise click.ClickException(str(exc)) from exc
    c = None if prov is None else prov.config
    if as_json:
        recorded = None
        if prov is not None and c is not None:
            recorded = {
                "beaksense_version": prov.version,
                "length_m": c.length_m,
                "x2_m": c.gauges.x2_m,
                "flexural_rigidity_nm2": c.flexural_rigidity_nm2,
                "linear_density_kg_m": c.linear_density_kg_m,
            }
        doc: dict[str, Any] = {
            "path": str(path),
            "format": fmt,
            "samples": n,
            "t_start_s": t0,
            "t_end_s": t1,
            "sensor_configuration": recorded,
        }
        if fmt in ("mcap", "rosbag2"):
            doc["topics"] = [
                {"topic": topic, "message_type": schema, "messages": count}
                for topic, schema, count in topics
            ]
        echo_json(doc)
        return
    click.echo(f"{path}: format {fmt}, {n} samples, t = {t0} .. {t1} s")
    if prov is None or c is None:
        click.echo("sensor configuration: none recorded")
    else:
        click.echo(
            f"sensor configuration: recorded by beaksense {prov.version} "
            f"(L = {c.length_m * 1e3:g} mm, x2 = {c.gauges.x2_m * 1e3:g} mm, "
            f"EI = {c.flexural_rigidity_nm2:.4g} N·m², ρ = {c.linear_density_kg_m:.4g} kg/m)"
        )
    if fmt in ("mcap", "rosbag2"):
        _echo_topics(topics)


def _echo_topics(topics: list[tuple[str, str, int]]) -> None:
    """The topics table of ``info``: name, message type, message count."""
    click.echo(f"{'topic':<30} {'message type':<36} {'messages':>9}")
    for name, schema, count in topics:
        click.echo(f"{name:<30} {schema:<36} {count:>9}")
