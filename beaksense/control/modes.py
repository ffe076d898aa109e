"""The grasp controller's modes, and the pipeline's codes it reads as plain ints."""

from __future__ import annotations

from enum import IntEnum

# pipeline phases (beaksense.estimation.pipeline.Phase), as ints: no import on this path
_SETTLING, _ESTIMATING, _RELEASED = 2, 3, 4
# estimate reasons (beaksense.estimation.contact.Reason): valid, invalid input, x_c too
# uncertain
_REASON_VALID, _REASON_NON_FINITE, _REASON_UNCERTAIN = 0, 2, 8


class ControlMode(IntEnum):
    """What the controller is doing."""

    IDLE = 0
    APPROACH = 1
    CONTACT = 2
    RELEASE = 3

    @property
    def label(self) -> str:
        """Lower-case name."""
        return self.name.lower()


__all__ = ["ControlMode"]
