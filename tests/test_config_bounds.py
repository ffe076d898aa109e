"""Upper bounds on every configuration key, warnings for keys the estimator ignores, and
no internal error from any TOML or value."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import pytest

from beaksense.config import (
    KEYS,
    BeamConfig,
    SensorConfig,
    config_from_mapping,
    config_from_toml,
    load_config,
)
from beaksense.errors import ConfigError, ConfigWarning, LogFormatError

ROOT = Path(__file__).resolve().parents[1]


def test_every_numeric_key_has_a_finite_upper_bound_and_a_reason():
    cfg = SensorConfig()
    for spec in KEYS:
        if spec.choices:
            continue
        bound = spec.upper_bound(cfg)
        assert math.isfinite(bound), spec.name
        assert spec.reason and spec.maximum_text, spec.name
        if spec.default is not None:
            assert abs(spec.default) <= bound, spec.name


@pytest.mark.parametrize(
    "section, key, value, words",
    [
        (
            "estimator",
            "servo_compliance_rad_per_nm",
            1000.0,
            ("2π / range_nm = 8.37758", "a full turn"),
        ),
        ("estimator", "release_force_n", 1000.0, ("range_nm / x2_m = 9.52381", "saturates")),
        ("beam", "diameter_m", 1e300, ("length_m / 4 = 0.075", "slender")),
        ("estimator", "acceleration_filter_rad_s", 1e300, ("100 / sample_period_s = 20000",)),
        ("calibration", "gauge1_gain_nm_per_unit", -1e9, ("|gauge1_gain_nm_per_unit| must",)),
        ("control", "tracking_tolerance_rad", 4.0, ("must be <= 3.14159 rad: a tolerance",)),
        ("beam", "mass_kg", 1e3, ("osmium",)),
    ],
)
def test_a_value_above_its_bound_names_file_key_value_bound_and_reason(section, key, value, words):
    with pytest.raises(ConfigError) as info:
        config_from_mapping({section: {key: value}}, "my.toml")
    text = str(info.value)
    assert text.startswith(f"my.toml: [{section}] {key} = {value:g}")
    assert "must be <=" in text
    for w in words:
        assert w in text


def test_a_derived_bound_follows_the_other_keys():
    # the same release force is fine with gauges of a larger range
    with pytest.raises(ConfigError, match="release_force_n"):
        config_from_mapping({"estimator": {"release_force_n": 20.0}})
    cfg = config_from_mapping({"gauges": {"range_nm": 2.0}, "estimator": {"release_force_n": 20.0}})
    assert cfg.estimator.release_force_n == 20.0


def test_every_shipped_config_is_valid():
    files = [
        p
        for folder in ("examples", "docs", "validation", "benchmarks", "tools")
        for p in (ROOT / folder).glob("**/*.toml")
        if p.name != "manifest.toml" and not p.name.endswith(".csv.toml")
    ]
    files += list(ROOT.glob("validation/*/families/*.toml"))
    assert len(files) >= 8
    with warnings.catch_warnings():
        warnings.simplefilter("error", ConfigWarning)
        for p in files:
            cfg = load_config(p)
            # and with the simulator's compliant servo, as the validation sets run them
            cfg.with_values(
                estimator__servo_compliance_rad_per_nm=1.0 / 0.6,
                estimator__servo_damping_nms_per_rad=0.01,
                estimator__hub_inertia_kg_m2=2e-6,
            )


@pytest.mark.parametrize(
    "text",
    [
        "a = " + "[" * 10_000 + "]" * 10_000,
        "a = " + "{b = " * 5_000 + "1" + "}" * 5_000,
        "[beam]\nlength_m = " + "[" * 900 + "]" * 900,
        "[" + ".".join(["a"] * 10_000) + "]",
    ],
)
def test_deeply_nested_toml_is_a_config_error(text):
    with pytest.raises(ConfigError, match=r"^deep\.toml: "):
        config_from_toml(text, "deep.toml")


def test_deeply_nested_sidecar_is_a_log_format_error(tmp_path):
    from beaksense.io.provenance import read_sidecar

    csv = tmp_path / "x.csv"
    csv.write_text("t\n0\n", encoding="utf-8")
    (tmp_path / "x.csv.toml").write_text("a = " + "[" * 10_000 + "]" * 10_000, "utf-8")
    with pytest.raises(LogFormatError, match=r"x\.csv\.toml: unreadable metadata sidecar"):
        read_sidecar(csv)


def test_a_string_or_none_for_a_number_is_a_config_error():
    with pytest.raises(ConfigError, match=r"\[beam\] length_m must be a number in m, got str"):
        SensorConfig().with_values(beam__length_m="0.3")
    with pytest.raises(ConfigError, match=r"\[beam\] length_m must be a number in m, got str"):
        config_from_mapping({"beam": {"length_m": "0.3"}})
    with pytest.raises(ConfigError, match=r"\[beam\] length_m must be a number in m, got str"):
        SensorConfig(beam=BeamConfig(length_m="0.3"))  # type: ignore[arg-type]
    with (
        pytest.raises(ConfigError, match=r"\[beam\] length_m must be a number in m, got None"),
        warnings.catch_warnings(),
    ):
        warnings.simplefilter("ignore", ConfigWarning)
        SensorConfig().with_values(beam__length_m=None)
    with pytest.raises(ConfigError, match=r"\[beam\] must be a BeamConfig"):
        SensorConfig(beam="x")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="a table of sections"):
        config_from_mapping([1])  # type: ignore[arg-type]


def _warnings(text: str, tmp_path: Path) -> list[str]:
    p = tmp_path / "c.toml"
    p.write_text(text, encoding="utf-8")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        load_config(p)
    return [str(w.message) for w in caught if issubclass(w.category, ConfigWarning)]


def test_keys_the_paper_method_ignores_warn_once_naming_them(tmp_path):
    found = _warnings(
        '[estimator]\nmethod = "paper"\noffset_memory_s = 5.0\nimpact_alarm_sigmas = 12.0\n'
        "cutoff_rad_s = 20.0\n",
        tmp_path,
    )
    assert len(found) == 1
    assert "offset_memory_s, impact_alarm_sigmas (with method = 'paper')" in found[0]
    assert "cutoff_rad_s" not in found[0]  # the paper's estimator reads it


def test_keys_of_the_cusum_warn_with_the_fixed_detector(tmp_path):
    found = _warnings('[estimator]\nimpact_method = "fixed"\nimpact_drift_sigmas = 2.0\n', tmp_path)
    assert found == [
        f"{tmp_path / 'c.toml'}: [estimator] the configured estimator ignores "
        "impact_drift_sigmas (with impact_method = 'fixed'): they have no effect"
    ]


def test_no_warning_for_defaults_or_keys_the_method_reads(tmp_path):
    assert _warnings('[estimator]\nmethod = "paper"\noffset_memory_s = 2.0\n', tmp_path) == []
    assert _warnings("[estimator]\noffset_memory_s = 5.0\n", tmp_path) == []
    assert _warnings('[estimator]\nmethod = "paper"\nsettle_s = 0.4\n', tmp_path) == []


def test_with_values_does_not_warn_for_ignored_keys():
    # the library sets every method's keys itself (comparisons of both methods)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ConfigWarning)
        SensorConfig().with_values(estimator__method="paper", estimator__offset_memory_s=1.0)


def test_a_default_is_not_held_to_a_bound_derived_from_changed_keys():
    # tiny gauges: the prototype's release force stays (its contacts read as saturated) ...
    cfg = config_from_mapping({"gauges": {"range_nm": 0.001}})
    assert cfg.estimator.release_force_n == 0.03
    # ... but a release force written for them is held to range_nm / x2_m
    with pytest.raises(ConfigError, match=r"release_force_n = 0\.05 N: .* <= range_nm / x2_m"):
        config_from_mapping({"gauges": {"range_nm": 0.001}, "estimator": {"release_force_n": 0.05}})
