"""Sensor configuration: prototype defaults, derived quantities, errors naming key and file."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from beaksense.config import (
    KEYS,
    SensorConfig,
    config_from_mapping,
    format_config,
    format_key_tables,
    key_spec,
    load_config,
)
from beaksense.errors import ConfigError

FULL = """
[beam]
length_m = 0.300
mass_kg = 0.0055
diameter_m = 0.0043
youngs_modulus_pa = 3.33e9

[gauges]
x1_m = 0.0
x2_m = 0.07875

[estimator]
sample_period_s = 0.005
cutoff_rad_s = 15
impact_threshold_nm = 0.01
settle_s = 0.3
"""


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "sensor.toml"
    p.write_text(text)
    return p


def test_prototype_derived_quantities(cfg):
    # the paper's prototype (section V of the paper), from its numbers by hand
    assert cfg.beam.second_moment == pytest.approx(math.pi * 0.0043**4 / 64, rel=1e-12)
    assert cfg.beam.second_moment == pytest.approx(1.6782e-11, rel=1e-4)
    assert cfg.linear_density_kg_m == pytest.approx(0.018333, rel=1e-4)
    assert cfg.flexural_rigidity_nm2 == pytest.approx(0.055884, rel=1e-4)
    assert cfg.grasp_zone_m == (0.07875, 0.3)
    assert cfg.gravity_stiffness(0.0) == pytest.approx(0.0183333 * 9.80665 / 0.055884, rel=1e-4)
    assert cfg.gravity_stiffness(math.pi / 2) == pytest.approx(0.0, abs=1e-15)


def test_full_file_equals_prototype(tmp_path):
    loaded = load_config(write(tmp_path, FULL))
    assert loaded.beam == SensorConfig().beam and loaded.gauges == SensorConfig().gauges
    assert loaded.estimator == SensorConfig().estimator


def test_alternative_keys(tmp_path):
    text = FULL.replace("mass_kg = 0.0055", "linear_density_kg_m = 0.02").replace(
        "diameter_m = 0.0043", "second_moment_m4 = 2e-11"
    )
    c = load_config(write(tmp_path, text))
    assert c.linear_density_kg_m == 0.02 and c.beam.second_moment == 2e-11
    assert c.beam.mass == pytest.approx(0.006)


def test_empty_sections_take_defaults(tmp_path):
    c = load_config(write(tmp_path, "[beam]\n[gauges]\n[estimator]\nsettle_s = 0.5\n"))
    assert c.estimator.settle_s == 0.5 and c.length_m == 0.3


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        (FULL.replace("length_m", "lenght_m"), r"unknown key 'lenght_m' in \[beam\]"),
        (FULL.replace("[gauges]", "[gauge]"), r"unknown section \[gauge\]"),
        (FULL.replace("[estimator]", ""), r"unknown key 'sample_period_s' in \[gauges\]"),
        (
            "length_m = 0.3\n[beam]\n[gauges]\n[estimator]\n",
            r"'length_m' is outside any section; put it under \[beam\]",
        ),
        (FULL.replace("= 0.300", '= "0.3 m"'), r"\[beam\] length_m must be a number in m, got str"),
        (FULL.replace("= 0.300", "= true"), r"\[beam\] length_m must be a number"),
        (FULL.replace("= 0.300", "= -0.3"), r"\[beam\] length_m = -0.3 must be > 0"),
        (FULL.replace("= 0.300", "= 0"), r"\[beam\] length_m = 0.0 must be > 0"),
        (FULL.replace("= 3.33e9", "= -3.33e9"), r"youngs_modulus_pa = -3330000000.0 must be > 0"),
        (
            FULL.replace("x2_m = 0.07875", "x2_m = 0.3"),
            r"\[gauges\] x2_m = 0.3 must be < \[beam\] length_m",
        ),
        (FULL.replace("x2_m = 0.07875", "x2_m = 0.4"), r"x2_m = 0.4 must be <"),
        (FULL.replace("x1_m = 0.0", "x1_m = 0.1"), r"x2_m = 0.07875 must be > x1_m = 0.1"),
        (
            FULL.replace("mass_kg = 0.0055", "mass_kg = 0.0055\nlinear_density_kg_m = 0.02"),
            "only one of mass_kg",
        ),
        (FULL + "\n[beam", "not valid TOML"),
    ],
)
def test_errors_name_key_and_file(tmp_path, text, pattern):
    p = write(tmp_path, text)
    with pytest.raises(ConfigError, match=pattern) as info:
        load_config(p)
    assert str(p) in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_config(tmp_path / "none.toml")


def test_format_shows_values_units_and_derived(cfg):
    text = format_config(cfg)
    assert "flexural rigidity EI" in text and "N·m^2" in text
    assert re.search(r"x2_m\s+= 0.07875", text)


def test_every_key_is_documented():
    doc = (Path(__file__).parents[1] / "docs" / "config.md").read_text()
    for spec in KEYS:
        assert f"`{spec.name}`" in doc, spec.name
        assert f"[{spec.section}]" in doc


def test_key_registry_defaults_match_the_dataclasses():
    # the prototype's values stand in KEYS (docs, messages) and in the dataclasses: one truth
    from dataclasses import fields

    cfg = SensorConfig()
    for spec in KEYS:
        section = getattr(cfg, spec.section)
        assert spec.name in {f.name for f in fields(section)}, spec.name
        assert getattr(section, spec.name) == spec.default, (spec.section, spec.name)


def test_docs_key_tables_match_the_registry():
    # docs/config.md is written by hand up to its tables; the tables (key, default, unit,
    # meaning) must be what the key declarations in beaksense/config/ generate
    doc = (Path(__file__).parents[1] / "docs" / "config.md").read_text(encoding="utf-8")
    tables = doc[doc.index("## [beam]") :]
    assert tables == format_key_tables(), (
        "docs/config.md's key tables differ from beaksense/config/; regenerate them as "
        "docs/config.md says above the tables"
    )


def test_docs_key_tables_list_prototype_values():
    # a few rows written out by hand, so that a wrong generator cannot agree with itself
    text = format_key_tables()
    assert "| `length_m` | 0.3 | m | Free length L of the flexible beam. |" in text
    assert "| `second_moment_m4` | — | m^4 |" in text
    assert "| `youngs_modulus_pa` | 3.33e+09 | Pa |" in text
    assert "| `x2_m` | 0.07875 | m |" in text
    assert "| `gravity_m_s2` | 9.80665 | m/s^2 |" in text
    assert r"Impact threshold γ on \|Γ1^p − Γ1\|. |" in text  # a | in a cell is escaped
    assert [line for line in text.splitlines() if line.startswith("## ")] == [
        "## [beam]",
        "## [gauges]",
        "## [estimator]",
        "## [environment]",
        "## [calibration]",
        "## [control]",
    ]
    assert text.count("\n| `") == len(KEYS)


def test_key_spec_finds_every_key_and_rejects_others():
    for spec in KEYS:
        assert key_spec(spec.section, spec.name) is spec
    with pytest.raises(KeyError, match=r"\[beam\] nosuch_m"):
        key_spec("beam", "nosuch_m")
    assert key_spec("gauges", "x1_m").strictly_positive is False
    assert key_spec("calibration", "theta_m_zero_rad").minimum == -math.inf
    assert key_spec("estimator", "settle_s").unit == "s"


@pytest.mark.parametrize("spec", [s for s in KEYS if s.choices], ids=lambda s: s.name)
def test_choice_keys_name_their_choices(spec):
    where = rf"t\.toml: \[{spec.section}\] {spec.name}"
    for bad in ("nosuch", 1.0, True):
        data = {"beam": {}, "gauges": {}, "estimator": {}, spec.section: {spec.name: bad}}
        with pytest.raises(ConfigError, match=rf"{where} must be one of '"):
            config_from_mapping(data, source="t.toml")
    for good in spec.choices:
        data = {"beam": {}, "gauges": {}, "estimator": {}, spec.section: {spec.name: good}}
        assert getattr(config_from_mapping(data).estimator, spec.name) == good


@pytest.mark.parametrize(
    "spec", [s for s in KEYS if not s.choices], ids=lambda s: f"{s.section}.{s.name}"
)
def test_registry_bounds_are_enforced(spec):
    # every key's bounds, as the registry states them, reject what they should
    def load(value):
        data = {"beam": {}, "gauges": {}, "estimator": {}, spec.section: {spec.name: value}}
        return config_from_mapping(data, source="t.toml")

    where = rf"t\.toml: \[{spec.section}\] {spec.name}"
    with pytest.raises(ConfigError, match=rf"{where} = inf is not finite"):
        load(math.inf)
    with pytest.raises(ConfigError, match=rf"{where} must be a number in {re.escape(spec.unit)}"):
        load("1")
    if spec.strictly_positive:
        with pytest.raises(ConfigError, match=rf"{where} = 0.0 must be > 0 \("):
            load(0.0)
    elif math.isfinite(spec.minimum):
        below = spec.minimum - 1.0
        with pytest.raises(ConfigError, match=rf"{where} = {below} must be >= {spec.minimum}"):
            load(below)
