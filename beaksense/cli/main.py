"""The ``beaksense`` command group and its console-script entry point.

Every command lives in a topic module of :mod:`beaksense.cli` and is registered here::

    model      config show, frequencies
    estimate   estimate
    simulate   simulate, synthesize, control-report
    io         convert, info, live, emulate
    calibrate  calibrate-gauges, rezero, calibrate-threshold
    report     reproduce, demo
"""

from __future__ import annotations

import sys

import click

from beaksense import __version__
from beaksense.cli import calibrate, estimate, io, model, report, simulate
from beaksense.errors import BeaksenseError


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="beaksense")
def cli() -> None:
    """Contact events, contact point and force from two strain gauges on a flexible beam."""


COMMANDS: tuple[click.Command, ...] = (
    model.config_group,
    model.frequencies,
    estimate.estimate,
    simulate.simulate_cmd,
    simulate.synthesize,
    simulate.control_report,
    io.convert_cmd,
    io.info_cmd,
    io.live_cmd,
    io.emulate_cmd,
    calibrate.calibrate_gauges_cmd,
    calibrate.rezero_cmd,
    calibrate.threshold_cmd,
    report.reproduce,
    report.demo,
)
for _command in COMMANDS:
    cli.add_command(_command)


def main() -> None:
    """Console-script entry point: run :data:`cli` on ``sys.argv`` and exit with its status."""
    try:
        cli(standalone_mode=True)
    except BeaksenseError as exc:  # pragma: no cover - commands convert these already
        click.echo(f"error: {exc}", err=True)
        sys.exit(2)
