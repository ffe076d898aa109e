"""The sensor board, live: ``live`` (read its line protocol, print contact events, record
samples, optionally hold a grasp under force control) and its ``--json`` sink."""

from __future__ import annotations

import math
import signal
import sys
from pathlib import Path
from typing import Any

import click

from beaksense.cli.options import (
    CALIBRATION_CONFIG_HELP,
    NON_NEGATIVE,
    POSITIVE,
    check_outputs_or_exit,
    config_option,
    force_option,
    format_needs,
    json_text,
    load_config_or_exit,
    require_extras_or_exit,
    view_needs,
)
from beaksense.cli.views import view_options, view_sinks
from beaksense.errors import BeaksenseError

_CONFIG = config_option(CALIBRATION_CONFIG_HELP)

_load = load_config_or_exit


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
        from beaksense.io.output import open_locked  # start-up: kept out of --help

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
        from beaksense.io.output import atomic_write_text  # start-up: kept out of --help

        atomic_write_text(summary_path, session.summary_json(events) + "\n")


def _echo_stderr(line: str) -> None:
    """A status line on stderr, at once (``live --json``: stdout holds JSON lines alone)."""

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
