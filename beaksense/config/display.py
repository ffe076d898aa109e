"""A configuration for people: its derived quantities, the resolved text of ``beaksense
config show``, and the key tables of ``docs/config.md`` (:func:`format_key_tables`).
"""

from __future__ import annotations

import math
from dataclasses import fields

from beaksense.config.keys import _SECTION_CLASSES, KEYS, SECTIONS, key_spec
from beaksense.config.keyspec import KeySpec
from beaksense.config.sensor import SensorConfig


def derived_quantities(cfg: SensorConfig) -> list[tuple[str, float, str]]:
    """Derived quantities as (name, value, unit) rows, for display and reports."""
    b = cfg.beam
    return [
        ("second moment of area I", b.second_moment, "m^4"),
        ("linear density rho", b.linear_density, "kg/m"),
        ("mass m", b.mass, "kg"),
        ("flexural rigidity EI", b.flexural_rigidity, "N·m^2"),
        ("gravity stiffness K at theta_u = 0", cfg.gravity_stiffness(0.0), "1/m^3"),
        ("grasp zone start x2", cfg.grasp_zone_m[0], "m"),
        ("grasp zone end L", cfg.grasp_zone_m[1], "m"),
        (
            "base moment of gravity, horizontal, -rho g L^2/2",
            -b.linear_density * cfg.environment.gravity_m_s2 * b.length_m**2 / 2,
            "N·m",
        ),
    ]


def format_config(cfg: SensorConfig) -> str:
    """Human-readable resolved configuration with derived quantities and units."""
    lines = [f"# sensor configuration from {cfg.source}"]
    for section in SECTIONS:
        lines.append(f"[{section}]")
        part = getattr(cfg, section)
        for f in fields(part):
            value = getattr(part, f.name)
            if value is None:
                continue
            spec = key_spec(section, f.name)
            text = f'"{value}"' if spec.choices else f"{value:.6g}"
            lines.append(f"{f.name:<22} = {text:<12} # {spec.unit}: {spec.doc}")
        lines.append("")
    lines.append("# derived")
    for name, value, unit in derived_quantities(cfg):
        lines.append(f"# {name:<48} {value:.6g} {unit}")
    return "\n".join(lines)


def valid_range(spec: KeySpec) -> str:
    """The documented valid range of a key, as checked by :func:`validate` (the rules of
    :func:`~beaksense.config.sensor._check_rules` that tie keys together are in
    ``docs/config.md``); the reason for the upper bound is :attr:`KeySpec.reason`."""
    if spec.choices:
        return "one of " + ", ".join(f"`{c}`" for c in spec.choices)
    upper = f"<= {spec.maximum_text}"
    if spec.strictly_positive:
        return f"> 0, {upper}"
    if spec.minimum == -math.inf:
        return f"\\|value\\| {upper}"
    return f">= {spec.minimum:g}, {upper}"


def format_key_tables() -> str:
    """Markdown tables of every key (key, default, unit, meaning, valid range, the reason
    for its upper bound), one per section.

    This is the end of ``docs/config.md`` from its ``## [beam]`` heading on; a test checks
    that the committed file still ends with this text.

    Returns
    -------
    str
        One ``## [section]`` heading and table per section, ``—`` for no default.
    """
    blocks = []
    for section in _SECTION_CLASSES:
        rows = [
            f"## [{section}]",
            "",
            "| key | default | unit | meaning | valid range | why not larger |",
            "|---|---|---|---|---|---|",
        ]
        for spec in KEYS:
            if spec.section == section:
                if spec.choices:
                    default = f'`"{spec.default}"`'
                else:
                    default = "—" if spec.default is None else f"{spec.default:g}"
                meaning = spec.doc.replace("|", "\\|")
                reason = spec.reason.replace("|", "\\|") or "—"
                rows.append(
                    f"| `{spec.name}` | {default} | {spec.unit} | {meaning} | "
                    f"{valid_range(spec)} | {reason} |"
                )
        blocks.append("\n".join(rows) + "\n")
    return "\n".join(blocks)
