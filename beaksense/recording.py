"""A recording: the samples of a log (docs/log-format.md) as named NumPy arrays."""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from beaksense.config import SensorConfig, config_from_toml, config_to_toml
from beaksense.errors import BeaksenseWarning, LogFormatError
from beaksense.extras import require

if TYPE_CHECKING:
    import pandas as pd

REQUIRED_COLUMNS: tuple[str, ...] = ("t", "gamma1", "gamma2", "theta_m")
OPTIONAL_COLUMNS: tuple[str, ...] = ("theta_l",)
#: The core columns of every recording, in log order. They are the names every format
#: reserves: no extra may take one (it would replace the core column in a CSV, Parquet or
#: DataFrame, and make the file unreadable when it is ``t``), see
#: :func:`check_extra_names`.
CORE_COLUMNS: tuple[str, ...] = (*REQUIRED_COLUMNS, *OPTIONAL_COLUMNS)
COLUMN_UNITS: dict[str, str] = {
    "t": "s",
    "gamma1": "N·m",
    "gamma2": "N·m",
    "theta_m": "rad",
    "theta_l": "rad",
    # raw CSV and live-recorder columns (docs/formats.md)
    "gauge1_raw": "unit",
    "gauge2_raw": "unit",
    "encoder_counts": "counts",
    "seq": "1",
    "t_board_s": "s",
    "t_host_unix_s": "s",
    # the simulator's ground truth (docs/log-format.md)
    "true_gamma1": "N·m",
    "true_gamma2": "N·m",
    "true_theta_m": "rad",
    "true_theta_l": "rad",
    "theta_hub": "rad",
    "true_contact": "1",
}
#: Units that a column name's suffix gives (SI names such as ``true_force_n``), longest
#: suffix first.
_SUFFIX_UNITS: tuple[tuple[str, str], ...] = (
    ("_rad_s", "rad/s"),
    ("_nm", "N·m"),
    ("_rad", "rad"),
    ("_kg", "kg"),
    ("_m", "m"),
    ("_n", "N"),
    ("_s", "s"),
)


def check_extra_names(names: Iterable[object], action: str, source: str = "<memory>") -> None:
    """Refuse extra columns that a format cannot carry beside the core columns.

    Every writer calls it before it writes anything: an extra must have a ``str`` name that
    is not one of :data:`CORE_COLUMNS` (those names are reserved by every format). Further
    rules of one format are checked by its writer (the characters of a CSV header:
    :func:`beaksense.io.logs.check_csv_column_names`; the raw columns of a raw CSV:
    :func:`beaksense.io.rawcsv.raw_columns`).

    Parameters
    ----------
    names : iterable
        The names of the extras (``recording.extras``).
    action : str
        What is being done, for the message (``"write Parquet"``, ``"write MCAP"``).
    source : str
        The recording's source, for the message.

    Raises
    ------
    LogFormatError
        Naming the first extra that cannot be written, the format and the source.
    """
    for name in names:
        if not isinstance(name, str):
            raise LogFormatError(
                f"cannot {action}: extra column {name!r} of {source} has a "
                f"{type(name).__name__} name; column names must be str"
            )
        if name in CORE_COLUMNS:
            raise LogFormatError(
                f"cannot {action}: extra column {name!r} of {source} has the name of "
                f"a core column ({', '.join(CORE_COLUMNS)}) and would replace it; rename "
                f"the extra (e.g. 'extra_{name}')"
            )


#: Largest magnitude up to which float64, the type of every column, holds every integer
#: exactly (2^53); a larger integer may be rounded (2^53 + 1 reads as 2^53).
EXACT_INTEGER_LIMIT = 2**53


def first_inexact_integer(values: NDArray[Any]) -> int | None:
    """The index of the first integer of ``values`` that float64 cannot hold exactly.

    ``None`` for an array that is not of an integer type or whose integers all convert
    exactly (every integer up to :data:`EXACT_INTEGER_LIMIT` does, larger ones only when
    they are multiples of a power of two).
    """
    if values.dtype.kind not in "iu" or values.size == 0:
        return None
    big = np.flatnonzero(np.abs(values.astype(np.float64)) >= EXACT_INTEGER_LIMIT)
    if big.size == 0:
        return None
    ints = values[big]
    floats = ints.astype(np.float64)
    bits = 8 * values.dtype.itemsize - (1 if values.dtype.kind == "i" else 0)
    exact = np.zeros(big.size, dtype=bool)
    fits = np.abs(floats) < 2.0**bits  # else the float is beyond the integer type
    exact[fits] = floats[fits].astype(values.dtype) == ints[fits]
    return int(big[np.flatnonzero(~exact)[0]]) if not exact.all() else None


def warn_inexact_integer(where: str, name: str, integer: int, stacklevel: int = 3) -> None:
    """Warn that an integer of column ``name`` is read rounded (float64 cannot hold it).

    ``where`` is the file with its line or row (``"log.csv:7"``), for the message.
    """
    rounded = int(float(integer))
    warnings.warn(
        f"{where}: column {name!r}: {integer} is an integer above 2^53, which float64 (the "
        f"type of every column) cannot hold exactly: it is read as {rounded}, and other "
        "large integers of the column may be rounded too; to keep them exact, store the "
        "column as offsets from its first value",
        BeaksenseWarning,
        stacklevel=stacklevel,
    )


def _float_column(values: ArrayLike, name: str, source: str) -> NDArray[np.float64]:
    """``values`` as a float64 array, or :class:`LogFormatError` naming the column.

    Numbers (bool, integer, float) are converted; text, bytes, dates, complex numbers
    and objects that are not numbers are refused (NumPy would raise a bare ``ValueError``
    for text, or drop the imaginary part of a complex number).
    """
    if isinstance(values, np.ndarray) and values.dtype == np.float64:
        return values
    arr = np.asarray(values)
    if arr.dtype.kind not in "biufO":
        raise LogFormatError(
            f"{source}: column {name!r} holds {_dtype_words(arr.dtype)} (dtype {arr.dtype}), "
            "expected numbers (parse text into floats first)"
        )
    try:
        return np.asarray(arr, dtype=float)
    except (TypeError, ValueError) as exc:
        raise LogFormatError(
            f"{source}: column {name!r} holds values that are not numbers ({exc})"
        ) from None


def _dtype_words(dtype: np.dtype) -> str:
    """What a non-numeric dtype holds, in words."""
    words = {"U": "text", "S": "bytes", "c": "complex numbers", "M": "dates", "m": "durations"}
    return words.get(dtype.kind, "values that are not numbers")


def column_unit(name: str) -> str:
    """The unit of a column: :data:`COLUMN_UNITS`, else its SI suffix (``_m``, ``_n``,
    ``_s``, ``_nm``, ``_rad``, ``_rad_s``, ``_kg``), else ``""`` (unknown)."""
    unit = COLUMN_UNITS.get(name)
    if unit is not None:
        return unit
    return next((u for suffix, u in _SUFFIX_UNITS if name.endswith(suffix)), "")


@dataclass
class Recording:
    """Samples of one run, SI units (the columns of the log format, docs/log-format.md).

    Attributes
    ----------
    t : ndarray
        Sample times [s], strictly increasing in a valid log.
    gamma1, gamma2 : ndarray
        Bending moments at x1 and x2 [N·m], sign convention of docs/theory.md §1.
    theta_m : ndarray
        Beak opening angle θm = θu − θl from the encoder [rad].
    theta_l : ndarray
        Lower-mandible angle w.r.t. horizontal [rad] (zeros when not logged).
    extras : dict of ndarray
        Other columns (e.g. simulator ground truth), carried along and ignored by the
        estimator.
    source : str
        Where the samples came from, for messages.
    config : SensorConfig or None
        The sensor configuration the file carried (``None``: unknown), set by
        :func:`beaksense.io.formats.read_recording`; writers store it with the samples.
    """

    t: NDArray[np.float64]
    gamma1: NDArray[np.float64]
    gamma2: NDArray[np.float64]
    theta_m: NDArray[np.float64]
    theta_l: NDArray[np.float64]
    extras: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    source: str = "<memory>"
    config: SensorConfig | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        """Every column as a float64 array: a recording built directly holds numbers as one
        from :meth:`from_arrays` does (:class:`LogFormatError` naming the column if not)."""
        for name in CORE_COLUMNS:
            setattr(self, name, _float_column(getattr(self, name), name, self.source))
        self.extras = {k: _float_column(v, str(k), self.source) for k, v in self.extras.items()}

    @classmethod
    def from_arrays(
        cls,
        t: ArrayLike,
        gamma1: ArrayLike,
        gamma2: ArrayLike,
        theta_m: ArrayLike,
        theta_l: ArrayLike | None = None,
        extras: Mapping[str, ArrayLike] | None = None,
        source: str = "<memory>",
    ) -> Recording:
        """Build a recording from array-likes of equal length (θl defaults to zeros).

        Raises
        ------
        LogFormatError
            A column holds something else than numbers (text, complex numbers, ...), is
            not one-dimensional or its length differs from that of ``t``; the message names
            the column.
        """
        arrays = [
            _float_column(a, name, source)
            for name, a in zip(REQUIRED_COLUMNS, (t, gamma1, gamma2, theta_m), strict=True)
        ]
        if arrays[0].ndim != 1:
            raise LogFormatError(
                f"{source}: column 't' has shape {arrays[0].shape}, expected one dimension"
            )
        n = arrays[0].shape[0]
        tl = np.zeros(n) if theta_l is None else _float_column(theta_l, "theta_l", source)
        ex = {k: _float_column(v, str(k), source) for k, v in (extras or {}).items()}
        for name, a in zip((*REQUIRED_COLUMNS, "theta_l"), (*arrays, tl), strict=True):
            if a.shape != (n,):
                raise LogFormatError(
                    f"{source}: column {name!r} has shape {a.shape}, expected ({n},)"
                )
        for name, a in ex.items():
            if a.shape != (n,):
                raise LogFormatError(
                    f"{source}: extra column {name!r} has shape {a.shape}, expected ({n},)"
                )
        t_s, g1, g2, th_m = arrays
        return cls(t_s, g1, g2, th_m, tl, ex, source)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def theta_u(self) -> NDArray[np.float64]:
        """Upper-mandible attitude θu = θl + θm [rad]."""
        return self.theta_l + self.theta_m

    def columns(self) -> dict[str, NDArray[np.float64]]:
        """All columns in log order: the log-format columns, then extras.

        Raises
        ------
        LogFormatError
            An extra has the name of a core column (:func:`check_extra_names`).
        """
        check_extra_names(self.extras, "list the columns", self.source)
        out = {
            "t": self.t,
            "gamma1": self.gamma1,
            "gamma2": self.gamma2,
            "theta_m": self.theta_m,
            "theta_l": self.theta_l,
        }
        out.update(self.extras)
        return out

    def to_dataframe(self) -> pd.DataFrame:
        """The columns (log order, then extras) as a :class:`pandas.DataFrame`.

        ``df.attrs`` holds ``units`` (column → unit), ``source`` and, when known,
        ``beaksense.config`` (the configuration as TOML, see
        :func:`beaksense.config.config_to_toml`). :meth:`from_dataframe` reads it back.

        Raises
        ------
        LogFormatError
            An extra has the name of a core column (:func:`check_extra_names`).
        beaksense.errors.MissingExtraError
            pandas is not installed (``pip install 'beaksense[pandas]'``).
        """
        check_extra_names(self.extras, "make a DataFrame", self.source)
        pandas = _pandas()
        cols = self.columns()
        df = pandas.DataFrame({k: np.asarray(v, dtype=float) for k, v in cols.items()})
        df.attrs["units"] = {k: column_unit(k) for k in cols}
        df.attrs["source"] = self.source
        if self.config is not None:
            df.attrs["beaksense.config"] = config_to_toml(self.config)
        return df

    @classmethod
    def from_dataframe(cls, df: pd.DataFrame, source: str | None = None) -> Recording:
        """A recording from a DataFrame with the log columns (``theta_l`` optional).

        Every other column becomes an extra. The configuration in
        ``df.attrs["beaksense.config"]`` (as :meth:`to_dataframe` writes it) is kept.
        Integers are converted to float64; one above 2^53 that float64 cannot hold exactly
        is read rounded, with a :class:`~beaksense.errors.BeaksenseWarning` naming the
        column.

        Raises
        ------
        LogFormatError
            A required column is missing, duplicated or not numeric, time is not in
            floating-point seconds, or not finite and strictly increasing; the message
            names the column.
        """
        src = source or str(df.attrs.get("source", "<DataFrame>"))
        names = [str(c) for c in df.columns]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise LogFormatError(f"{src}: duplicated column(s) {', '.join(dup)}")
        missing = [c for c in REQUIRED_COLUMNS if c not in names]
        if missing:
            raise LogFormatError(
                f"{src}: DataFrame lacks column(s) {', '.join(missing)} (got {', '.join(names)})"
            )
        cols: dict[str, NDArray[np.float64]] = {}
        for name, column in zip(names, df.columns, strict=True):
            values = df[column].to_numpy()
            if values.dtype.kind not in "fiub":
                raise LogFormatError(
                    f"{src}: column {name!r} has dtype {values.dtype}, expected numbers"
                )
            if name == "t" and values.dtype.kind != "f":
                raise LogFormatError(
                    f"{src}: column 't' has dtype {values.dtype}: time must be seconds as "
                    "floating-point numbers (counts or milliseconds? convert them first, "
                    "e.g. df['t'] = df['t'] / 1000)"
                )
            bad = first_inexact_integer(values)
            if bad is not None:
                warn_inexact_integer(f"{src}: row {bad}", name, int(values[bad]))
            cols[name] = np.asarray(values, dtype=float)
        t = cols["t"]
        if not np.isfinite(t).all() or (t.size > 1 and not bool((t[1:] > t[:-1]).all())):
            raise LogFormatError(f"{src}: column 't' must be finite and strictly increasing")
        known = (*REQUIRED_COLUMNS, *OPTIONAL_COLUMNS)
        rec = cls.from_arrays(
            t,
            cols["gamma1"],
            cols["gamma2"],
            cols["theta_m"],
            cols.get("theta_l"),
            extras={k: v for k, v in cols.items() if k not in known},
            source=src,
        )
        text = df.attrs.get("beaksense.config")
        if isinstance(text, str):
            rec.config = config_from_toml(text, f"{src} (recorded configuration)")
        return rec


def _pandas() -> Any:
    """The pandas module, or :class:`MissingExtraError` naming the extra."""

    return require("pandas", "a DataFrame")
