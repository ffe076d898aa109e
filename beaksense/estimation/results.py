"""The per-sample outputs and events of a pipeline run (:class:`PipelineResult`), their
units and their tables (JSON, pandas)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from beaksense.estimation.contact import REASONS, Reason
from beaksense.estimation.events import PHASES, ContactEvent
from beaksense.extras import require

#: Unit of each per-sample output column (``PipelineResult.to_dataframe``,
#: ``estimate --samples``); ``phase`` and ``reason`` are labels.
SAMPLE_UNITS: dict[str, str] = {
    "t": "s",
    "phase": "",
    "reason": "",
    "contact_point_m": "m",
    "force_n": "N",
    "contact_point_std_m": "m",
    "force_std_n": "N",
    "gamma1_filtered_nm": "N·m",
    "gamma2_filtered_nm": "N·m",
    "theta_u_filtered_rad": "rad",
    "residue_nm": "N·m",
    "threshold_nm": "N·m",
}


@dataclass
class PipelineResult:
    """Per-sample outputs and events of a pipeline run (streaming or batch)."""

    t: NDArray[np.float64]
    phase: NDArray[np.int8]
    residue_nm: NDArray[np.float64]
    gamma1_filtered_nm: NDArray[np.float64]
    gamma2_filtered_nm: NDArray[np.float64]
    theta_u_filtered_rad: NDArray[np.float64]
    contact_point_m: NDArray[np.float64]
    force_n: NDArray[np.float64]
    reason: NDArray[np.int8]
    events: list[ContactEvent] = field(default_factory=list)
    threshold_nm: float = math.nan
    contact_point_std_m: NDArray[np.float64] | None = None
    force_std_n: NDArray[np.float64] | None = None
    detection_threshold_nm: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        n = self.t.size
        if self.contact_point_std_m is None:
            self.contact_point_std_m = np.full(n, np.nan)
        if self.force_std_n is None:
            self.force_std_n = np.full(n, np.nan)
        if self.detection_threshold_nm is None:  # the impact threshold each sample met
            self.detection_threshold_nm = np.full(n, self.threshold_nm)

    @classmethod
    def empty(
        cls, t: NDArray[np.float64], threshold_nm: float, tracking: bool = True
    ) -> PipelineResult:
        """Outputs for the samples at times ``t`` before anything is computed.

        With ``tracking=False`` (the paper method, which has no uncertainty and a fixed
        threshold) the uncertainty columns are read-only NaN views and the threshold column
        a read-only constant view: no memory, no time.
        """
        n = t.size
        nan = np.full(n, np.nan)
        extra: dict[str, Any] = {}
        if not tracking:
            none = np.broadcast_to(np.float64(np.nan), (n,))
            extra = {
                "contact_point_std_m": none,
                "force_std_n": none,
                "detection_threshold_nm": np.broadcast_to(np.float64(threshold_nm), (n,)),
            }
        return cls(
            t=np.asarray(t, dtype=float),
            phase=np.zeros(n, dtype=np.int8),
            residue_nm=nan,
            gamma1_filtered_nm=nan.copy(),
            gamma2_filtered_nm=nan.copy(),
            theta_u_filtered_rad=nan.copy(),
            contact_point_m=nan.copy(),
            force_n=nan.copy(),
            reason=np.full(n, Reason.NOT_ESTIMATING, dtype=np.int8),
            threshold_nm=threshold_nm,
            **extra,
        )

    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def valid(self) -> NDArray[np.bool_]:
        """True where the sample carries a valid estimate."""
        return self.reason == Reason.VALID

    def to_json(self) -> dict[str, Any]:
        """``{"events": [...]}``, the events JSON of docs/log-format.md."""
        return {"events": [e.to_json() for e in self.events]}

    def to_dataframe(self) -> Any:
        """The per-sample outputs as a :class:`pandas.DataFrame`, one row per sample.

        The columns of ``estimate --samples`` (docs/log-format.md): ``t``, ``phase`` and
        ``reason`` as categorical labels (``estimating``, ``ok``), then the estimates, their
        1σ, the filtered signals, the residue and the threshold. ``df.attrs["units"]`` maps
        each column to its unit and ``df.attrs["events"]`` holds the events JSON.

        Raises
        ------
        beaksense.errors.MissingExtraError
            pandas is not installed (``pip install 'beaksense[pandas]'``).
        """

        pd = require("pandas", "a DataFrame")
        phases = pd.Categorical.from_codes(self.phase.astype(np.intp), categories=list(PHASES))
        reasons = pd.Categorical.from_codes(self.reason.astype(np.intp), categories=list(REASONS))
        columns = {
            "t": self.t,
            "phase": phases,
            "reason": reasons,
            "contact_point_m": self.contact_point_m,
            "force_n": self.force_n,
            "contact_point_std_m": self.contact_point_std_m,
            "force_std_n": self.force_std_n,
            "gamma1_filtered_nm": self.gamma1_filtered_nm,
            "gamma2_filtered_nm": self.gamma2_filtered_nm,
            "theta_u_filtered_rad": self.theta_u_filtered_rad,
            "residue_nm": self.residue_nm,
            "threshold_nm": self.detection_threshold_nm,
        }
        df = pd.DataFrame(columns)
        df.attrs["units"] = dict(SAMPLE_UNITS)
        df.attrs["events"] = [e.to_json() for e in self.events]
        return df

    def events_dataframe(self) -> Any:
        """The contact events as a :class:`pandas.DataFrame`, one row per event (the fields
        of the events JSON, docs/log-format.md)."""

        pd = require("pandas", "a DataFrame")
        rows = [e.to_json() for e in self.events]
        return pd.DataFrame(rows, columns=list(rows[0]) if rows else None)
