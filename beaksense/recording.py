"""A recording: the samples of a log (docs/log-format.md) as named NumPy arrays."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from beaksense.errors import LogFormatError

REQUIRED_COLUMNS: tuple[str, ...] = ("t", "gamma1", "gamma2", "theta_m")
OPTIONAL_COLUMNS: tuple[str, ...] = ("theta_l",)
COLUMN_UNITS: dict[str, str] = {
    "t": "s",
    "gamma1": "N·m",
    "gamma2": "N·m",
    "theta_m": "rad",
    "theta_l": "rad",
}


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
    """

    t: NDArray[np.float64]
    gamma1: NDArray[np.float64]
    gamma2: NDArray[np.float64]
    theta_m: NDArray[np.float64]
    theta_l: NDArray[np.float64]
    extras: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    source: str = "<memory>"

    @classmethod
    def from_arrays(
        cls,
        t: ArrayLike,
        gamma1: ArrayLike,
        gamma2: ArrayLike,
        theta_m: ArrayLike,
        theta_l: ArrayLike | None = None,
        extras: dict[str, ArrayLike] | None = None,
        source: str = "<memory>",
    ) -> Recording:
        """Build a recording from array-likes of equal length (θl defaults to zeros).

        Raises
        ------
        LogFormatError
            A column is not one-dimensional or its length differs from that of ``t``.
        """
        arrays = [np.asarray(a, dtype=float) for a in (t, gamma1, gamma2, theta_m)]
        n = arrays[0].shape[0]
        tl = np.zeros(n) if theta_l is None else np.asarray(theta_l, dtype=float)
        ex = {k: np.asarray(v, dtype=float) for k, v in (extras or {}).items()}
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
        return cls(*arrays, tl, ex, source)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def theta_u(self) -> NDArray[np.float64]:
        """Upper-mandible attitude θu = θl + θm [rad]."""
        return self.theta_l + self.theta_m

    def columns(self) -> dict[str, NDArray[np.float64]]:
        """All columns in log order: the log-format columns, then extras."""
        out = {
            "t": self.t,
            "gamma1": self.gamma1,
            "gamma2": self.gamma2,
            "theta_m": self.theta_m,
            "theta_l": self.theta_l,
        }
        out.update(self.extras)
        return out
