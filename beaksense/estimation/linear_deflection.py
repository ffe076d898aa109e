"""The linear statics' tip deflection and its validity limit, with no import beyond Python.

The contact estimator's linear model (eqs. 10–11 of Feliu-Talegón et al., "Robotic bird
beak: flexible link for contact detection and force estimation") assumes small
deflections: a load F at u deflects the tip by

    v = F u² (3L − u) / (6 EI)                     (Euler–Bernoulli cantilever)

and the model holds while v stays within :data:`DEFLECTION_LIMIT_FRACTION` of L. One
formula and one limit for the per-sample paths (the contact estimator, the tracker, the
object-compliance fit), their array twins, the large-deflection table's build, the design
screen and the force controller's reach: every one imports them from here.
"""

from __future__ import annotations

from typing import Any

#: Tip deflection (fraction of L) above which the linear estimates are invalid (the
#: paper's small-deflection hypothesis).
DEFLECTION_LIMIT_FRACTION = 0.10


def tip_deflection_fraction(force_n: Any, point_m: Any, length_m: Any, ei_nm2: Any) -> Any:
    """v / L = F u² (3L − u) / (6 EI L): the linear tip deflection of a load F [N] at u [m]
    over L (L [m], EI [N·m²]); floats or arrays alike (plain arithmetic)."""
    return force_n * point_m * point_m * (3.0 * length_m - point_m) / (6.0 * ei_nm2 * length_m)


__all__ = ["DEFLECTION_LIMIT_FRACTION", "tip_deflection_fraction"]
