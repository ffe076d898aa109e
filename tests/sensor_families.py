"""Three sensor families for tests and benchmarks that must hold beyond the prototype: the
prototype itself (heavy and soft: ρ g L³/EI = 0.087), a short stiff aluminium rod and the
light carbon rod of docs/design/carbon.toml (both ≈ 0.006)."""

from __future__ import annotations

import math
from pathlib import Path

from beaksense.config import SensorConfig, load_config

FAMILIES: dict[str, SensorConfig] = {
    "prototype": SensorConfig(),
    # 0.2 m × 3 mm aluminium rod, E = 70 GPa, ρ = 2700 kg/m³, second gauge at 0.05 m
    "aluminium": SensorConfig().with_values(
        beam__length_m=0.2,
        beam__diameter_m=0.003,
        beam__youngs_modulus_pa=70e9,
        beam__mass_kg=None,
        beam__linear_density_kg_m=2700.0 * math.pi * 0.0015**2,
        gauges__x2_m=0.05,
    ),
    "carbon": load_config(Path(__file__).parents[1] / "docs" / "design" / "carbon.toml"),
}
