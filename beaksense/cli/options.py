"""Pieces shared by the command modules: the ``--config`` option and its loading.

Like every module of :mod:`beaksense.cli`, this one imports the domain modules inside the
functions that use them, so that ``beaksense --help`` stays fast.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from beaksense.errors import BeaksenseError

if TYPE_CHECKING:
    from beaksense.config import SensorConfig

DEFAULT_CONFIG_HELP = "Sensor configuration TOML (default: the paper's prototype)."
CALIBRATION_CONFIG_HELP = "Sensor configuration TOML; its [calibration] converts raw readings."


def config_option(help_text: str = DEFAULT_CONFIG_HELP) -> Callable[[Any], Any]:
    """The ``--config FILE`` option, stored as ``config_path``.

    Parameters
    ----------
    help_text : str
        Help line of the option.

    Returns
    -------
    Callable
        A click decorator adding the option to a command.
    """
    return click.option(
        "--config",
        "config_path",
        type=click.Path(dir_okay=False, path_type=Path),
        default=None,
        help=help_text,
    )


def load_config_or_exit(config_path: Path | None) -> SensorConfig:
    """Load the configuration; a bad file becomes a click error naming key and file.

    Parameters
    ----------
    config_path : Path or None
        Sensor configuration TOML; None for the paper's prototype.

    Returns
    -------
    SensorConfig
        The resolved configuration.

    Raises
    ------
    click.ClickException
        If the file cannot be read or has a bad key or value (exit status 1).
    """
    import warnings

    from beaksense.config import load_config
    from beaksense.errors import BeaksenseWarning

    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", BeaksenseWarning)
            cfg = load_config(config_path)
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    for w in caught:
        if issubclass(w.category, BeaksenseWarning):
            click.echo(f"warning: {w.message}", err=True)
        else:  # not ours: let Python show it as usual
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return cfg


#: ``--force``: allow an existing output to be replaced.
force_option = click.option(
    "--force", is_flag=True, help="Replace outputs that already exist (never an input)."
)


def check_outputs_or_exit(
    outputs: list[Any], inputs: list[Any] | tuple[Any, ...] = (), force: bool = False
) -> None:
    """:func:`beaksense.io.output.check_outputs`, a failure as a one-line click error.

    Parameters
    ----------
    outputs : list of (option, path, kind) or (option, path, kind, update)
        Entries whose path is None are skipped.
    inputs : paths read by the command
    force : bool
        ``--force`` was given.
    """
    from beaksense.io.output import Output, check_outputs

    planned = [Output(o[0], Path(o[1]), *o[2:]) for o in outputs if o[1] is not None]
    try:
        check_outputs(planned, inputs, force)
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc


class FiniteFloatRange(click.FloatRange):
    """A float option with a documented range (shown in ``--help``); NaN and ±inf are
    refused with the option's name, which :class:`click.FloatRange` alone lets through."""

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> Any:
        rv = super().convert(value, param, ctx)
        if not math.isfinite(rv):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        return rv


def finite(
    min: float | None = None,
    max: float | None = None,
    min_open: bool = False,
    max_open: bool = False,
) -> FiniteFloatRange:
    """A :class:`FiniteFloatRange`: the valid range of a numeric option."""
    return FiniteFloatRange(min, max, min_open=min_open, max_open=max_open)


#: A positive finite number (> 0).
POSITIVE = finite(0.0, min_open=True)
#: A non-negative finite number (>= 0).
NON_NEGATIVE = finite(0.0)
#: A random seed: an integer >= 0 (NumPy refuses negative seeds).
SEED = click.IntRange(0, 2**63 - 1)
