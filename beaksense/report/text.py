"""Small wording helpers of the report's prose: numbers as words, missing values."""

from __future__ import annotations

from typing import Any

_WORDS = ("zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten")
_FRACTIONS = {0.5: "half", 0.25: "a quarter"}


def number_word(value: float) -> str:
    """A count as a word up to ten (``4`` → ``"four"``), else in digits.

    ``value`` is rounded to the nearest integer first (``5.000000000000001`` → ``"five"``).
    """
    n = round(value)
    return _WORDS[n] if 0 <= n < len(_WORDS) else str(n)


def fraction_word(value: float) -> str:
    """A fraction as words where there is a usual one (``0.5`` → ``"half"``)."""
    return _FRACTIONS.get(value, f"{value:g} times")


def fmt(value: Any, spec: str, missing: str = "–") -> str:
    """``format(value, spec)``, or ``missing`` for None."""
    return missing if value is None else format(value, spec)


__all__ = ["fmt", "fraction_word", "number_word"]
