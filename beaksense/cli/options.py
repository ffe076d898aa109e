"""Pieces shared by the command modules: the ``--config`` option and its loading.

Like every module of :mod:`beaksense.cli`, this one imports at module level only what
``beaksense --help`` loads anyway (the configuration, the errors); the domain modules, and
the output checks, are imported inside the functions that use them, so that it stays fast.
"""

from __future__ import annotations

import contextlib
import importlib.util
import math
import sys
import warnings
from collections.abc import Callable, Iterator
from dataclasses import fields
from pathlib import Path
from typing import Any, TypeVar

import click

from beaksense.config import SECTIONS, SensorConfig, load_config
from beaksense.errors import BeaksenseError, BeaksenseWarning, ConfigWarning, IgnoredKeysWarning
from beaksense.extras import missing_extra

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


#: Output kinds that may be ``-``, standard output, and the format they then take (the
#: extension cannot tell): a log CSV for a recording, CSV for the per-sample outputs, MCAP
#: for estimate's MCAP.
STDOUT_FORMATS: dict[str, str] = {"recording": "csv", "samples": "csv", "estimate-mcap": "mcap"}


#: What an output kind that cannot be ``-`` is, for the message.
_STDOUT_REFUSED: dict[str, str] = {
    "dir": "a directory",
    "plot": "a plot",
    "json": "a JSON file",
    "config": "a configuration file",
    "live-record": "the live recording (standard output carries the events)",
    "sweep": "a sweep's resumable Parquet output",
}


def is_stdout(path: Any) -> bool:
    """Whether an output option names standard output (``-``)."""
    return path is not None and str(path) == "-"


def check_outputs_or_exit(
    outputs: list[Any], inputs: list[Any] | tuple[Any, ...] = (), force: bool = False
) -> None:
    """:func:`beaksense.io.output.check_outputs`, a failure as a one-line click error.

    An output given as ``-`` goes to standard output: allowed for the kinds of
    :data:`STDOUT_FORMATS` (CSV and MCAP outputs), one at most, and never binary MCAP onto
    a terminal; anything else given as ``-`` is a usage error naming the option.

    Parameters
    ----------
    outputs : list of (option, path, kind) or (option, path, kind, update)
        Entries whose path is None are skipped.
    inputs : paths read by the command
    force : bool
        ``--force`` was given.
    """

    from beaksense.io.output import Output, check_outputs  # start-up: kept out of --help

    to_stdout = [o for o in outputs if is_stdout(o[1])]
    for o in to_stdout:
        if o[2] not in STDOUT_FORMATS:
            refuse_stdout(o[0], o[1], _STDOUT_REFUSED.get(o[2], "this output"))
        if STDOUT_FORMATS[o[2]] == "mcap" and sys.stdout.isatty():
            raise click.UsageError(
                f"{o[0]} -: refusing to write a binary MCAP onto a terminal; redirect "
                "standard output (> file.mcap, | program) or give a file"
            )
    if len(to_stdout) > 1:
        raise click.UsageError(
            f"{to_stdout[0][0]} - and {to_stdout[1][0]} -: only one output can go to "
            "standard output"
        )
    files = [o for o in outputs if o[1] is not None and not is_stdout(o[1])]
    planned = [Output(o[0], Path(o[1]), *o[2:]) for o in files]
    try:
        check_outputs(planned, inputs, force)
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc


def refuse_stdout(option: str, path: Any, what: str) -> None:
    """A usage error when ``path`` is ``-``: ``what`` (a directory, a plot, a JSON file)
    cannot go to standard output; only CSV and MCAP outputs can."""
    if is_stdout(path):
        raise click.UsageError(
            f"{option} -: {what} cannot go to standard output (only CSV and MCAP outputs "
            "can); give a file"
        )


#: An output option's value: a path, or an optional one (output_path yields the same kind).
_OutputPath = TypeVar("_OutputPath", Path, "Path | None")


@contextlib.contextmanager
def output_path(path: _OutputPath, suffix: str) -> Iterator[_OutputPath]:
    """The path a command writes an output to: ``path`` itself, or for ``-`` a temporary
    file ending in ``suffix`` (``".csv"``, ``".mcap"``: the format) whose bytes are copied
    to standard output when the block ends without an error (then removed, with any
    sidecar written beside it)."""
    if not is_stdout(path):
        yield path
        return
    import shutil  # start-up: tempfile costs ~6 ms, for standard output alone
    import tempfile

    with tempfile.TemporaryDirectory(prefix="beaksense-stdout-") as tmp:
        target = Path(tmp) / f"stdout{suffix}"
        yield target
        sys.stdout.flush()
        with open(target, "rb") as f:
            shutil.copyfileobj(f, sys.stdout.buffer)
        sys.stdout.buffer.flush()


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


#: ``--json``: the command's table or summary as one JSON document on stdout.
def json_option(what: str = "the table") -> Callable[[Any], Any]:
    """The ``--json`` flag, stored as ``as_json``: print ``what`` as one JSON document on
    stdout (the same numbers, SI units in the key names) instead of text; warnings and
    progress stay on stderr."""
    return click.option(
        "--json",
        "as_json",
        is_flag=True,
        help=f"Print {what} as one JSON document on stdout (SI units in the key names) "
        "instead of text; warnings and progress go to stderr.",
    )


def json_ready(value: Any) -> Any:
    """``value`` made JSON-able: NumPy scalars and arrays as numbers and lists, tuples as
    lists, paths as strings, NaN and ±inf as null (JSON has no such numbers)."""
    import numpy as np

    if isinstance(value, dict):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, np.ndarray):
        return [json_ready(v) for v in value.tolist()]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        f = float(value)
        return f if math.isfinite(f) else None
    if isinstance(value, Path):
        return str(value)
    return value


def json_text(doc: Any, indent: int | None = 2) -> str:
    """``doc`` as JSON text (see :func:`json_ready`); ``indent=None``: one line."""
    import json  # start-up: kept out of --help

    return json.dumps(json_ready(doc), indent=indent, allow_nan=False, ensure_ascii=False)


def echo_json(doc: Any) -> None:
    """Print ``doc`` as one JSON document on stdout: the one JSON writer of every
    command's ``--json``."""
    click.echo(json_text(doc))


def echo_info(as_json: bool) -> Callable[..., None]:
    """``click.echo`` for a command's text lines: on stderr under ``--json`` (stdout then
    holds the JSON document alone)."""

    def echo(message: str = "") -> None:
        click.echo(message, err=as_json)

    return echo


def require_extras_or_exit(*needs: tuple[str, str] | None) -> None:
    """Check, before any work, that every optional module a command will need imports.

    Parameters
    ----------
    needs : (module, purpose) pairs
        Top-level modules (``"matplotlib"``, ``"pyarrow"``). ``None`` entries (an
        option not given) are skipped. Every missing one is named in one click error,
        with the pip extra that brings it
        (:func:`beaksense.extras.missing_extra`).
    """

    missing = []
    for need in needs:
        if need is None:
            continue
        module, purpose = need
        try:  # found, not imported: the check costs no start-up time
            found = importlib.util.find_spec(module) is not None
        except ImportError:
            found = False
        except ValueError:  # a module already imported without a spec
            found = True
        if not found:
            missing.append(str(missing_extra(module, purpose)))
    if missing:
        raise click.ClickException("; ".join(missing))


#: The top-level optional modules a recording or output format needs.
FORMAT_MODULES: dict[str, tuple[str, ...]] = {
    "parquet": ("pyarrow",),
    "mcap": ("mcap", "mcap_ros2"),
}


def format_needs(path: Path | None, kind: str, option: str) -> list[tuple[str, str]]:
    """The (module, purpose) pairs an output ``path`` of ``kind`` needs (see
    :func:`require_extras_or_exit`): none for a CSV, standard output or an option not
    given; a bad extension is left to :func:`check_outputs_or_exit`."""
    if path is None or str(path) == "-":
        return []
    from beaksense.io.output import output_format  # start-up: kept out of --help

    try:
        fmt = output_format(path, kind, option)
    except BeaksenseError:
        return []
    return [(m, f"{option} {path}") for m in FORMAT_MODULES.get(fmt, ())]


def view_needs(foxglove_port: int | None, plot_live: bool) -> list[tuple[str, str]]:
    """The (module, purpose) pairs of the live views ``--foxglove`` and ``--plot-live``."""
    needs = []
    if foxglove_port is not None:
        needs.append(("foxglove", "--foxglove"))
    if plot_live:
        needs.append(("matplotlib", "--plot-live"))
    return needs


def shown(path: Any) -> str:
    """An output's name for a message: ``standard output`` for ``-``."""
    return "standard output" if is_stdout(path) else str(path)


def write_recording_or_stdout(recording: Any, path: Path, cfg: Any, **kwargs: Any) -> None:
    """:func:`beaksense.io.formats.write_recording` to ``path``, or as a log CSV to
    standard output for ``-`` (no sidecar: the CSV's comment lines stay)."""
    from beaksense.io.formats import write_recording

    with output_path(path, ".csv") as target:
        write_recording(recording, target, cfg, **kwargs)


#: ``--topic``: the samples topic of an MCAP or rosbag2 recording, stored as ``topic``.
topic_option = click.option(
    "--topic",
    "topic",
    metavar="TOPIC",
    default=None,
    help="MCAP and rosbag2 inputs: the samples topic, or its namespace (/robot1 reads "
    "/robot1/beaksense/samples and, in an MCAP, its sample_extras beside it). Default: "
    "/beaksense/samples, else the one topic ending in /beaksense/samples (with a warning); "
    "several are an error naming them. Refused for CSV and Parquet.",
)


#: The largest ``--stamp-start`` [s]: the last second a ``builtin_interfaces/Time`` holds.
MAX_STAMP_START_S = 2**31 - 1


class StampStart(click.ParamType):
    """A UNIX time [s] given as decimal text, converted exactly to integer nanoseconds
    (``1700000000.123456789`` is 1700000000123456789 ns; finer digits round to the nearest
    nanosecond). Negative, non-finite and beyond :data:`MAX_STAMP_START_S` are refused."""

    name = "UNIX_S"

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> Any:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        # start-up: kept out of --help
        from decimal import ROUND_HALF_EVEN, Decimal, InvalidOperation

        try:
            d = Decimal(str(value).strip())
        except InvalidOperation:
            self.fail(f"{value!r} is not a number of seconds", param, ctx)
        if not d.is_finite():
            self.fail(f"{value!r} is not a finite number", param, ctx)
        if d < 0:
            self.fail(f"{value!r} is negative (a UNIX time is >= 0)", param, ctx)
        if d > MAX_STAMP_START_S:
            self.fail(
                f"{value!r} is after {MAX_STAMP_START_S} s (2038-01-19), the last second a "
                "ROS 2 builtin_interfaces/Time holds",
                param,
                ctx,
            )
        return int((d * 10**9).to_integral_value(rounding=ROUND_HALF_EVEN))


def stamp_start_option(output: str) -> Callable[[Any], Any]:
    """The ``--stamp-start UNIX_S`` option of an MCAP ``output`` written from a file,
    stored as ``stamp_start_ns`` (integer nanoseconds, default 0)."""
    return click.option(
        "--stamp-start",
        "stamp_start_ns",
        type=StampStart(),
        default=0,
        metavar="UNIX_S",
        help=f"MCAP {output}: stamp the messages from this UNIX time [s] (e.g. the run's "
        "start, date +%s.%N): a message at sample time t gets header.stamp and log/publish "
        "time UNIX_S + t, so players show wall time. Default 0: the sample times "
        "themselves. The samples' t and the estimates do not change. >= 0, finite.",
    )
