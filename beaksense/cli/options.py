"""Pieces shared by the command modules: the ``--config`` option and its loading.

Like every module of :mod:`beaksense.cli`, this one imports the domain modules inside the
functions that use them, so that ``beaksense --help`` stays fast.
"""

from __future__ import annotations

import math
import warnings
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


def load_config_or_exit(config_path: Path | None, for_recording: bool = False) -> SensorConfig:
    """Load the configuration; a bad file becomes a click error naming key and file.

    Parameters
    ----------
    config_path : Path or None
        Sensor configuration TOML; None for the paper's prototype.
    for_recording : bool
        The configuration is laid over a recording's (:func:`resolve_config_or_exit`): the
        loader's geometry-without-mass warning, which measures against the prototype, is
        left out; :func:`beaksense.io.provenance.check_config_agrees` gives it against the
        beam that is really kept.

    Returns
    -------
    SensorConfig
        The resolved configuration.

    Raises
    ------
    click.ClickException
        If the file cannot be read or has a bad key or value (exit status 1).
    """
    from beaksense.config import load_config
    from beaksense.errors import BeaksenseWarning, ConfigWarning, IgnoredKeysWarning

    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", BeaksenseWarning)
            cfg = load_config(config_path)
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    for w in caught:
        geometry = issubclass(w.category, ConfigWarning) and not issubclass(
            w.category, IgnoredKeysWarning
        )
        if for_recording and geometry:
            continue
        _echo_warning(w)
    return cfg


def _echo_warning(w: warnings.WarningMessage) -> None:
    """A caught warning: ours as one ``warning: ...`` line, any other as Python shows it."""
    from beaksense.errors import BeaksenseWarning

    if issubclass(w.category, BeaksenseWarning):
        click.echo(f"warning: {w.message}", err=True)
    else:  # not ours: let Python show it as usual
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


def load_user_config_or_exit(config_path: Path | None) -> SensorConfig | None:
    """``--config`` of a command that reads recordings: None when not given, else loaded to
    be laid over each recording's own (see :func:`load_config_or_exit`, ``for_recording``)."""
    return None if config_path is None else load_config_or_exit(config_path, for_recording=True)


def resolve_config_or_exit(
    path: Path, user_cfg: SensorConfig | None, force: bool = False
) -> tuple[SensorConfig, bool]:
    """The configuration to read the recording ``path`` with, as ``estimate`` chooses it
    (:func:`beaksense.batch.resolve_config`): the recorded one by default, checked against
    ``user_cfg``; a disagreement is a click error naming the keys (``force``: a
    ``warning: ...`` line).

    Returns
    -------
    (SensorConfig, bool)
        The configuration, and whether the recording carries one.
    """
    from beaksense.batch import resolve_config

    try:
        cfg, notes, recorded = resolve_config(path, user_cfg, force)
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    for note in notes:
        click.echo(f"warning: {note}", err=True)
    return cfg, recorded


def common_config_or_exit(
    paths: list[Path] | tuple[Path, ...], user_cfg: SensorConfig | None, force: bool = False
) -> SensorConfig:
    """One configuration for several recordings read together (a calibration over many
    files): each one's as :func:`resolve_config_or_exit` chooses it; recordings whose
    configurations differ are a click error naming two of them and the first differing key.
    """
    from dataclasses import fields

    from beaksense.config import SECTIONS

    chosen: list[tuple[Path, SensorConfig]] = []
    for path in paths:
        chosen.append((path, resolve_config_or_exit(path, user_cfg, force)[0]))
    first_path, first = chosen[0]
    for path, cfg in chosen[1:]:
        for section in SECTIONS:
            a, b = getattr(first, section), getattr(cfg, section)
            for f in fields(a):
                if getattr(a, f.name) != getattr(b, f.name):
                    raise click.ClickException(
                        f"{path} and {first_path} carry different sensor configurations "
                        f"([{section}] {f.name} = {getattr(b, f.name)!r} vs "
                        f"{getattr(a, f.name)!r}); calibrate recordings of one sensor "
                        "configuration together"
                    )
    return first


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
