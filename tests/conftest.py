"""Shared fixtures."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from beaksense.config import SensorConfig

#: The committed full reproduction (``beaksense reproduce --out docs/results``).
METRICS_JSON = Path(__file__).resolve().parents[1] / "docs" / "results" / "metrics.json"


@pytest.fixture(scope="session")
def cfg() -> SensorConfig:
    """The paper's prototype with the paper's estimator (the beaksense estimator, the
    default, has its own tests: test_tracking.py)."""
    return SensorConfig().with_values(estimator__method="paper")


@pytest.fixture(scope="session")
def document() -> dict:
    """The committed reproduction's metrics.json."""
    if not METRICS_JSON.exists():
        pytest.skip("no committed results")
    return json.loads(METRICS_JSON.read_text(encoding="utf-8"))


@pytest.fixture(scope="session")
def metrics(document):
    """The committed reproduction's metrics as typed records."""
    from beaksense.report.results import Metrics

    return Metrics.from_json(document)
