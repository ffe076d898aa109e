"""beaksense: contact sensing with two strain gauges on a flexible beam.

Implements Feliu-Talegón et al., "A lightweight beak-like sensing system for grasping
tasks of flapping aerial robots": the beam model (eqs. 4–8), the contact-mode frequencies
(eq. 3, re-derived), the impact detector (IV-A) and the gravity-aware contact point and
force estimator (eqs. 10–12), streaming and batch.

Quick start::

    from beaksense import SensorConfig, run_streaming, read_log_csv
    cfg = SensorConfig()                      # the paper's prototype
    result = run_streaming(cfg, read_log_csv("grasp.csv"))
    for event in result.events:
        print(event.impact_time_s, event.contact_point_m, event.force_n)

The public names below are imported on first use (PEP 562), so that ``import beaksense``
(and ``beaksense --help``) does not load NumPy and SciPy.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

# public name -> module that defines it
_LAZY: dict[str, str] = {
    "SensorConfig": "beaksense.config",
    "load_config": "beaksense.config",
    "BatchPipeline": "beaksense.estimation.pipeline",
    "ContactEvent": "beaksense.estimation.pipeline",
    "Phase": "beaksense.estimation.pipeline",
    "Reason": "beaksense.estimation.contact",
    "PipelineResult": "beaksense.estimation.pipeline",
    "StreamingPipeline": "beaksense.estimation.pipeline",
    "run_batch": "beaksense.estimation.pipeline",
    "run_streaming": "beaksense.estimation.pipeline",
    "read_log_csv": "beaksense.io.logs",
    "write_log_csv": "beaksense.io.logs",
    "Recording": "beaksense.recording",
}

__all__ = [
    "BatchPipeline",
    "ContactEvent",
    "Phase",
    "PipelineResult",
    "Reason",
    "Recording",
    "SensorConfig",
    "StreamingPipeline",
    "__version__",
    "load_config",
    "read_log_csv",
    "run_batch",
    "run_streaming",
    "write_log_csv",
]

if TYPE_CHECKING:
    from beaksense.config import SensorConfig, load_config
    from beaksense.estimation.contact import Reason
    from beaksense.estimation.pipeline import (
        BatchPipeline,
        ContactEvent,
        Phase,
        PipelineResult,
        StreamingPipeline,
        run_batch,
        run_streaming,
    )
    from beaksense.io.logs import read_log_csv, write_log_csv
    from beaksense.recording import Recording


def __getattr__(name: str) -> Any:
    """Import a public name from its module on first access."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later accesses skip this function
    return value


def __dir__() -> list[str]:
    """Module attributes, the lazy public names included."""
    return sorted(set(globals()) | set(_LAZY))
