"""Pieces shared by the command modules: the ``--config`` option and its loading.

Like every module of :mod:`beaksense.cli`, this one imports the domain modules inside the
functions that use them, so that ``beaksense --help`` stays fast.
"""

from __future__ import annotations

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
