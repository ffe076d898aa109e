"""Recordings and the sensor board: ``convert``, ``info``, ``live``, ``emulate``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from beaksense.cli.options import (
    CALIBRATION_CONFIG_HELP,
    NON_NEGATIVE,
    POSITIVE,
    SEED,
    check_outputs_or_exit,
    config_option,
    echo_json,
    finite,
    force_option,
    format_needs,
    is_stdout,
    json_option,
    load_config_or_exit,
    load_user_config_or_exit,
    output_path,
    require_extras_or_exit,
    resolve_config_or_exit,
    shown,
    stamp_start_option,
    topic_option,
    view_needs,
)
from beaksense.errors import BeaksenseError

_CONFIG = config_option(CALIBRATION_CONFIG_HELP)

_load = load_config_or_exit


def view_options(f: Any) -> Any:
    """``--foxglove [PORT]``, ``--foxglove-host`` and ``--plot-live``: the live views."""
    f = click.option(
        "--plot-live",
        is_flag=True,
        help="Show the signals, estimates (±1σ) and events in a matplotlib window.",
    )(f)
    f = click.option(
        "--foxglove-host",
        default="127.0.0.1",
        show_default=True,
        help="Address the Foxglove server binds (0.0.0.0: reachable from other machines).",
    )(f)
    return click.option(
        "--foxglove",
        "foxglove_port",
        type=click.IntRange(0, 65535),
        is_flag=False,
        flag_value=8765,
        default=None,
        metavar="[PORT]",
        help="Serve samples, filtered moments, phase, estimates and events over the Foxglove "
        "WebSocket protocol on PORT (default 8765), to clients of either subprotocol name: "
        "foxglove.sdk.v1 (current Foxglove and Lichtblick) or foxglove.websocket.v1 (older "
        "Foxglove Studio, Lichtblick 1.21 and older). "
        "Layout for the app's Import from file: foxglove/beaksense-layout.foxglove.json in "
        "the source repository.",
    )(f)


def view_sinks(foxglove_port: int | None, foxglove_host: str, plot_live: bool) -> list[Any]:
    """The live-view sinks the options ask for (a clear error if one cannot start)."""
    sinks: list[Any] = []
    try:
        if foxglove_port is not None:
            from beaksense.io.foxglove import FoxgloveSink

            fox = FoxgloveSink(foxglove_port, foxglove_host)
            sinks.append(fox)
            where = (
                f" (listening on all interfaces: from another machine, ws://<this machine's "
                f"address>:{fox.port})"
                if fox.all_interfaces
                else ""
            )
            click.echo(f"# Foxglove: open {fox.url}{where}", err=True)
        if plot_live:
            from beaksense.io.plot_live import LivePlotSink

            plot = LivePlotSink()
            sinks.append(plot)
            if not plot.shows_window:
                import os

                asked = os.environ.get("MPLBACKEND", "")
                also = f", MPLBACKEND={asked!r}" if asked.lower() not in ("", plot.backend) else ""
                click.echo(
                    f"warning: --plot-live: matplotlib backend {plot.backend!r} cannot open a "
                    f"window (no display?{also}); nothing is shown",
                    err=True,
                )
    except BeaksenseError as exc:
        for sink in sinks:
            sink.close()
        raise click.ClickException(str(exc)) from exc
    return sinks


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


@click.command("live")
@click.option("--port", required=True, help="Serial device (e.g. /dev/ttyUSB0 or a pty link).")
@click.option(
    "--baud",
    type=click.IntRange(1, 100_000_000),
    default=115200,
    show_default=True,
    help="Baud rate, in [1, 1e8].",
)
@_CONFIG
@click.option(
    "--record",
    "record_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Record every accepted sample to this .csv (raw CSV; --si for the log CSV in SI "
    "units) or .mcap (ROS 2 messages stamped with host time, with estimates and events), "
    "locked against a second recorder.",
)
@click.option(
    "--si",
    is_flag=True,
    help="Record the calibrated log CSV (docs/log-format.md) instead of raw readings.",
)
@click.option("--duration", type=POSITIVE, default=None, help="Stop after this many seconds (> 0).")
@click.option(
    "--exit-after-idle",
    type=POSITIVE,
    default=None,
    help="Stop after this many seconds without data (device gone or silent).",
)
@click.option(
    "--fsync-interval",
    type=NON_NEGATIVE,
    default=1.0,
    show_default=True,
    help="Seconds between fsyncs [s], >= 0.",
)
@click.option("--acks", is_flag=True, help="Print 'ack N' to stderr after each flush.")
@click.option(
    "--summary",
    "summary_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write the counters and events as JSON to this .json file at the end.",
)
@click.option(
    "--json",
    "as_json",
    is_flag=True,
    help='Stream JSON lines on stdout, one object per line, flushed: {"type": '
    '"impact", ...} at each impact, {"type": "event", ...} at each contact event '
    '(the fields of docs/log-format.md), {"type": "summary", ...} at the end (the '
    "counters and events of --summary); every other line goes to stderr.",
)
@force_option
@view_options
@click.option(
    "--control",
    type=click.Choice(["force"]),
    default=None,
    help="Close the loop: regulate the contact force through the board's motor command "
    "(docs/control.md); the board must take command lines (docs/live-protocol.md).",
)
@click.option(
    "--force-n",
    type=POSITIVE,
    default=None,
    help="--control force: setpoint F_ref [N], > 0 (default [control] force_n).",
)
@click.option(
    "--hold-s",
    type=NON_NEGATIVE,
    default=None,
    help="--control force: release this long after the impact [s] (default: hold to the end).",
)
@click.option(
    "--approach-after",
    type=NON_NEGATIVE,
    default=0.3,
    show_default=True,
    help="--control force: start the approach this long after the first sample [s].",
)
def live_cmd(
    port: str,
    baud: int,
    config_path: Path | None,
    record_path: Path | None,
    si: bool,
    duration: float | None,
    exit_after_idle: float | None,
    fsync_interval: float,
    acks: bool,
    summary_path: Path | None,
    as_json: bool,
    force: bool,
    foxglove_port: int | None,
    foxglove_host: str,
    plot_live: bool,
    control: str | None,
    force_n: float | None,
    hold_s: float | None,
    approach_after: float,
) -> None:
    """Read the sensor board's line protocol, print contact events live, record samples.

    On a full disk the recording is cut back to its last whole line and stops, with a
    message; estimation goes on. A --record file ending in .mcap is an MCAP of ROS 2
    messages stamped with the host's clock (board time kept in Sample.t and t_board_s),
    with the estimates and events.

    With --control force it also closes the loop: approach, regulate the estimated contact
    force to --force-n through one motor command line per sample, release.

    With --json, stdout carries JSON lines alone (impacts, events, the summary at the end);
    status lines, diagnostics and warnings go to stderr.
    """
    import signal
    import sys

    check_outputs_or_exit(
        [("--record", record_path, "live-record"), ("--summary", summary_path, "json")],
        [config_path, Path(port)],
        force,
    )
    require_extras_or_exit(
        ("serial", "live (a serial port)"),
        *format_needs(record_path, "live-record", "--record"),
        *view_needs(foxglove_port, plot_live),
    )
    from beaksense.io.live import Recorder, run_serial
    from beaksense.io.live import echo_stdout as echo_text
    from beaksense.runner import LiveSession

    echo_stdout = _echo_stderr if as_json else echo_text
    cfg = _load(config_path)
    recorder = None
    extra: list[Any] = []
    if record_path is not None and record_path.suffix.lower() == ".mcap":
        from beaksense.io.mcap_io import LiveMcapSink
        from beaksense.io.output import open_locked

        try:
            stream = open(open_locked(record_path, force), "wb")  # noqa: SIM115 - sink closes
            sink = LiveMcapSink(
                stream,
                cfg,
                f"beaksense live from {port}",
                fsync_interval_s=fsync_interval,
                on_error=echo_stdout,
            )
            extra.append(sink)
        except BeaksenseError as exc:
            raise click.ClickException(str(exc)) from exc
    elif record_path is not None:
        try:
            recorder = Recorder(
                record_path,
                cfg,
                "si" if si else "raw",
                fsync_interval,
                comments=(f"beaksense live recording from {port}", f"config: {cfg.source}"),
                force=force,
                on_error=echo_stdout,
            )
        except BeaksenseError as exc:
            raise click.ClickException(str(exc)) from exc
    extra += view_sinks(foxglove_port, foxglove_host, plot_live)
    if as_json:
        extra.append(JsonLinesSink(sys.stdout))
    if control is None:
        session: Any = LiveSession(cfg, recorder, echo_stdout, sinks=extra)
    else:
        import math

        from beaksense.control.live import ControlledSession

        f_ref = cfg.control.force_n if force_n is None else force_n
        if not (math.isfinite(f_ref) and 0 < f_ref < cfg.control.force_limit_n):
            raise click.BadParameter(
                f"{f_ref} N must lie in (0, [control] force_limit_n = "
                f"{cfg.control.force_limit_n}) N",
                param_hint="--force-n",
            )
        session = ControlledSession(
            cfg,
            f_ref,
            math.inf if hold_s is None else hold_s,
            approach_after,
            recorder,
            echo_stdout,
            sinks=extra,
        )
    stop = {"now": False}

    def _stop(_signum: int, _frame: object) -> None:
        stop["now"] = True

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    echo_stdout(f"# listening on {port} at {baud} baud")
    try:
        run_serial(
            session,
            port,
            baud,
            duration,
            exit_after_idle,
            ack_stream=sys.stderr if acks else None,
            should_stop=lambda: stop["now"],
        )
    finally:
        events = session.finish()
    st = session.stats
    rej = ", ".join(f"{k} {v}" for k, v in st.rejected.items() if v) or "none"
    click.echo(
        f"# {st.received} samples received, {st.recorded} recorded ({st.durable} synced), "
        f"{st.rejected_total} lines rejected ({rej}), {st.gaps} gap(s) / "
        f"{st.missing_samples} missing sample(s), {st.resets} reset(s), "
        f"{st.reconnects} reconnect(s), {len(events)} contact event(s)"
        + (f", {st.clock_steps} board clock step(s)" if st.clock_steps else ""),
        err=as_json,
    )
    summary: dict[str, Any] = {"stats": st.to_json(), "events": [e.to_json() for e in events]}
    if control is not None:
        click.echo(
            f"# force control: {session.host.status()}, regulated "
            f"(estimated, last 0.5 s in contact) {session.regulated_force_n():.4f} N, "
            f"{session.commands_sent} command(s) sent, faults: "
            f"{', '.join(session.faults) or 'none'}",
            err=as_json,
        )
        summary["control"] = {
            "status": session.host.status(),
            "regulated_force_n": session.regulated_force_n(),
            "commands_sent": session.commands_sent,
            "faults": list(session.faults),
        }
    if as_json:
        JsonLinesSink(sys.stdout).write({"type": "summary", **summary})
    if summary_path is not None:
        from beaksense.io.output import atomic_write_text

        atomic_write_text(summary_path, session.summary_json(events) + "\n")


def _echo_stderr(line: str) -> None:
    """A status line on stderr, at once (``live --json``: stdout holds JSON lines alone)."""
    import sys

    sys.stderr.write(line + "\n")
    sys.stderr.flush()


class JsonLinesSink:
    """``live --json``: impacts and contact events as JSON lines on ``stream``, flushed.

    One object per line: ``{"type": "impact", "impact_time_s": ...}`` when a contact
    starts, ``{"type": "event", ...}`` (the event's fields, docs/log-format.md) when it is
    released or open at the end. A runner sink (see :mod:`beaksense.runner`).
    """

    def __init__(self, stream: Any) -> None:
        from beaksense.estimation.pipeline import Phase

        self.stream = stream
        self._settling = Phase.SETTLING
        self._last_phase: Any = None

    def write(self, doc: dict[str, Any]) -> None:
        """One JSON object as one line, flushed."""
        from beaksense.cli.options import json_text

        self.stream.write(json_text(doc, indent=None) + "\n")
        self.stream.flush()

    def on_sample(self, sample: Any, out: Any) -> None:
        phase = out.phase
        if phase != self._last_phase:
            if phase == self._settling:
                event = out.current_event
                t = event.impact_time_s if event is not None else sample[0]
                self.write({"type": "impact", "impact_time_s": t})
            self._last_phase = phase

    def on_event(self, event: Any) -> None:
        self.write({"type": "event", **event.to_json()})

    def close(self) -> None:
        """Nothing to close: the stream is the process's stdout."""


@click.command("emulate")
@click.option(
    "--pty",
    "link",
    required=True,
    type=click.Path(path_type=Path),
    help="Path of the symlink to the emulated device's pty (the reader opens it).",
)
@click.option(
    "--log",
    "log_path",
    type=click.Path(path_type=Path),  # a directory: a rosbag2 bag
    default=None,
    help="Play this recording (any format, a rosbag2 directory too); default: a synthetic grasp.",
)
@topic_option
@_CONFIG
@click.option(
    "--contact-mm",
    type=POSITIVE,
    default=240.0,
    show_default=True,
    help="Synthetic grasp x_c [mm], in the grasp zone (--model fe: where the object is).",
)
@click.option(
    "--noise-nm",
    type=finite(0.0, 1.0),
    default=2e-4,
    show_default=True,
    help="Synthetic gauge noise [N·m], in [0, 1].",
)
@click.option(
    "--speed",
    type=finite(0.0, 1000.0, min_open=True),
    default=1.0,
    show_default=True,
    help="Playback speed (1 = real time), in (0, 1000].",
)
@click.option(
    "--faults",
    default="",
    help="Comma-separated faults to inject once each, or 'all' "
    "(garbage, partial, overlong, field_count, non_numeric, checksum, duplicate, "
    "out_of_order, bad_time, gap, reset, disconnect). --model fe: lost_commands, "
    "late_commands, duplicated_commands, reordered_commands, stall, reset, watchdog, "
    "invalid_estimates, saturation, wild_sample, object_removed, object_moved, each as "
    "KIND[@SECONDS|@approach|@impact|@hold][:LENGTH_S] (default at 1.5 s).",
)
@click.option(
    "--seed", type=SEED, default=0, show_default=True, help="Seed of the fault placement (>= 0)."
)
@click.option("--adc", is_flag=True, help="Round gauge readings to integer counts.")
@click.option(
    "--connect-timeout",
    type=POSITIVE,
    default=30.0,
    show_default=True,
    help="Wait for a reader [s], > 0.",
)
@click.option(
    "--report",
    "report_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write what was sent (counts, and every good sample) as JSON (.json).",
)
@click.option(
    "--model",
    type=click.Choice(["playback", "fe"]),
    default="playback",
    show_default=True,
    help="playback: play a recording; fe: run the FE beak in real time as a board that "
    "takes motor command lines (closed loop with `live --control force`).",
)
@click.option(
    "--duration",
    type=finite(0.0, 3600.0, min_open=True),
    default=4.0,
    show_default=True,
    help="--model fe: simulated (= real) time [s], in (0, 3600].",
)
@click.option(
    "--servo",
    type=click.Choice(["config", "compliant", "rigid"]),
    default="config",
    show_default=True,
    help="--model fe: servo model (config: the one the configuration describes, rigid for "
    "[estimator] servo_compliance_rad_per_nm = 0, else k_s = 1/c; compliant: k_s = 0.6 "
    "N·m/rad).",
)
@click.option(
    "--object-stiffness",
    type=POSITIVE,
    default=None,
    help="--model fe: the object is a spring-damper of this stiffness [N/m] (default: rigid).",
)
@click.option(
    "--noise",
    type=click.Choice(["off", "typical"]),
    default="typical",
    show_default=True,
    help="--model fe: sensor noise preset.",
)
@click.option(
    "--protocol",
    "protocol_version",
    type=click.IntRange(1, 3),
    default=3,
    show_default=True,
    help="Line protocol version: 3 (CRC-32), 2 (CRC-16) or 1 (XOR checksum), as older boards send.",
)
@click.option(
    "--seq-bits",
    type=click.IntRange(8, 64),
    default=32,
    show_default=True,
    help="Width of the board's seq counter [bits], in [8, 64]: it wraps to 0 after "
    "2^bits - 1 (declared in its header line).",
)
@force_option
@view_options
def emulate_cmd(
    link: Path,
    log_path: Path | None,
    topic: str | None,
    config_path: Path | None,
    contact_mm: float,
    noise_nm: float,
    speed: float,
    faults: str,
    seed: int,
    adc: bool,
    connect_timeout: float,
    report_path: Path | None,
    foxglove_port: int | None,
    foxglove_host: str,
    plot_live: bool,
    model: str,
    duration: float,
    servo: str,
    object_stiffness: float | None,
    noise: str,
    protocol_version: int,
    seq_bits: int,
    force: bool,
) -> None:
    """Emulate the sensor board on a pseudo-terminal, playing a grasp at real speed.

    The --pty path must not exist, or be a link to a pseudo-terminal (left by an earlier
    run); anything else there is refused, never replaced.

    With --foxglove or --plot-live, the samples sent also run through the pipeline here
    and are shown as they go out.

    With --model fe the board is the FE beak in real time, with an object at --contact-mm,
    and it takes motor command lines; --faults then takes lost_commands, stall and reset,
    each as KIND or KIND@SECONDS (default at 1.5 s).
    """
    import json

    from beaksense.io.emulator import FAULT_KINDS, board_samples, check_pty_link, emulate

    check_outputs_or_exit([("--report", report_path, "json")], [log_path, config_path], force)
    require_extras_or_exit(*view_needs(foxglove_port, plot_live))
    try:
        check_pty_link(link)
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    if model == "fe":
        _emulate_fe(
            config_path,
            link,
            contact_mm,
            duration,
            servo,
            noise,
            faults,
            seed,
            connect_timeout,
            report_path,
            object_stiffness,
        )
        return
    cfg = _load(config_path)
    try:
        if log_path is not None:
            from beaksense.io.formats import read_recording

            rec = read_recording(log_path, cfg, topic=topic)
        else:
            from beaksense.synthetic import synthetic_grasp

            rec = synthetic_grasp(cfg, contact_mm / 1e3, noise_nm=noise_nm, seed=seed).recording
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    kinds = list(FAULT_KINDS) if faults == "all" else [f for f in faults.split(",") if f]
    unknown = [k for k in kinds if k not in FAULT_KINDS]
    if unknown:
        raise click.BadParameter(
            f"unknown fault(s) {', '.join(unknown)} (known: {', '.join(FAULT_KINDS)}, all)",
            param_hint="--faults",
        )
    views = view_sinks(foxglove_port, foxglove_host, plot_live)
    on_sent = None
    runner = None
    if views:
        from beaksense.estimation.pipeline import StreamingPipeline
        from beaksense.runner import Runner

        runner = Runner(StreamingPipeline(cfg), views)
        cols = board_samples(cfg, rec, adc)  # what the board sends, as a reader decodes it
        push = runner.push

        def on_sent(i: int) -> None:
            push((cols[0][i], cols[1][i], cols[2][i], cols[3][i], cols[4][i]))

    click.echo(f"# emulating {len(rec)} samples on {link} (waiting for a reader)")
    try:
        rep = emulate(
            cfg,
            rec,
            link,
            kinds,
            speed,
            seed,
            adc,
            connect_timeout,
            version=protocol_version,
            on_sent=on_sent,
            seq_bits=seq_bits,
        )
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    finally:
        if runner is not None:
            runner.finish()
    click.echo(
        f"# sent {rep.sent_good} good samples, injected {sum(rep.injected.values())} "
        f"fault(s): {json.dumps(rep.injected)}, {rep.expected_missing} seq number(s) missing"
    )
    if report_path is not None:
        doc = rep.to_json()
        doc["good"] = rep.good
        from beaksense.io.output import atomic_write_text

        atomic_write_text(report_path, json.dumps(doc) + "\n")


def _emulate_fe(
    cfg_path: Path | None,
    link: Path,
    contact_mm: float,
    duration: float,
    servo: str,
    noise: str,
    faults: str,
    seed: int,
    connect_timeout: float,
    report_path: Path | None,
    object_stiffness: float | None = None,
) -> None:
    """``emulate --model fe``: the closed-loop FE board."""
    import json

    from beaksense.sim.board import CONTROL_FAULT_KINDS, emulate_fe
    from beaksense.sim.closed_loop import servo_from_config, servo_mismatch
    from beaksense.sim.faults import check_kinds, parse_faults
    from beaksense.sim.sensors import NOISE_PRESETS, sensor_model_from_options
    from beaksense.sim.servo import ServoParams
    from beaksense.sim.simulator import SimulationParams
    from beaksense.sim.stepped import ObjectModel

    cfg = _load(cfg_path)
    try:
        plan = parse_faults(faults)
        check_kinds([f.kind for f in plan], CONTROL_FAULT_KINDS, "--model fe")
    except BeaksenseError as exc:
        raise click.BadParameter(str(exc), param_hint="--faults") from None
    sim_servo = servo_from_config(cfg) if servo == "config" else ServoParams(rigid=servo == "rigid")
    note = servo_mismatch(cfg, sim_servo)
    if note is not None:
        click.echo(f"warning: {note}", err=True)
    params = SimulationParams(
        servo=sim_servo,
        sensors=sensor_model_from_options({**NOISE_PRESETS[noise], "seed": seed}),
    )
    obj = ObjectModel() if object_stiffness is None else ObjectModel(object_stiffness)
    kind = (
        "rigid" if sim_servo.rigid else f"compliant (k_s = {sim_servo.stiffness_nm_rad:g} N·m/rad)"
    )
    what = "rigid" if obj.rigid else f"{obj.stiffness_n_per_m:g} N/m"
    click.echo(
        f"# FE board on {link}: object ({what}) at {contact_mm:g} mm, {kind} servo, "
        f"{noise} noise, {duration:g} s (waiting for a reader)"
    )
    try:
        rep = emulate_fe(
            cfg,
            link,
            contact_mm * 1e-3,
            duration,
            params=params,
            faults=plan,
            obj=obj,
            connect_timeout_s=connect_timeout,
        )
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    peak = max(rep.force_n) if rep.force_n else 0.0
    click.echo(
        f"# sent {rep.sent} samples, took {rep.commands_taken} command(s) "
        f"({rep.commands_missing} missing, {rep.commands_dropped} dropped, "
        f"{sum(rep.commands_rejected.values())} rejected), watchdog trips "
        f"{rep.watchdog_trips}, resets {rep.resets}, stalls {rep.stalls}; true force: "
        f"peak {peak:.4f} N, final {rep.force_n[-1]:.4f} N"
    )
    if report_path is not None:
        from beaksense.io.output import atomic_write_text

        atomic_write_text(report_path, json.dumps(rep.to_json()) + "\n")
