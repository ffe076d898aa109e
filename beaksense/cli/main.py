"""The ``beaksense`` command group and its console-script entry point.

Every command lives in a topic module of :mod:`beaksense.cli` and is registered here, in
:data:`COMMANDS`, by name; its module is imported only when the command is looked up (run,
or listed by ``--help``), so that ``beaksense simulate`` does not pay for building the
options of the eighteen other commands::

    model      config show, frequencies
    estimate   estimate
    simulate   simulate, synthesize, control-report
    recordings convert, info
    live       live
    emulate    emulate
    calibrate  calibrate-gauges, rezero, calibrate-threshold
    report     reproduce, demo
    design     design, optimise, sweep
    validity   validity
    validation validate
    ros2       ros2 replay, ros2 live
"""

from __future__ import annotations

import contextlib
import errno
import importlib
import os
import sys
import warnings
from collections.abc import Iterator, Mapping

import click

from beaksense import __version__
from beaksense.errors import BeaksenseError, BeaksenseWarning


def one_line_error(exc: BaseException) -> str:
    """The one line a CLI failure prints after ``error:``, naming the file where known.

    A :class:`~beaksense.errors.BeaksenseError` carries its own message (file, key or
    option); an :class:`OSError` is its file and reason; anything else is an internal
    error, with a pointer to ``--debug``.
    """
    if isinstance(exc, BeaksenseError):
        return str(exc)
    if isinstance(exc, OSError):
        where = exc.filename if exc.filename is not None else "I/O"
        reason = exc.strerror or str(exc)
        if exc.errno == errno.ENOSPC:
            reason += " (the disk is full)"
        return f"{where}: {reason}"
    if isinstance(exc, MemoryError):
        return "out of memory (an input or parameter is too large); --debug shows where"
    text = " ".join(str(exc).split()) or "no message"
    return (
        f"internal error {type(exc).__name__}: {text} (please report it; --debug shows "
        "the traceback)"
    )


def _silence_stdout() -> None:
    """Point stdout at /dev/null, so that flushing it at exit cannot fail again."""

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # no real stdout (captured): nothing to silence
        pass


class BeaksenseGroup(click.Group):
    """The command group: every failure of a command becomes one line ``error: ...`` and
    a non-zero exit status, unless ``--debug`` asks for the traceback.

    Commands can also be registered lazily (:attr:`lazy_commands`: name →
    ``"module:attribute"`` under :mod:`beaksense.cli`), imported on first lookup.
    """

    lazy_commands: Mapping[str, str] = {}

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted({*self.commands, *self.lazy_commands})

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in self.commands and cmd_name in self.lazy_commands:
            module, _, attribute = self.lazy_commands[cmd_name].partition(":")
            command = getattr(importlib.import_module(f"beaksense.cli.{module}"), attribute)
            self.add_command(command, cmd_name)
        return super().get_command(ctx, cmd_name)

    def invoke(self, ctx: click.Context) -> object:
        with _warnings_as_lines():
            return self._invoke(ctx)

    def _invoke(self, ctx: click.Context) -> object:
        try:
            return super().invoke(ctx)
        except click.ClickException as exc:
            if ctx.params.get("debug") and exc.__cause__ is not None:
                import traceback  # start-up: only for --debug, it costs ~2 ms to import

                traceback.print_exception(exc.__cause__, file=sys.stderr)
            raise
        except (click.exceptions.Exit, click.Abort):
            raise
        except KeyboardInterrupt:
            raise click.Abort() from None
        except BrokenPipeError:
            # the reader of our output went away (``beaksense estimate … | head``): not an
            # error of the command; stop quietly, as Unix tools do
            _silence_stdout()
            raise click.exceptions.Exit(141) from None
        except Exception as exc:
            if ctx.params.get("debug"):
                raise
            raise click.ClickException(one_line_error(exc)) from None


@contextlib.contextmanager
def _warnings_as_lines() -> Iterator[None]:
    """Show beaksense's own warnings (a recording cut short, extras dropped, a mass kept) as
    one ``warning: ...`` line on stderr, the same under pytest as in a shell; any other
    warning as Python shows it."""

    previous = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):  # type: ignore[no-untyped-def]
        if issubclass(category, BeaksenseWarning):
            click.echo(f"warning: {message}", err=True)
        else:
            previous(message, category, filename, lineno, file, line)

    warnings.showwarning = show
    try:
        yield
    finally:
        warnings.showwarning = previous


@click.group(cls=BeaksenseGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="beaksense")
@click.option(
    "--debug", is_flag=True, help="Show the Python traceback of a failure instead of one line."
)
def cli(debug: bool) -> None:
    """Contact events, contact point and force from two strain gauges on a flexible beam."""


#: Every command: its name → ``"module:attribute"`` of its click command in
#: :mod:`beaksense.cli` (imported when the command is looked up).
COMMANDS: dict[str, str] = {
    "config": "model:config_group",
    "frequencies": "model:frequencies",
    "estimate": "estimate:estimate",
    "simulate": "simulate:simulate_cmd",
    "synthesize": "simulate:synthesize",
    "control-report": "simulate:control_report",
    "convert": "recordings:convert_cmd",
    "info": "recordings:info_cmd",
    "live": "live:live_cmd",
    "emulate": "emulate:emulate_cmd",
    "calibrate-gauges": "calibrate:calibrate_gauges_cmd",
    "rezero": "calibrate:rezero_cmd",
    "calibrate-threshold": "calibrate:threshold_cmd",
    "reproduce": "report:reproduce",
    "demo": "report:demo",
    "design": "design:design_cmd",
    "optimise": "design:optimise_cmd",
    "sweep": "design:sweep_cmd",
    "validity": "validity:validity_cmd",
    "validate": "validation:validate_cmd",
    "ros2": "ros2:ros2_group",
}
cli.lazy_commands = COMMANDS


def main() -> None:
    """Console-script entry point: run :data:`cli` on ``sys.argv`` and exit with its status."""
    try:
        cli(standalone_mode=True)
    except BeaksenseError as exc:  # pragma: no cover - commands convert these already
        click.echo(f"error: {exc}", err=True)
        sys.exit(2)
