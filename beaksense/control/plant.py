"""The plant the grasp controller acts on, linearised, for control design (extra ``[control]``).

:func:`plant_model` is the beak held by the object at x_c — the FE beam of
:mod:`beaksense.model.fem` (the simulator's elements), the servo, the object — from the
motor command θ_cmd [rad] to the contact force F [N], sampled as the loop samples it, as a
python-control ``StateSpace``:

* **beam and servo**: M q̈ + C q̇ + K q = b₀ u + b₁ u̇ on the free DOFs of the clamped beam,
  u = θ_cmd − θ_contact. A compliant servo (k_s = 1/c from ``[estimator]
  servo_compliance_rad_per_nm``, damping c_s, hub inertia J) drives the hub DOF with
  k_s u + c_s u̇; a rigid one (c = 0) prescribes the hub angle, whose stiffness coupling
  moves to the right-hand side (−k_φ (u + β_R u̇); as in the stepped simulator the motor
  moves linearly within a sample, so its inertial coupling drops). C is the simulator's
  Rayleigh damping β_R K (ζ = ``damping_ratio`` at the first free-cantilever frequency)
  plus c_s on the hub. Gravity's linear part is a constant load: it sets the operating
  point, not the increments.
* **object**: a spring k at x_c, the contact linearised (held, bilateral): k = 1/C_o for a
  compliant object of compliance C_o [m/N] (with its damper), else a spring
  :data:`RIGID_CONTACT_FACTOR` times stiffer than the beam at x_c (a rigid object: its
  static error is 1/RIGID_CONTACT_FACTOR). F = −k v(x_c) (−k w_φ u for the rigid servo's
  prescribed hub): closing the motor (u < 0) raises F, so the DC gain is −G(x_c)
  (:func:`beaksense.control.schedule.plant_gain_n_per_rad`, with the object in series).
* **sampling**: the command computed from the sample at t_k reaches the board at t_{k+1}
  and the motor moves linearly to it by t_{k+2}: the continuous model discretised with a
  first-order hold at T, times z⁻².

:func:`loop_transfer` closes it with the controller's linearised law (the integral law on
the low-passed force, scheduled on G(x_c)); :func:`loop_margins` gives its gain and phase
margins (docs/control.md).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from beaksense.config import SensorConfig
from beaksense.control.schedule import series_gain_n_per_rad
from beaksense.extras import require
from beaksense.model.fem import build_mesh
from beaksense.model.modes import free_cantilever_frequencies

#: A rigid object is a spring this many times the beam's own point stiffness 3EI/x_c³.
RIGID_CONTACT_FACTOR = 1e5
#: The simulator's defaults (``beaksense.sim.servo.ServoParams``, ``DampingParams``; a
#: test keeps them equal): servo damping [N·m·s/rad], hub inertia [kg·m²], Rayleigh ζ.
SERVO_DAMPING_NMS_RAD = 0.01
HUB_INERTIA_KG_M2 = 2e-6
DAMPING_RATIO = 0.01
#: Elements of the beam (the first contact mode converges to < 0.1 % by 40).
N_ELEMENTS = 60


def continuous_plant(
    cfg: SensorConfig,
    contact_point_m: float,
    *,
    object_compliance_m_per_n: float = 0.0,
    object_damping_n_s_per_m: float = 0.0,
    n_elements: int = N_ELEMENTS,
    servo_damping_nms_rad: float = SERVO_DAMPING_NMS_RAD,
    hub_inertia_kg_m2: float = HUB_INERTIA_KG_M2,
    damping_ratio: float = DAMPING_RATIO,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C, D) of the continuous plant u = θ_cmd − θ_contact → F (module docstring).

    The state is (q, p) with p = M q̇ − b₁ u, which takes the input's derivative out of the
    equations: q̇ = M⁻¹(p + b₁ u), ṗ = −K_c q − C M⁻¹(p + b₁ u) + b₀ u.
    """
    L, EI, rho = cfg.length_m, cfg.flexural_rigidity_nm2, cfg.linear_density_kg_m
    x = float(contact_point_m)
    if not 0.0 < x <= L:
        raise ValueError(f"contact point {x} m must lie in (0, L = {L}] m")
    mesh = build_mesh(n_elements, L, EI, rho)
    c_servo = cfg.estimator.servo_compliance_rad_per_nm
    rigid = c_servo == 0.0
    free = np.arange(2 if rigid else 1, mesh.n_dofs)
    K = mesh.stiffness[np.ix_(free, free)].copy()
    M = mesh.mass[np.ix_(free, free)].copy()
    beta = 2.0 * damping_ratio / float(free_cantilever_frequencies(cfg, 1)[0])
    C = beta * K
    n = free.size
    b0 = np.zeros(n)
    b1 = np.zeros(n)
    row = mesh.displacement_row(x)
    g = row[free]
    w_phi = float(row[1]) if rigid else 0.0
    if rigid:
        k_phi = mesh.stiffness[free, 1]
        b0 -= k_phi
        b1 -= beta * k_phi
    else:
        ks = 1.0 / c_servo
        K[0, 0] += ks
        M[0, 0] += hub_inertia_kg_m2
        C[0, 0] += servo_damping_nms_rad
        b0[0] += ks
        b1[0] += servo_damping_nms_rad
    if object_compliance_m_per_n > 0.0:
        k_c = 1.0 / object_compliance_m_per_n
        c_c = object_damping_n_s_per_m
    else:
        k_c = RIGID_CONTACT_FACTOR * 3.0 * EI / x**3
        c_c = 0.0
    gg = np.outer(g, g)
    K += k_c * gg
    C += c_c * gg
    b0 -= k_c * w_phi * g
    b1 -= c_c * w_phi * g
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), Minv], [-K, -C @ Minv]])
    B = np.concatenate([Minv @ b1, b0 - C @ (Minv @ b1)])[:, None]
    # F = −k v(x_c) − c v̇(x_c): v = g·q + w_φ u, v̇ = g·M⁻¹(p + b₁ u) (+ w_φ u̇, left out)
    Cout = np.concatenate([-k_c * g, -c_c * (g @ Minv)])[None, :]
    D = np.array([[-k_c * w_phi - c_c * float(g @ Minv @ b1)]])
    return A, B, Cout, D


def plant_model(
    cfg: SensorConfig,
    contact_point_m: float,
    *,
    object_compliance_m_per_n: float = 0.0,
    object_damping_n_s_per_m: float = 0.0,
    n_elements: int = N_ELEMENTS,
    continuous: bool = False,
) -> Any:
    """The linearised beak + servo + object + sampling delay, θ_cmd [rad] → F [N].

    Parameters
    ----------
    cfg : SensorConfig
        The beam, the servo's compliance (``[estimator] servo_compliance_rad_per_nm``; 0 is
        a rigid servo) and the sample period.
    contact_point_m : float
        x_c [m].
    object_compliance_m_per_n, object_damping_n_s_per_m : float
        A compliant object's 1/k [m/N] and damping [N·s/m] (0: rigid).
    n_elements : int
        Beam elements.
    continuous : bool
        Return the continuous-time plant (no sampling, no delay).

    Returns
    -------
    control.StateSpace
        Discrete (dt = T) unless ``continuous``; DC gain −G(x_c) with the object in series.

    Raises
    ------
    MissingExtraError
        python-control is not installed (``pip install 'beaksense[control]'``).
    """
    ct = require("control", "the plant model")
    A, B, C, D = continuous_plant(
        cfg,
        contact_point_m,
        object_compliance_m_per_n=object_compliance_m_per_n,
        object_damping_n_s_per_m=object_damping_n_s_per_m,
        n_elements=n_elements,
    )
    sys_c = ct.ss(A, B, C, D, inputs="theta_cmd", outputs="force")
    if continuous:
        return sys_c
    T = cfg.estimator.sample_period_s
    sys_d = ct.sample_system(sys_c, T, method="foh")
    delay = ct.ss([[0.0, 0.0], [1.0, 0.0]], [[1.0], [0.0]], [[0.0, 1.0]], [[0.0]], T)
    return ct.series(delay, sys_d)


def scheduled_gain_n_per_rad(
    cfg: SensorConfig, contact_point_m: float, object_compliance_m_per_n: float = 0.0
) -> float:
    """The controller's G(x_c): beam, servo and object in series [N/rad]."""
    return series_gain_n_per_rad(
        contact_point_m,
        cfg.flexural_rigidity_nm2,
        cfg.estimator.servo_compliance_rad_per_nm,
        object_compliance_m_per_n,
    )


def loop_transfer(
    cfg: SensorConfig,
    contact_point_m: float,
    *,
    hold: bool = False,
    object_compliance_m_per_n: float = 0.0,
    n_elements: int = N_ELEMENTS,
) -> Any:
    """The loop transfer L(z) of the force loop at x_c, positive at DC (negative feedback).

    The controller linearised: θ_cmd,k = θ_cmd,k−1 + (α/G) F̄_k (the integral law on the
    force's first-order low-pass F̄, α = T/τ, τ = ``[control] loop_time_constant_s``, ×4
    with ``hold``), scheduled on G(x_c); L = −K(z) P(z).
    """
    ct = require("control", "the loop transfer")
    T = cfg.estimator.sample_period_s
    c = cfg.control
    tau = c.loop_time_constant_s * (4.0 if hold else 1.0)
    alpha = T / tau
    gain = scheduled_gain_n_per_rad(cfg, contact_point_m, object_compliance_m_per_n)
    gf = 1.0 - math.exp(-c.force_filter_rad_s * T)
    lowpass = ct.ss([[1.0 - gf]], [[1.0]], [[gf * (1.0 - gf)]], [[gf]], T)  # gf z/(z − 1 + gf)
    integrator = ct.ss([[1.0]], [[1.0]], [[alpha / gain]], [[alpha / gain]], T)  # (α/G) z/(z − 1)
    plant = plant_model(
        cfg,
        contact_point_m,
        object_compliance_m_per_n=object_compliance_m_per_n,
        n_elements=n_elements,
    )
    return -1.0 * ct.series(plant, lowpass, integrator)


def loop_response(
    cfg: SensorConfig,
    contact_point_m: float,
    omega_rad_s: np.ndarray,
    *,
    hold: bool = False,
    object_compliance_m_per_n: float = 0.0,
    n_elements: int = N_ELEMENTS,
) -> np.ndarray:
    """L(e^{iωT}) of :func:`loop_transfer` at the frequencies ``omega_rad_s``, evaluated
    mode by mode (no python-control needed): the continuous plant's modes s_j with residues
    r_j, each sampled with the first-order hold in closed form,

        P_foh(z) = D + Σ_j r_j [(z − 1)² / (a² T (z − e^{aT})) − (z − 1)/(a² T) − 1/a],
        a = s_j,

    (the hold's (z − 1)²/(T z) times the z-transform of r/(s²(s − a))), times z⁻² and the
    controller; the polynomial or resolvent evaluations of a large-order state space lose
    the digits this keeps."""
    T = cfg.estimator.sample_period_s
    c = cfg.control
    A, B, C, D = continuous_plant(
        cfg,
        contact_point_m,
        object_compliance_m_per_n=object_compliance_m_per_n,
        n_elements=n_elements,
    )
    lam, V = np.linalg.eig(A)
    res = (C @ V)[0] * np.linalg.solve(V, B)[:, 0]
    z = np.exp(1j * np.asarray(omega_rad_s, dtype=float) * T)[:, None]
    a = lam[None, :]
    zm1 = z - 1.0
    terms = zm1 * zm1 / (a * a * T * (z - np.exp(a * T))) - zm1 / (a * a * T) - 1.0 / a
    p_foh = float(D[0, 0]) + np.sum(res[None, :] * terms, axis=1)
    zz = z[:, 0]
    plant = p_foh / (zz * zz)
    tau = c.loop_time_constant_s * (4.0 if hold else 1.0)
    gain = scheduled_gain_n_per_rad(cfg, contact_point_m, object_compliance_m_per_n)
    gf = 1.0 - math.exp(-c.force_filter_rad_s * T)
    lowpass = gf * zz / (zz - (1.0 - gf))
    integrator = (T / tau / gain) * zz / (zz - 1.0)
    return -(integrator * lowpass * plant)


def loop_margins(
    cfg: SensorConfig,
    contact_point_m: float,
    *,
    hold: bool = False,
    object_compliance_m_per_n: float = 0.0,
    n_elements: int = N_ELEMENTS,
    n_frequencies: int = 20000,
) -> tuple[float, float, float, float]:
    """(gain margin [dB], phase margin [deg], phase-crossover ω [rad/s], gain-crossover ω
    [rad/s]) of the force loop at x_c, from :func:`loop_response` on ``n_frequencies``
    log-spaced points from 0.1 rad/s to the Nyquist frequency. The gain margin is the
    smallest −20 log₁₀|L| where the phase crosses −180° (inf if it never does), the phase
    margin 180° + ∠L where |L| first falls through 1."""
    T = cfg.estimator.sample_period_s
    w = np.logspace(-1.0, math.log10(math.pi / T), n_frequencies)
    h = loop_response(
        cfg,
        contact_point_m,
        w,
        hold=hold,
        object_compliance_m_per_n=object_compliance_m_per_n,
        n_elements=n_elements,
    )
    mag = np.abs(h)
    phase = np.unwrap(np.angle(h))
    down = np.nonzero((mag[:-1] >= 1.0) & (mag[1:] < 1.0))[0]
    pm, wc = math.inf, math.nan
    if down.size:
        i = int(down[0])
        f = (mag[i] - 1.0) / (mag[i] - mag[i + 1])
        wc = float(w[i] + f * (w[i + 1] - w[i]))
        pm = float(math.degrees(phase[i] + f * (phase[i + 1] - phase[i])) + 180.0)
        pm = (pm + 180.0) % 360.0 - 180.0
    k = np.floor((phase + math.pi) / (2.0 * math.pi))  # crossings of −180° (mod 360°)
    cross = np.nonzero(k[1:] != k[:-1])[0]
    gm_db, wpc = math.inf, math.nan
    for i in cross.tolist():
        g = -20.0 * math.log10(0.5 * (mag[i] + mag[i + 1]))
        if g < gm_db:
            gm_db, wpc = g, float(0.5 * (w[i] + w[i + 1]))
    return gm_db, pm, wpc, wc


__all__ = [
    "DAMPING_RATIO",
    "HUB_INERTIA_KG_M2",
    "N_ELEMENTS",
    "RIGID_CONTACT_FACTOR",
    "SERVO_DAMPING_NMS_RAD",
    "continuous_plant",
    "loop_margins",
    "loop_response",
    "loop_transfer",
    "plant_model",
    "scheduled_gain_n_per_rad",
]
