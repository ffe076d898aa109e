"""Shared fixtures, markers and Hypothesis profiles.

Markers (``pytest -m NAME``), given here so that a test's kind follows from its name or
module and nothing has to be remembered when a test is added:

- ``fuzz``: the long property-based targets of ``tests/test_fuzz.py``; ``make test`` runs a
  few hundred examples each, ``make fuzz`` the long run.
- ``twin``: a test that compares two implementations of the same arithmetic (a per-sample
  kernel and its array, block or compiled twin; streaming and batch); its name contains
  ``twin``, ``equal``, ``identical`` or ``agree``, or its module is one of
  :data:`TWIN_MODULES`. Their tolerances come from round-off estimates
  (``tests/roundoff.py``); CI runs them again with NumPy's SIMD dispatch limited.
- ``golden``: a test that compares output with a committed document (the torture table,
  the reproduction's metrics, the config tables, the README); CI runs them again with the
  SIMD dispatch limited too.
- ``validation``: the long checks against independent physics, run by ``make validate``
  (in CI too), not ``make test``: the estimator's targets on the independent validation
  set (``tests/test_validation_targets.py``), the PyElastica engine against the
  co-rotational beam (:data:`VALIDATION_MODULES`) and the design σ against a Monte Carlo
  of the whole estimator on the three sensor families (:data:`VALIDATION_TESTS`).

Hypothesis runs derandomised by default (the same examples on every machine and run);
``BEAKSENSE_HYPOTHESIS_PROFILE=random`` (``make fuzz``) draws new ones.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import pytest
from hypothesis import settings

from beaksense.config import SensorConfig

settings.register_profile("derandomized", derandomize=True, print_blob=True)
settings.register_profile("random", derandomize=False, print_blob=True)
settings.load_profile(os.environ.get("BEAKSENSE_HYPOTHESIS_PROFILE", "derandomized"))

#: Modules whose every test compares two implementations (kernels, blocks, compiled paths).
TWIN_MODULES = {
    "test_kernels",
    "test_batch_compiled",
    "test_blocks_io",
    "test_sim_kernel_compiled",
    "test_sim_banded",
}
#: Modules that compare output with a committed document.
GOLDEN_MODULES = {
    "test_torture",
    "test_reproduce",
    "test_report_render",
    "test_report_summary",
    "test_readme",
    "test_config",
}
_TWIN_NAME = re.compile(r"twin|equal|identical|agree")
#: Modules of long cross-checks against another simulator (``make validate``).
VALIDATION_MODULES = {"test_sim_cosserat"}
#: Long Monte Carlo checks of single tests, by name (``make validate``).
VALIDATION_TESTS = {"test_design_sigma_within_15_percent_of_the_estimators_monte_carlo"}


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        module = item.module.__name__.rsplit(".", 1)[-1] if item.module else ""
        if module == "test_fuzz":
            item.add_marker(pytest.mark.fuzz)
        if module in TWIN_MODULES or _TWIN_NAME.search(item.name):
            item.add_marker(pytest.mark.twin)
        if module in GOLDEN_MODULES:
            item.add_marker(pytest.mark.golden)
        if module in VALIDATION_MODULES or item.originalname in VALIDATION_TESTS:
            item.add_marker(pytest.mark.validation)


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
