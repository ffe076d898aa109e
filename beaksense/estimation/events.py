"""The event state machine's vocabulary: its phases (one per sample) and its contact
events (one per contact).

:class:`Phase` is the state after a sample (the state machine is drawn in
:mod:`beaksense.estimation.pipeline`); :class:`ContactEvent` is one contact from its impact
to its release, with its JSON (docs/log-format.md).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from enum import IntEnum
from typing import Any

from beaksense.estimation.contact import Reason


class Phase(IntEnum):
    """State of the pipeline after a sample (see the module docstring)."""

    NO_DATA = 0
    FREE = 1
    SETTLING = 2
    ESTIMATING = 3
    RELEASED = 4

    @property
    def label(self) -> str:
        """Lower-case name, for tables and JSON."""
        return self.name.lower()


#: Labels indexed by phase code (``PHASES[Phase.FREE] == "free"``).
PHASES: tuple[str, ...] = tuple(p.label for p in Phase)

_OK_LABEL = Reason.VALID.label


@dataclass
class ContactEvent:
    """One contact, from the detected impact to its release (or the end of the recording).

    ``contact_point_m``/``force_n`` are the settled estimate: the last valid estimate before
    release or the end, taken at ``estimate_time_s``; ``None`` when there was none.
    """

    impact_time_s: float
    impact_index: int
    estimate_time_s: float | None = None
    estimate_index: int | None = None
    contact_point_m: float | None = None
    force_n: float | None = None
    valid: bool = False
    release_time_s: float | None = None
    release_index: int | None = None
    n_valid_estimates: int = 0
    reason: str = "no_estimate"
    contact_point_std_m: float | None = None
    force_std_n: float | None = None
    contact_frequency_rad_s: float | None = None
    frequency_points_m: list[float] | None = None
    frequency_consistent: bool | None = None
    object_compliance_m_per_n: float | None = None
    object_compliance_std_m_per_n: float | None = None
    reason_counts: dict[int, int] = field(default_factory=dict, repr=False)
    witness: Any = field(default=None, repr=False)

    def to_json(self) -> dict[str, Any]:
        """The event as a JSON object (SI units, ``null`` where none; docs/log-format.md)."""
        out = asdict(self)
        del out["reason_counts"], out["witness"]
        return out

    def settle(
        self,
        index: int,
        time_s: float,
        point_m: float,
        force_n: float,
        point_std_m: float | None = None,
        force_std_n: float | None = None,
    ) -> None:
        """Record a valid estimate as the event's settled one."""
        self.estimate_index, self.estimate_time_s = index, time_s
        self.contact_point_m, self.force_n = point_m, force_n
        self.contact_point_std_m, self.force_std_n = point_std_m, force_std_n
        self.valid, self.reason = True, _OK_LABEL

    def count_reason(self, reason: int, n: int = 1) -> None:
        """Count ``n`` estimating samples that carried ``reason``."""
        counts = self.reason_counts
        counts[reason] = counts.get(reason, 0) + n

    def name_reason(self) -> None:
        """At the event's end: an event without a valid estimate names the reason that held
        most of the time, and the frequency witness is checked against the settled point."""
        if not self.valid and self.reason_counts:
            top = max(sorted(self.reason_counts), key=self.reason_counts.__getitem__)
            self.reason = Reason(top).label
        w = self.witness
        if w is not None:
            if self.valid and self.contact_point_m is not None:
                w = w.checked(self.contact_point_m, self.contact_point_std_m or 0.0)
            if w.omega_rad_s == w.omega_rad_s:
                self.contact_frequency_rad_s = w.omega_rad_s
                self.frequency_points_m = list(w.candidates_m)
            self.frequency_consistent = w.consistent
