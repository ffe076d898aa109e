"""Typed records of the reproduction and their JSON form (``metrics.json``).

Every result of the reproduction is a dataclass deriving from :class:`JsonRecord`:
``to_json()`` gives the JSON object (keys = field names, in field order, NumPy scalars as
Python numbers, NaN and ±inf as ``null``), ``from_json()`` reads it back into the same
types, so the report is rendered from typed attributes of what ``metrics.json`` holds.

A field declared with ``metadata=OMIT_NONE`` is left out of the JSON object while it is
``None`` (the key is absent, not ``null``), as for values that only exist when an
estimate does.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, TypeVar

import numpy as np

#: Field metadata: leave the key out of the JSON object while the value is None.
OMIT_NONE: Mapping[str, bool] = types.MappingProxyType({"omit_none": True})


def json_value(value: Any) -> Any:
    """Plain-Python, JSON-safe value: records as objects, NaN and ±inf as None."""
    if isinstance(value, JsonRecord):
        return value.to_json()
    if isinstance(value, dict):
        return {k: json_value(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_value(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


@functools.cache
def _field_types(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _from_value(hint: Any, value: Any) -> Any:
    """``value`` (loaded from JSON) as the type ``hint`` of a record field."""
    if value is None:
        return None
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin in (types.UnionType, typing.Union):
        inner = [a for a in args if a is not type(None)]
        return _from_value(inner[0], value) if len(inner) == 1 else value
    if origin is list:
        return [_from_value(args[0], v) for v in value]
    if origin is tuple:
        return tuple(_from_value(args[0], v) for v in value)
    if isinstance(hint, type) and issubclass(hint, JsonRecord):
        return hint.from_json(value)
    return value


#: A subclass of :class:`JsonRecord` (what its ``from_json`` returns).
_Record = TypeVar("_Record", bound="JsonRecord")
_T = TypeVar("_T")


def known(value: _T | None) -> _T:
    """``value``, known not to be None where it is read (the estimate of a valid grasp, the
    true contact point of a grasp, the statistics of a non-empty sample).

    Raises
    ------
    TypeError
        ``value`` is None after all.
    """
    if value is None:
        raise TypeError("a value was expected here, not None")
    return value


@dataclass(frozen=True)
class JsonRecord:
    """Base of the reproduction's records: ``to_json`` / ``from_json`` by field."""

    def to_json(self) -> dict[str, Any]:
        """The JSON object of this record (see the module docstring)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if value is None and f.metadata.get("omit_none"):
                continue
            out[f.name] = json_value(value)
        return out

    @classmethod
    def from_json(cls: type[_Record], data: Mapping[str, Any]) -> _Record:
        """The record of a JSON object written by :meth:`to_json` (unknown keys ignored).

        A missing key gives the field's default, or None.
        """
        hints = _field_types(cls)  # type: ignore[arg-type]  # a class is hashable (mypy reads the instances' __hash__)
        kwargs: dict[str, Any] = {}
        for f in dataclasses.fields(cls):
            if f.name in data:
                kwargs[f.name] = _from_value(hints[f.name], data[f.name])
            elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                kwargs[f.name] = None
        return cls(**kwargs)


@dataclass(frozen=True)
class Stats(JsonRecord):
    """Summary statistics of a sample (None values are left out; all None if empty).

    Attributes
    ----------
    mean, median, p90, std, min, max : float or None
        ``std`` with ddof = 1 (0 for a single value); ``p90`` the :attr:`PERCENTILE`-th
        percentile.
    n : int
        Number of values.
    """

    #: The percentile stored as ``p90`` [%].
    PERCENTILE: ClassVar[float] = 90.0

    mean: float | None
    median: float | None
    p90: float | None
    std: float | None
    min: float | None
    max: float | None
    n: int

    @classmethod
    def of(cls, values: typing.Iterable[float | None]) -> Stats:
        """The statistics of ``values`` (None entries skipped)."""
        v = np.asarray([x for x in values if x is not None], dtype=float)
        if v.size == 0:
            return cls(None, None, None, None, None, None, 0)
        return cls(
            mean=float(v.mean()),
            median=float(np.median(v)),
            p90=float(np.percentile(v, cls.PERCENTILE)),
            std=float(v.std(ddof=1)) if v.size > 1 else 0.0,
            min=float(v.min()),
            max=float(v.max()),
            n=int(v.size),
        )


__all__ = ["OMIT_NONE", "JsonRecord", "Stats", "json_value"]
