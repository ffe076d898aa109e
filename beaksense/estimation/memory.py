"""Exponential memories: the weight of a sample one period older, exp(−T/τ).

Every running mean and recursive sum of the estimators that forgets with a time constant τ
(the contact-point fit's ``point_memory_s``, the ring's memory, the detector's covariance,
the contact plausibility's one-sample changes) weighs a sample one period T older by
λ = exp(−T/τ). This module holds that one formula, with no import beyond :mod:`math`, so
that the dependency-free streaming core (:mod:`beaksense.estimation.detection`) and the
NumPy-built settings (:mod:`beaksense.estimation.tracking_settings`) call the same function.
The low-pass filter's coefficient exp(−ωc T) is the same pole written with ωc = 1/τ
(:func:`beaksense.estimation.lowpass.lowpass_coefficients`; kept in that form, since
T/(1/ωc) rounds differently from ωc T).
"""

from __future__ import annotations

import math


def memory_factor(sample_period_s: float, memory_s: float) -> float:
    """λ = exp(−T/τ): the weight of a sample one period T [s] older in an exponential
    memory of time constant τ = ``memory_s`` [s]."""
    return math.exp(-sample_period_s / memory_s)


__all__ = ["memory_factor"]
