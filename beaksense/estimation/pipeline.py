"""The real-time contact pipeline: filters, impact detector, estimator, event state machine.

State machine (one event per contact)::

    free ──|Γ1 − Γ1^p| > γ──▶ settling ──Δt1 = settle_s──▶ estimating
      ▲                                                       │ filtered F_c,e < release_force_n
      └────────────── rearm_s ──────────── released ◀─────────┘

* **free**: the free-motion model predicts Γ1^p (``beaksense.model.free_motion``); the
  impact instant t_c is the first valid sample with |Γ1^p − Γ1| > γ (paper IV-A).
* **settling**: the beam bounces on the object and rings at its contact frequencies; the
  detector is off, so the bounces of the first tens of milliseconds belong to this event.
* **estimating**: eqs. 10–12 on the low-pass-filtered Γ1, Γ2 and θu, every sample, each
  with a validity reason. The estimator is a steady-state one, so an estimate is valid
  only while the filtered force is steady (``steady_rate_per_s``): this rejects the
  filter's convergence after impact and the unloading before a release, when the
  filtered signals mix contact history with free-motion inertia. The event's settled
  estimate is the last valid one.
* **released**: the filtered force fell below ``release_force_n``; after ``rearm_s`` the
  free-motion model restarts at equilibrium and the detector re-arms.

Timing is counted in samples of ``sample_period_s`` (uniform sampling); times reported in
events come from the recording's ``t``.

The equations live in kernels, each with a scalar step and its array twin side by side:
input conditioning (``conditioning.py``: hold last valid, repair bad times), the low-pass
filters (``lowpass.SignalFilters``), the free-motion model
(``beaksense.model.free_motion.FreeMotionPredictor``) and eqs. 10–12 with their checks
(``contact.ContactEstimator``). Over those kernels sit the phase logic and two drivers,
which give the same results:

* :class:`StreamingPipeline` — one sample at a time, plain Python floats, O(1) state, no
  NumPy per sample (the kernels' scalar steps); :func:`run_streaming` runs it over a whole
  recording;
* :class:`BatchPipeline` — blocks of samples through the kernels' array twins, carrying the
  same state from block to block, so a file read in blocks equals streaming sample for
  sample in constant memory; :func:`run_batch` runs it over a whole recording. With numba
  installed (the ``fast`` extra), large blocks of the paper method go through compiled
  per-sample loops instead (:mod:`beaksense.estimation.compiled_batch`: the filters, the
  phase walk and eqs. 10–12 in two loops), with the same results (docs/batch.md).

This module holds the two whole-recording entry points and names the pipeline's public
parts, which live in one module per job:

* :mod:`~beaksense.estimation.events` — :class:`Phase` and :class:`ContactEvent` (its JSON);
* :mod:`~beaksense.estimation.results` — :class:`PipelineResult`, its columns and units;
* :mod:`~beaksense.estimation.pipeline_base` — the kernels of a configuration, the event
  bookkeeping and the plausibility rules of a held contact, shared by both methods;
* :mod:`~beaksense.estimation.pipeline_paper` and
  :mod:`~beaksense.estimation.pipeline_beaksense` — the two methods' per-sample state
  machines;
* :mod:`~beaksense.estimation.streaming` — the streaming driver;
* :mod:`~beaksense.estimation.batch` — the batch driver and the choice of its kernels.

A sample with a non-finite reading never raises: it is flagged ``NON_FINITE_INPUT``, the
filters and the model are fed the last valid reading instead, and estimates resume with
valid samples.
"""

from __future__ import annotations

import warnings

from beaksense.config import SensorConfig
from beaksense.errors import ConfigWarning
from beaksense.estimation.batch import (
    BATCH_KERNELS,
    COMPILED_BREAK_EVEN_SAMPLES,
    RUN_SAMPLES,
    WORK_SAMPLES,
    BatchPipeline,
    compiled_batch_kernels,
    uses_compiled_kernels,
)
from beaksense.estimation.events import PHASES, ContactEvent, Phase
from beaksense.estimation.pipeline_base import (
    PAPER_NOISE_PER_THRESHOLD,
    PAPER_NOISE_WINDOW_S,
    WARMUP_S,
    PipelineSettings,
    frequency_estimator,
)
from beaksense.estimation.results import SAMPLE_UNITS, PipelineResult
from beaksense.estimation.streaming import StreamingPipeline, step_samples
from beaksense.recording import Recording

__all__ = [
    "BATCH_KERNELS",
    "COMPILED_BREAK_EVEN_SAMPLES",
    "PAPER_NOISE_PER_THRESHOLD",
    "PAPER_NOISE_WINDOW_S",
    "PHASES",
    "RUN_SAMPLES",
    "SAMPLE_UNITS",
    "WARMUP_S",
    "WORK_SAMPLES",
    "BatchPipeline",
    "ContactEvent",
    "Phase",
    "PipelineResult",
    "PipelineSettings",
    "StreamingPipeline",
    "compiled_batch_kernels",
    "frequency_estimator",
    "run_batch",
    "run_streaming",
    "step_samples",
    "uses_compiled_kernels",
]


def _warn_if_another_sensor(cfg: SensorConfig, recording: Recording) -> None:
    """A :class:`ConfigWarning` when the recording's own configuration is another sensor."""
    recorded = getattr(recording, "config", None)
    if recorded is None:
        return
    diff = cfg.sensor_differences(recorded)
    if diff:
        shown = "; ".join(diff[:4]) + ("; …" if len(diff) > 4 else "")
        warnings.warn(
            f"{recording.source}: estimated with a configuration of another sensor than the "
            f"recording's own (given vs recorded: {shown}); pass recording.config to use "
            "the recorded sensor",
            ConfigWarning,
            stacklevel=3,
        )


def run_streaming(
    cfg: SensorConfig,
    recording: Recording,
    gravity_compensation: bool = True,
    threshold_nm: float | None = None,
) -> PipelineResult:
    """Feed a recording sample by sample through :class:`StreamingPipeline`.

    ``cfg`` is used as given; if the recording carries another sensor's configuration
    (``recording.config``, read from its file) a :class:`~beaksense.errors.ConfigWarning`
    names the differences (pass ``recording.config`` to use the recorded sensor).
    """
    _warn_if_another_sensor(cfg, recording)
    p = StreamingPipeline(cfg, gravity_compensation, threshold_nm)
    r = recording
    out = step_samples(p, r.t, [r.gamma1, r.gamma2, r.theta_m, r.theta_l])
    out.events = p.finish()
    return out


def run_batch(
    cfg: SensorConfig,
    recording: Recording,
    gravity_compensation: bool = True,
    threshold_nm: float | None = None,
    kernel: str = "auto",
) -> PipelineResult:
    """Whole-array pipeline (:class:`BatchPipeline` in one block, its ``kernel``); same
    results as :func:`run_streaming` (and the same warning when ``recording.config``
    describes another sensor than ``cfg``)."""
    _warn_if_another_sensor(cfg, recording)
    p = BatchPipeline(cfg, gravity_compensation, threshold_nm, kernel)
    out = p.process(
        recording.t, recording.gamma1, recording.gamma2, recording.theta_m, recording.theta_l
    )
    out.events = p.finish()
    return out
