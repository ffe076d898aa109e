"""Meta-tests of the public API: documented, typed, unknown keywords rejected."""

from __future__ import annotations

import importlib
import inspect

import pytest

from beaksense.config import SensorConfig
from beaksense.errors import ConfigError

CORE = [
    "beaksense.config",
    "beaksense.recording",
    "beaksense.model.statics",
    "beaksense.model.modes",
    "beaksense.model.free_motion",
    "beaksense.estimation.lowpass",
    "beaksense.estimation.contact",
    "beaksense.estimation.impact",
    "beaksense.estimation.pipeline",
    "beaksense.estimation.events",
    "beaksense.estimation.results",
    "beaksense.estimation.streaming",
    "beaksense.estimation.batch",
    "beaksense.io.logs",
    "beaksense.synthetic",
]


def public_callables(module):
    # a package's own names are those defined in it or in its submodules (re-exported)
    inner = module.__name__ + "." if hasattr(module, "__path__") else None
    for name, obj in vars(module).items():
        home = getattr(obj, "__module__", None) or ""
        own = home == module.__name__ or (inner is not None and home.startswith(inner))
        if name.startswith("_") or not own:
            continue
        if inspect.isfunction(obj):
            yield name, obj
        elif inspect.isclass(obj):
            for meth_name, meth in vars(obj).items():
                if not meth_name.startswith("_") and inspect.isfunction(meth):
                    yield f"{name}.{meth_name}", meth


@pytest.mark.parametrize("module_name", CORE)
def test_public_functions_are_documented_and_typed(module_name):
    module = importlib.import_module(module_name)
    missing = []
    found = list(public_callables(module))
    assert found, f"no public callables found in {module_name}"
    for name, fn in found:
        if not (fn.__doc__ or "").strip():
            missing.append(f"{name}: no docstring")
        if "return" not in fn.__annotations__:
            missing.append(f"{name}: no return annotation")
    assert not missing, missing


def test_unknown_keyword_changes_are_rejected():
    with pytest.raises(ConfigError, match="unknown key 'settle'"):
        SensorConfig().with_values(estimator__settle=0.1)
    with pytest.raises(ConfigError, match="unknown section"):
        SensorConfig().with_values(nosuch__x=1.0)
    with pytest.raises(TypeError):
        SensorConfig(beam_length=0.2)  # type: ignore[call-arg]
