"""Seeded synthetic recordings produced from the model (not from the FE simulator).

A synthetic grasp is built from the library's own closed-form pieces, so its ground truth
is exact and it costs microseconds per sample:

* free motion before contact: Γ1 from the free-motion model
  (:func:`beaksense.model.free_motion.predict_base_moment`, gravity + inertia + first mode);
  Γ2 from the quasi-static gravity moment at x2;
* contact from the instant the closing beam reaches the object: quasi-static eq. 8 with the
  force of a rigid servo pushing Δθ past first contact, F_c = 3 EI Δθ / x_c², plus a
  decaying vibration at the first contact-mode frequency ω1(λ) (``model.modes``) to give the
  low-pass filter something to remove;
* optional white noise on both gauges (seeded).

It is an illustration and a fast test input. The dynamic finite-element simulator
(``beaksense.sim``) is the reference for the paper's validation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from beaksense.config import SensorConfig
from beaksense.errors import ModelError
from beaksense.model.free_motion import FreeMotionModel, predict_base_moment
from beaksense.model.modes import contact_frequencies
from beaksense.model.statics import force_for_base_rotation
from beaksense.recording import Recording


def minimum_jerk(s: np.ndarray) -> np.ndarray:
    """10 s³ − 15 s⁴ + 6 s⁵ on s clipped to [0, 1]."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s)


@dataclass(frozen=True)
class SyntheticGrasp:
    """A synthetic recording and its ground truth."""

    recording: Recording
    contact_point_m: float
    contact_time_s: float
    final_force_n: float


def synthetic_recording(
    cfg: SensorConfig,
    t: np.ndarray,
    theta_m: np.ndarray,
    theta_l: np.ndarray | float = 0.0,
    contact_point_m: float | None = None,
    vibration_fraction: float = 0.5,
    vibration_damping_ratio: float = 0.02,
    noise_nm: float = 0.0,
    seed: int = 0,
    source: str = "synthetic",
) -> Recording:
    """Gauge moments for any motor trajectory; an object at x_c is touched while θm < 0.

    The object's surface sits where the rigid beam is at θm = 0, so the motor angle past it
    is Δθ = −θm and F_c = 3 EI Δθ / x_c² (rigid servo). Every new touch restarts the
    contact-mode ring. Ground truth is in the extras ``true_force_n``, ``true_contact``.
    ``contact_point_m=None`` gives free motion throughout.
    """
    L = cfg.length_m
    t = np.asarray(t, dtype=float)
    theta_m = np.asarray(theta_m, dtype=float)
    n = t.size
    theta_l = np.broadcast_to(np.asarray(theta_l, dtype=float), (n,)).copy()
    theta_u = theta_m + theta_l
    dt = cfg.estimator.sample_period_s
    gamma1 = predict_base_moment(FreeMotionModel.from_config(cfg), theta_u, dt)
    rho_g = cfg.linear_density_kg_m * cfg.environment.gravity_m_s2
    x2 = cfg.gauges.x2_m
    # the free beam's moment at x2 from the same model (gravity, inertia, first mode)
    gamma2 = predict_base_moment(FreeMotionModel.from_config(cfg, position_m=x2), theta_u, dt)
    force = np.zeros(n)
    touching = np.zeros(n, dtype=bool)
    if contact_point_m is not None:
        if not (0.0 < contact_point_m <= L):
            raise ModelError(f"contact_point_m = {contact_point_m} must lie in (0, {L}]")
        touching = theta_m < 0.0
        force = np.where(
            touching, force_for_base_rotation(cfg, contact_point_m, 1.0) * -theta_m, 0.0
        )
        kei = rho_g * np.cos(theta_u)
        static1 = force * contact_point_m - 0.5 * kei * L**2  # (eq. 8)
        static2 = force * max(contact_point_m - x2, 0.0) - 0.5 * kei * (L - x2) ** 2
        w1 = float(contact_frequencies(cfg, contact_point_m, 1)[0])
        onset = np.flatnonzero(touching & ~np.concatenate([[False], touching[:-1]]))
        since = np.zeros(n)
        for i in onset:
            since[i:] = t[i:] - t[i]
        amp = vibration_fraction * float(force.max(initial=0.0)) * contact_point_m
        ring = np.where(
            touching, amp * np.exp(-vibration_damping_ratio * w1 * since) * np.sin(w1 * since), 0.0
        )
        gamma1 = np.where(touching, static1 + ring, gamma1)
        gamma2 = np.where(touching, static2 + ring * max(1.0 - x2 / contact_point_m, 0.0), gamma2)
    if noise_nm > 0:
        rng = np.random.default_rng(seed)
        gamma1 = gamma1 + rng.normal(0.0, noise_nm, n)
        gamma2 = gamma2 + rng.normal(0.0, noise_nm, n)
    return Recording.from_arrays(
        t,
        gamma1,
        gamma2,
        theta_m,
        theta_l,
        extras={"true_force_n": force, "true_contact": touching.astype(float)},
        source=source,
    )


def synthetic_grasp(
    cfg: SensorConfig,
    contact_point_m: float = 0.24,
    push_rad: float = math.radians(3.0),
    theta_l_rad: float = 0.0,
    open_angle_rad: float = math.radians(20.0),
    close_time_s: float = 0.6,
    start_s: float = 0.3,
    hold_s: float = 1.5,
    vibration_fraction: float = 0.5,
    vibration_damping_ratio: float = 0.02,
    noise_nm: float = 0.0,
    seed: int = 0,
) -> SyntheticGrasp:
    """Synthetic grasp: rest, close along a minimum-jerk path, touch at θm = 0, push, hold.

    Parameters
    ----------
    cfg : SensorConfig
    contact_point_m : float
        x_c [m], in (0, L].
    push_rad : float
        Motor angle travelled past first contact [rad] (≥ 0).
    theta_l_rad : float
        Constant lower-mandible attitude θl [rad].
    open_angle_rad : float
        Opening angle at the start; the object is touched at θm = 0.
    close_time_s, start_s, hold_s : float
        Duration of the closing move, rest before it and hold after it [s].
    vibration_fraction : float
        Amplitude of the contact-mode vibration relative to the final contact moment.
    vibration_damping_ratio : float
        Its damping ratio.
    noise_nm : float
        Standard deviation of white noise on each gauge [N·m].
    seed : int
        Seed of the noise generator.
    """
    if push_rad < 0 or open_angle_rad <= 0:
        raise ModelError("push_rad must be >= 0 and open_angle_rad > 0")
    dt = cfg.estimator.sample_period_s
    n = round((start_s + close_time_s + hold_s) / dt) + 1
    t = np.arange(n) * dt
    travel = open_angle_rad + push_rad
    theta_m = open_angle_rad - travel * minimum_jerk((t - start_s) / close_time_s)
    rec = synthetic_recording(
        cfg,
        t,
        theta_m,
        theta_l_rad,
        contact_point_m,
        vibration_fraction,
        vibration_damping_ratio,
        noise_nm,
        seed,
        source=f"synthetic grasp x_c={contact_point_m} m seed={seed}",
    )
    touching = theta_m < 0.0
    i = int(np.argmax(touching)) if touching.any() else n
    if 0 < i < n:  # crossing of θm = 0, interpolated between samples
        a, b = theta_m[i - 1], theta_m[i]
        contact_time = float(t[i - 1] + dt * a / (a - b))
    else:
        contact_time = math.inf
    return SyntheticGrasp(rec, contact_point_m, contact_time, float(rec.extras["true_force_n"][-1]))


def synthetic_free_motion(
    cfg: SensorConfig,
    amplitude_rad: float = math.radians(20.0),
    move_time_s: float = 0.5,
    cycles: int = 3,
    theta_l_rad: float = 0.0,
    noise_nm: float = 0.0,
    seed: int = 0,
) -> Recording:
    """Free motion (no object): opening and closing moves, Γ1 from the free-motion model."""
    dt = cfg.estimator.sample_period_s
    seg = round(move_time_s / dt)
    rest = round(0.2 / dt)
    up = amplitude_rad * minimum_jerk(np.arange(seg) / seg)
    one = np.concatenate([np.zeros(rest), up, np.full(rest, amplitude_rad), up[::-1]])
    theta_m = np.concatenate([np.tile(one, cycles), np.zeros(rest)])
    n = theta_m.size
    t = np.arange(n) * dt
    return synthetic_recording(
        cfg,
        t,
        theta_m,
        theta_l_rad,
        None,
        noise_nm=noise_nm,
        seed=seed,
        source=f"synthetic free motion seed={seed}",
    )
