"""The paper's published numbers (section V, Tables I and II), for side-by-side reports.

These are data from the paper, not parameters of our model: nothing in the simulator or
the estimator reads them. Units: mm and N as printed in the paper.
"""

from __future__ import annotations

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
