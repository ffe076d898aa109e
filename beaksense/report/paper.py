"""The paper's published numbers (section V, Tables I and II), for side-by-side reports.

The paper: Feliu-Talegón, Acosta, Feliu-Batlle, Ollero, *A lightweight beak-like sensing
system for grasping tasks of flapping aerial robots*.

These are data from the paper, not parameters of our model: nothing in the simulator or
the estimator reads them. Units: mm and N as printed in the paper. The columns of each
table are also records looked up by contact point (:func:`table1_at`, :func:`table2_at`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: The paper's authors, as cited.
AUTHORS = "Feliu-Talegón, Acosta, Feliu-Batlle, Ollero"
#: The paper's title.
TITLE = "A lightweight beak-like sensing system for grasping tasks of flapping aerial robots"

#: Table I contact points x_c [mm] (the text says "90 mm to 300 mm", the table's last
#: column is 290 mm).
TABLE1_X_MM: tuple[float, ...] = (90, 120, 150, 180, 210, 240, 270, 290)
#: Table I, K = 0 estimator x*_c,e [mm].
TABLE1_X_K0_MM: tuple[float, ...] = (85.8, 114.8, 145.8, 179.4, 219.9, 268.8, 333.0, 373.2)
#: Table I, gravity-aware estimator x_c,e [mm].
TABLE1_X_GRAV_MM: tuple[float, ...] = (88.2, 118.4, 148.5, 178.8, 209.0, 239.1, 269.4, 287.2)
#: Table I, true force of the paper's simulation F_c [N].
TABLE1_F_N: tuple[float, ...] = (1.15, 0.726, 0.43, 0.28, 0.197, 0.148, 0.114, 0.1)
#: Table I, K = 0 estimator F*_c,e [N].
TABLE1_F_K0_N: tuple[float, ...] = (1.05, 0.657, 0.376, 0.23, 0.15, 0.101, 0.068, 0.056)
#: Table I, gravity-aware estimator F_c,e [N].
TABLE1_F_GRAV_N: tuple[float, ...] = (1.13, 0.703, 0.42, 0.275, 0.195, 0.147, 0.113, 0.1)

#: Table II contact points x_c [mm].
TABLE2_X_MM: tuple[float, ...] = (120, 140, 160, 180, 200, 220, 240, 260, 280, 295)
#: Table II estimated contact points x_c,e [mm].
TABLE2_X_EST_MM: tuple[float, ...] = (112, 132, 153, 187, 208, 215, 237, 262, 288, 293)
#: Table II measured (weighing scale) forces F_c [N].
TABLE2_F_N: tuple[float, ...] = (0.59, 0.52, 0.4, 0.3, 0.29, 0.26, 0.24, 0.23, 0.19, 0.18)
#: Table II estimated forces F_c,e [N].
TABLE2_F_EST_N: tuple[float, ...] = (0.62, 0.49, 0.38, 0.29, 0.28, 0.28, 0.25, 0.24, 0.17, 0.19)

#: Headline figures of section V and VI as stated in the text.
HEADLINES: dict[str, float] = {
    "sim_max_x_error_mm": 2.0,  # "a maximum error in the contact point of 2 mm"
    "sim_max_x_error_pct_l": 0.7,  # "around 0.7 % the length of the beam"
    "sim_max_f_error_n": 0.02,  # "an error in the exerted force of 0.02 N"
    "sim_max_f_error_pct": 2.0,  # "2 % the real value"
    "exp_max_x_error_mm": 8.0,
    "exp_max_x_error_pct_l": 2.7,
    "exp_mean_x_error_mm": 5.0,
    "exp_mean_x_error_pct_l": 1.7,
    "exp_max_f_error_n": 0.03,
    "exp_max_f_error_pct": 5.0,
    "delay_min_s": 0.3,
    "delay_max_s": 0.45,
    "omega1_min_rad_s": 116.2,
    "omega1_max_rad_s": 427.3,
    "cutoff_rad_s": 15.0,
    "cutoff_factor": 7.0,  # "about seven times lower than the inferior limit"
    "threshold_nm": 0.01,
    "push_deg": 10.0,
    "x_zone_mm": 10.0,
    "f_zone_n": 0.03,
    "deflection_limit_pct_l": 10.0,
}


@dataclass(frozen=True)
class Table1Column:
    """One contact point of the paper's Table I (mm, N as printed).

    Attributes
    ----------
    x_mm : float
        True contact point x_c.
    x_k0_mm, x_grav_mm : float
        x*_c,e (K = 0 estimator) and x_c,e (gravity-aware).
    f_n, f_k0_n, f_grav_n : float
        True force of the paper's simulation, F*_c,e (K = 0) and F_c,e (gravity-aware).
    """

    x_mm: float
    x_k0_mm: float
    x_grav_mm: float
    f_n: float
    f_k0_n: float
    f_grav_n: float

    @property
    def k0_bias_mm(self) -> float:
        """x*_c,e − x_c: the K = 0 estimator's bias [mm]."""
        return self.x_k0_mm - self.x_mm

    @property
    def f_grav_err_pct(self) -> float:
        """F_c,e / F_c − 1 of the gravity-aware estimator [%]."""
        return 100 * (self.f_grav_n / self.f_n - 1)


@dataclass(frozen=True)
class Table2Column:
    """One contact point of the paper's Table II (mm, N as printed).

    Attributes
    ----------
    x_mm, x_est_mm : float
        True and estimated contact point.
    f_n, f_est_n : float
        Weighing-scale and estimated force.
    """

    x_mm: float
    x_est_mm: float
    f_n: float
    f_est_n: float


#: Table I by contact point [mm].
TABLE1: dict[float, Table1Column] = {
    float(x): Table1Column(x, xk, xg, f, fk, fg)
    for x, xk, xg, f, fk, fg in zip(
        TABLE1_X_MM,
        TABLE1_X_K0_MM,
        TABLE1_X_GRAV_MM,
        TABLE1_F_N,
        TABLE1_F_K0_N,
        TABLE1_F_GRAV_N,
        strict=True,
    )
}
#: Table II by contact point [mm].
TABLE2: dict[float, Table2Column] = {
    float(x): Table2Column(x, xe, f, fe)
    for x, xe, f, fe in zip(TABLE2_X_MM, TABLE2_X_EST_MM, TABLE2_F_N, TABLE2_F_EST_N, strict=True)
}


def _key_mm(x_mm: float) -> float:
    """Contact points are compared to 1 µm (``1e3 * 0.29`` is the table's 290)."""
    return round(x_mm, 3)


def table1_at(x_mm: float) -> Table1Column | None:
    """The paper's Table I column at contact point ``x_mm`` [mm] (None: not in the table)."""
    return TABLE1.get(_key_mm(x_mm))


def table2_at(x_mm: float) -> Table2Column | None:
    """The paper's Table II column at contact point ``x_mm`` [mm] (None: not in the table)."""
    return TABLE2.get(_key_mm(x_mm))


def table2_servo_stiffness_nm_rad(flexural_rigidity_nm2: float, push_deg: float) -> list[float]:
    """Servo stiffness implied by each of Table II's forces [N·m/rad], in table order.

    A push Δθ past first contact splits into the servo's compliance and the beam's
    bending, Δθ = F x_c / k_s + F x_c² / (3 EI) (statics, gravity left out), so the
    weighing-scale force F at x_c implies k_s = F x_c / (Δθ − F x_c² / (3 EI)).

    Parameters
    ----------
    flexural_rigidity_nm2 : float
        EI of the beam [N·m²].
    push_deg : float
        The push past first contact of the experiments [°].
    """
    push = math.radians(push_deg)
    out = []
    for col in TABLE2.values():
        x = col.x_mm / 1e3
        out.append(col.f_n * x / (push - col.f_n * x**2 / (3 * flexural_rigidity_nm2)))
    return out
