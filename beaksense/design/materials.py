"""Rod materials for a beam sensor: Young's modulus and density, with sources.

Representative room-temperature values for solid round rods, to choose between material
classes; the rod you buy has its own datasheet, and its E and mass (weigh it) belong in the
configuration file. The ranges are those of the sources; the nominal value is the one the
optimiser uses.

The table, with the sources' ranges, is :func:`materials_table` (and docs/design.md).
Sources: M. F. Ashby, *Materials Selection in Mechanical Design*, 4th ed. (material data
sheets for PEEK, CFRP, GFRP and high-carbon steel); the Victrex 450G datasheet (PEEK,
3.5 GPa; the paper's prototype uses 3.33 GPa); ASTM A228 (music wire); ASM Handbook
vol. 2, shape-memory alloys (NiTi: austenite 70–83 GPa, martensite 28–41 GPa, linear only
below ≈ 1 % strain). Unidirectional pultruded CFRP and GFRP rods sit at the top of the
composite ranges (woven or wrapped carbon tubes near 70 GPa).
"""

from __future__ import annotations

from dataclasses import dataclass

from beaksense.errors import UsageError


@dataclass(frozen=True)
class Material:
    """A rod material.

    Attributes
    ----------
    name : str
        Short key (``"peek"``, ``"cfrp"``, …).
    label : str
        Human-readable name.
    youngs_modulus_pa : float
        Nominal E [Pa].
    density_kg_m3 : float
        Nominal density [kg/m³].
    modulus_range_pa : tuple of float
        Range of E in the sources [Pa].
    source : str
        Where the numbers come from.
    """

    name: str
    label: str
    youngs_modulus_pa: float
    density_kg_m3: float
    modulus_range_pa: tuple[float, float]
    source: str


MATERIALS: dict[str, Material] = {
    m.name: m
    for m in (
        Material(
            "peek",
            "PEEK (unfilled)",
            3.6e9,
            1300.0,
            (3.5e9, 4.2e9),
            "Ashby, Materials Selection in Mechanical Design (4th ed.); Victrex 450G datasheet",
        ),
        Material(
            "cfrp",
            "CFRP, UD pultruded rod",
            120e9,
            1550.0,
            (70e9, 150e9),
            "Ashby, Materials Selection in Mechanical Design (4th ed.), CFRP",
        ),
        Material(
            "gfrp",
            "GFRP, UD pultruded rod",
            40e9,
            2000.0,
            (15e9, 45e9),
            "Ashby, Materials Selection in Mechanical Design (4th ed.), GFRP",
        ),
        Material(
            "steel",
            "spring steel (music wire)",
            207e9,
            7850.0,
            (200e9, 210e9),
            "Ashby (4th ed.), high-carbon steel; ASTM A228",
        ),
        Material(
            "niti",
            "NiTi, superelastic (austenite)",
            75e9,
            6450.0,
            (70e9, 83e9),
            "ASM Handbook vol. 2, shape-memory alloys",
        ),
    )
}


def material(name: str) -> Material:
    """The material called ``name`` (case-insensitive).

    Raises
    ------
    UsageError
        An unknown name; the message lists the known ones.
    """
    key = name.strip().lower()
    if key not in MATERIALS:
        raise UsageError(f"unknown material {name!r} (known: {', '.join(MATERIALS)})")
    return MATERIALS[key]


def materials_table() -> str:
    """The materials as a markdown table (name, E, density, source)."""
    rows = ["| key | material | E [GPa] | E range [GPa] | density [kg/m³] | source |"]
    rows.append("|---|---|---|---|---|---|")
    for m in MATERIALS.values():
        lo, hi = m.modulus_range_pa
        rows.append(
            f"| {m.name} | {m.label} | {m.youngs_modulus_pa / 1e9:g} | {lo / 1e9:g}–{hi / 1e9:g} "
            f"| {m.density_kg_m3:g} | {m.source} |"
        )
    return "\n".join(rows)


__all__ = ["MATERIALS", "Material", "material", "materials_table"]
