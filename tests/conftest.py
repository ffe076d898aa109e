"""Shared fixtures."""

from __future__ import annotations

import pytest

from beaksense.config import SensorConfig


@pytest.fixture(scope="session")
def cfg() -> SensorConfig:
    """The paper's prototype."""
    return SensorConfig()
