"""The beam elements, at :mod:`beaksense.model.fem` (the grasp controller's plant model,
:func:`beaksense.control.plant.plant_model`, builds on them too); this name stays for the
simulator's modules."""

from beaksense.model.fem import (
    HALF_BANDWIDTH,
    MIN_ELEMENTS,
    BeamMesh,
    banded_matvec,
    build_mesh,
    element_mass,
    element_stiffness,
    element_uniform_load,
    hermite_curvature,
    hermite_shape,
    to_banded,
)

__all__ = [
    "HALF_BANDWIDTH",
    "MIN_ELEMENTS",
    "BeamMesh",
    "banded_matvec",
    "build_mesh",
    "element_mass",
    "element_stiffness",
    "element_uniform_load",
    "hermite_curvature",
    "hermite_shape",
    "to_banded",
]
