"""Active damping of the first contact mode through the motor command.

When the beak hits an object near the hub, the overhang beyond the contact rings at the
first contact mode — the beam clamped at the hub and pinned at x_c (Feliu-Talegón et al.,
"A lightweight beak-like sensing system for grasping tasks of flapping aerial robots";
:func:`beaksense.model.modes.contact_frequencies`, 18 Hz at 90 mm on the prototype) —
with a damping ratio of a few % (≈ 4 % with the compliant servo, 1.7 % with a rigid one),
and the ring alone keeps the force outside ±5 % of a light setpoint for ~0.3 s.

:class:`ModeDamper` estimates that ring from the force estimate and moves the motor against
it, one sample at a time (plain floats):

* the force estimate less its low-passed level (first order at ω1/4) is the ring signal;
* a resonator at ω1(x̂_c) tracks it, z_{k+1} = e^{iω1T} z_k + (ℓ_r + iℓ_q) e_k with e the
  difference between the ring signal and Re z (gains ``RESONATOR_GAINS``: an observer of
  ~10 samples' memory, so that the estimate's own noise stays small in z);
* the damping command is θ_d = K Re(z e^{iφ}) / G(x̂_c), added to the force law's command
  (opening while the ring pushes), K = ``[control] mode_damping_gain``.

The phase φ makes up for the loop's delay (the command reaches the motor one sample later
and over one more, plus the observer's own lag) and for the plant's phase at the mode. It
was identified on the FE beak, noise-free, by sweeping φ over 24 values at each contact
point and keeping the one that damped the ring most (``benchmarks/control-targets/
damper_phase.py`` reproduces it): with a rigid servo it is a delay, φ = φ0 + ω1 τ_d
(φ0 = −2.07 rad, τ_d = 11.1 ms); the compliant servo of the prototype (k_s = 0.6 N·m/rad)
adds its own lag near the hub, kept as a table in x_c. For another servo compliance the
table does not apply and the damper stays off.

The damper acts only while x̂_c ≤ ``MAX_CONTACT_POINT_M`` (beyond it the contact modes are
faster, 30–65 Hz, and damped well enough by the beam: the damping command there added the
estimate's noise to the force and did not settle faster) and only while the ring's estimated
amplitude |z| exceeds ``GATE_SIGMAS`` standard deviations of a force estimate.

The phase holds for the loop's nominal delay only: commands that reach the motor
4 samples late (20 ms, a quarter to half a period at 18–25 Hz) turn the damper into a
drive, and the ring grew until the force passed the grasp's bound (0.34 N against 0.30 N,
where without the damper it stayed at 0.22 N). So the damper watches its own effect: a
ring whose amplitude |z| has grown (by more than ``GROWTH_RATIO``) over each of
``GROWTH_PERIODS`` consecutive periods of the mode while it acted turns it off for the
rest of the contact (``disabled``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

#: Observer gains (real, quadrature part of the innovation's gain).
RESONATOR_GAINS = (0.1, 0.03)
#: The damper is off while |z| < this many σ_F of the force estimate.
GATE_SIGMAS = 1.0
#: The damper turns itself off after the ring grew by more than GROWTH_RATIO over this
#: many periods in a row, counted from GROWTH_START_PERIODS periods after the contact (the
#: resonator's and the level's own convergence: ~3 periods).
GROWTH_PERIODS = 2
GROWTH_RATIO = 1.05
GROWTH_START_PERIODS = 3
#: Largest x̂_c [m] at which the damper acts.
MAX_CONTACT_POINT_M = 0.16

#: Rigid servo: φ = RIGID_PHASE_RAD + ω1 · RIGID_DELAY_S.
RIGID_PHASE_RAD = -2.07
RIGID_DELAY_S = 0.0111
#: Compliant servo of the prototype: the identified φ [rad] at x_c [m], and its compliance.
COMPLIANT_PHASE_TABLE = (
    (0.09, 0.11, 0.13, 0.15, 0.17),
    (-1.833, -1.043, -0.783, -0.263, 0.517),
)
COMPLIANT_TABLE_COMPLIANCE_RAD_PER_NM = 1.0 / 0.6


def series_frequency_rad_s(
    pinned_rad_s: float,
    free_rad_s: float,
    modal_mass_kg: float,
    object_compliance_m_per_n: float,
) -> float:
    """ω1 [rad/s] of the first mode with the object's spring, of compliance C_o, at x_c.

    Between the beam's first free mode ω_f (C_o → ∞: the object does not hold the beam) and
    the pinned contact mode ω_p (C_o = 0), the rational interpolation

        ω1² = ω_f² + (ω_p² − ω_f²) / (1 + k* C_o),   k* = m_f (ω_p² − ω_f²),

    exact at both ends and, for a soft object, the free mode stiffened by the spring of
    1/C_o on its modal mass m_f at x_c (ω1² ≈ ω_f² + 1/(m_f C_o);
    :func:`free_modal_mass_kg`). On the FE beak it is within 10 % of the ring the impact
    leaves on objects of 20, 200 and 2000 N/m at 110 and 150 mm (both servos; 72, 93, 125 rad/s
    at 110 mm, 80, 127, 180 at 150 mm, against 72, 93, 125 and 79, 125, 178 here).
    """
    c = object_compliance_m_per_n
    wp2 = pinned_rad_s * pinned_rad_s
    if not c > 0.0:
        return pinned_rad_s
    wf2 = free_rad_s * free_rad_s
    span = wp2 - wf2
    if not span > 0.0:
        return pinned_rad_s
    return math.sqrt(wf2 + span / (1.0 + modal_mass_kg * span * c))


def free_modal_mass_kg(
    contact_point_m: float, length_m: float, linear_density_kg_m: float, beta_l: float
) -> float:
    """m_f [kg]: the first free mode's modal mass seen at x_c, ρ L / φ(x_c/L)² with the
    clamped–free mode shape φ(ξ) = cosh βξ − cos βξ − σ (sinh βξ − sin βξ), β = ``beta_l``
    (1.8751, :func:`beaksense.model.modes.free_cantilever_roots`),
    σ = (cosh β + cos β)/(sinh β + sin β), normalised to ∫₀¹ φ² dξ = 1 (φ(1) = 2: a quarter
    of the beam's mass at the tip)."""
    b = beta_l
    sigma = (math.cosh(b) + math.cos(b)) / (math.sinh(b) + math.sin(b))
    u = b * contact_point_m / length_m
    phi = math.cosh(u) - math.cos(u) - sigma * (math.sinh(u) - math.sin(u))
    return linear_density_kg_m * length_m / (phi * phi)


def interp_clamped(xs: Sequence[float], ys: Sequence[float], x: float) -> float:
    """Linear interpolation on an increasing grid, clamped at its ends (plain floats: the
    per-sample path of the damper and of the force law's engagement ramp)."""
    if x <= xs[0]:
        return float(ys[0])
    n = len(xs) - 1
    if x >= xs[n]:
        return float(ys[n])
    i = 0
    while xs[i + 1] < x:
        i += 1
    f = (x - xs[i]) / (xs[i + 1] - xs[i])
    return float(ys[i] + f * (ys[i + 1] - ys[i]))


def phase_table(
    points_m: Sequence[float], frequencies_rad_s: Sequence[float], compliance_rad_per_nm: float
) -> tuple[float, ...] | None:
    """φ [rad] at each grid point for a servo of the given compliance (None: no identified
    phase for it, the damper stays off)."""
    if compliance_rad_per_nm == 0.0:
        return tuple(RIGID_PHASE_RAD + w * RIGID_DELAY_S for w in frequencies_rad_s)
    c0 = COMPLIANT_TABLE_COMPLIANCE_RAD_PER_NM
    if abs(compliance_rad_per_nm - c0) <= 0.05 * c0:
        xs, ps = COMPLIANT_PHASE_TABLE
        return tuple(interp_clamped(xs, ps, x) for x in points_m)
    return None


class ModeDamper:
    """Per-sample damping command against the first contact mode's ring (module docstring).

    Parameters
    ----------
    points_m, frequencies_rad_s, phases_rad : sequences of float
        The grid of x_c [m] and, at each point, ω1 [rad/s] and φ [rad].
    gain : float
        K (dimensionless: the command is K Re(z e^{iφ}) / G).
    sample_period_s : float
        T [s].
    """

    def __init__(
        self,
        points_m: Sequence[float],
        frequencies_rad_s: Sequence[float],
        phases_rad: Sequence[float],
        gain: float,
        sample_period_s: float,
    ) -> None:
        self._xs = tuple(float(x) for x in points_m)
        self._ws = tuple(float(w) for w in frequencies_rad_s)
        self._ps = tuple(float(p) for p in phases_rad)
        self.gain = float(gain)
        self._T = float(sample_period_s)
        self.reset()

    def reset(self) -> None:
        """Forget the ring (at a new contact)."""
        self._level = math.nan
        self._zr = 0.0
        self._zi = 0.0
        self.disabled = False  # the ring grew under the damper: off till the next contact
        self._period_phase = 0.0  # the mode's phase since the last amplitude check [rad]
        self._period_amplitude = math.nan  # |z| at that check
        self._acted = False  # the damper acted during this period
        self._grew = 0  # consecutive periods the ring grew while it acted
        self._periods = 0  # periods since the contact

    def step(
        self, force_n: float, force_std_n: float, contact_point_m: float, plant_gain: float
    ) -> float:
        """The damping angle θ_d [rad] for this sample (0 where the damper is off)."""
        x = contact_point_m
        xs = self._xs
        w = interp_clamped(xs, self._ws, x)
        T = self._T
        lvl = self._level
        g = 1.0 - math.exp(-0.25 * w * T)
        lvl = force_n if lvl != lvl else lvl + g * (force_n - lvl)
        self._level = lvl
        c, s = math.cos(w * T), math.sin(w * T)
        zr = self._zr * c - self._zi * s
        zi = self._zr * s + self._zi * c
        e = force_n - lvl - zr
        zr += RESONATOR_GAINS[0] * e
        zi += RESONATOR_GAINS[1] * e
        self._zr, self._zi = zr, zi
        a2 = zr * zr + zi * zi
        phase = self._period_phase + w * T
        if phase >= 2.0 * math.pi:  # one period of the mode: did the ring grow under it?
            phase -= 2.0 * math.pi
            a = math.sqrt(a2)
            a0 = self._period_amplitude
            self._periods += 1
            started = self._periods > GROWTH_START_PERIODS
            if started and self._acted and a0 == a0 and a > GROWTH_RATIO * a0:
                self._grew += 1
                if self._grew >= GROWTH_PERIODS:
                    self.disabled = True
            else:
                self._grew = 0
            self._period_amplitude = a
            self._acted = False
        self._period_phase = phase
        if x > MAX_CONTACT_POINT_M or self.disabled:
            return 0.0
        gate = GATE_SIGMAS * force_std_n
        if a2 < gate * gate:
            return 0.0
        self._acted = True
        phi = interp_clamped(xs, self._ps, x)
        return self.gain * (zr * math.cos(phi) - zi * math.sin(phi)) / plant_gain


__all__ = [
    "COMPLIANT_PHASE_TABLE",
    "GATE_SIGMAS",
    "GROWTH_PERIODS",
    "GROWTH_RATIO",
    "GROWTH_START_PERIODS",
    "MAX_CONTACT_POINT_M",
    "RESONATOR_GAINS",
    "RIGID_DELAY_S",
    "RIGID_PHASE_RAD",
    "ModeDamper",
    "free_modal_mass_kg",
    "interp_clamped",
    "phase_table",
    "series_frequency_rad_s",
]
