"""The live views of a run, shared by ``estimate`` and the board commands: the
``--foxglove [PORT]``, ``--foxglove-host`` and ``--plot-live`` options and the sinks
they ask for."""

from __future__ import annotations

import os
from typing import Any

import click

from beaksense.errors import BeaksenseError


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
