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
"""

from beaksense.config import SensorConfig, load_config
from beaksense.estimation.pipeline import (
    ContactEvent,
    PipelineResult,
    StreamingPipeline,
    run_batch,
    run_streaming,
)
from beaksense.io.logs import read_log_csv, write_log_csv
from beaksense.recording import Recording

__version__ = "0.1.0"

__all__ = [
    "ContactEvent",
    "PipelineResult",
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
