"""The reproduction's progress bar, on stderr (the package does not depend on click)."""

from __future__ import annotations

import sys
from typing import IO


class ProgressBar:
    """Counts simulations on stderr: a redrawn bar on a terminal, each new label otherwise.

    Parameters
    ----------
    total : int
        Number of steps.
    enabled : bool
        False: silent.
    stream : file, optional
        Where to write (default ``sys.stderr``).
    label : str
        What the bar counts (default "reproducing").
    """

    WIDTH = 36

    def __init__(
        self,
        total: int,
        enabled: bool,
        stream: IO[str] | None = None,
        label: str = "reproducing",
    ) -> None:
        self._what = label
        self._total = max(1, total)
        self._done = 0
        self._label = ""
        self._enabled = enabled
        self._stream = stream if stream is not None else sys.stderr
        self._tty = enabled and self._stream.isatty()

    def step(self, label: str) -> None:
        """One simulation done under ``label``."""
        self._done += 1
        new_label = label != self._label
        self._label = label
        if not self._enabled:
            return
        if self._tty:
            full = self.WIDTH * min(self._done, self._total) // self._total
            bar = "#" * full + "-" * (self.WIDTH - full)
            self._stream.write(f"\r{self._what}: {label:<24} [{bar}] {self._done}/{self._total}")
        elif new_label:
            self._stream.write(f"{self._what}: {label}\n")
        self._stream.flush()

    def close(self) -> None:
        """End the bar's line."""
        if self._tty:
            self._stream.write("\n")
            self._stream.flush()


__all__ = ["ProgressBar"]
