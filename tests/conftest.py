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
- ``validation``: the long checks, run by ``make validate`` (in CI too), not ``make test``:
  the estimator's targets on the independent validation set
  (``tests/test_validation_targets.py``), the PyElastica engine against the co-rotational
  beam (:data:`VALIDATION_MODULES`), the design σ against a Monte Carlo of the whole
  estimator on the three sensor families and a quarter hour of noisy free motion
  (:data:`VALIDATION_TESTS`, :data:`VALIDATION_CASES`).
- ``realtime``: a closed loop that must keep up with the wall clock (the FE board on a pty
  against ``beaksense live --control force``, :data:`REALTIME_MODULES`). Its result depends
  on the process being scheduled on time, so ``make test`` runs these after the others, one
  at a time, while the rest run on parallel workers.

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

from beaksense.config import SensorConfig, load_config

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
#: Modules whose processes must keep pace with the wall clock (run alone, after the rest).
REALTIME_MODULES = {"test_live_control_e2e"}
#: Long Monte Carlo checks of single tests, by name (``make validate``).
VALIDATION_TESTS = {
    "test_design_sigma_within_15_percent_of_the_estimators_monte_carlo",
    "test_pipeline_gives_no_false_alarm_in_random_free_motion",  # a quarter hour of samples
}
#: Single cases of a parametrised test, by id (``make validate``): the design σ's Monte Carlo
#: on the two other sensor families (the prototype's stays in ``make test``).
VALIDATION_CASES = {
    f"test_predicted_std_matches_monte_carlo_within_15_percent[{family}-{method}]"
    for family in ("carbon", "glass")
    for method in ("paper", "beaksense")
}


def pytest_configure(config: pytest.Config) -> None:
    """Build the design tables of the configurations the suite runs (the prototype, and its
    compliant-servo example) into the disk cache once, before any worker starts: on a
    fresh machine the large-deflection table takes tens of seconds, and a subprocess that
    built it first (``beaksense live`` under an emulator's connect timeout) would be late."""
    if hasattr(config, "workerinput") or config.option.collectonly:
        return  # an xdist worker (the controller did it), or collection only
    from beaksense.estimation.pipeline import run_batch
    from beaksense.synthetic import synthetic_grasp

    examples = Path(__file__).resolve().parents[1] / "examples"
    for cfg in (SensorConfig(), load_config(examples / "prototype-compliant-servo.toml")):
        run_batch(cfg, synthetic_grasp(cfg, hold_s=0.3).recording)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        module = item.module.__name__.rsplit(".", 1)[-1] if item.module else ""
        if module == "test_fuzz":
            item.add_marker(pytest.mark.fuzz)
        if module in TWIN_MODULES or _TWIN_NAME.search(item.name):
            item.add_marker(pytest.mark.twin)
        if module in GOLDEN_MODULES:
            item.add_marker(pytest.mark.golden)
        if (
            module in VALIDATION_MODULES
            or item.originalname in VALIDATION_TESTS
            or item.name in VALIDATION_CASES
        ):
            item.add_marker(pytest.mark.validation)
        if module in REALTIME_MODULES:
            item.add_marker(pytest.mark.realtime)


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
