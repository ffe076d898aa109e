"""The body's pitch acceleration from the IMU: a harmonic observer at a tracked frequency.

A flapping robot's body pitches periodically. In a held grasp the beam turns with the hub,
and its d'Alembert load, −A(x) θ̈ − B(x) p θ̈l (docs/theory.md §5.1), reaches both gauges
off the contact's line; the tracker needs θ̈l to remove it
(:mod:`beaksense.estimation.tracking`). Differentiating the IMU's angle twice amplifies its
noise by (2/T)² at the Nyquist frequency; a low-pass derivative filter narrow enough to
keep it down lags the flapping. This observer uses instead what the motion is, periodic:

    θl(t) = c + Σ_h (a_h cos hφ + b_h sin hφ),        φ̇ = ω,

with slowly varying c, a_h, b_h (the attitude, each harmonic's phasor). Per sample, with
the innovation e = θl − θ̂l and the regressor (1, cos φ, sin φ, …), the steady-state
filter of random-walk phasors is the least-mean-squares update

    c ← c + μ e,        a_h ← a_h + 2μ e cos hφ,        b_h ← b_h + 2μ e sin hφ,

μ = T/τ (``memory_s`` τ: each state's time constant; as a filter of θl, a resonator of
bandwidth ≈ 2/τ rad/s at every harmonic, with no phase lag at its own frequency). The
frequency ω comes from the periods of θl itself: the time between upward zero crossings
(interpolated between samples; each crossing armed by a swing below three times the noise
level) of θl through a fixed band-pass (a DC block at ``min_frequency_hz``, a low-pass at
``max_frequency_hz``: fixed, so its phase at a given frequency is the same at every
crossing and the period sees none of it). The first period is taken as it is, each later
one averaged in with the weight :data:`PERIOD_WEIGHT`, and a period outside the band is
dropped. (A frequency-locked loop on the fundamental's phasor was tried first: with a
phasor memory shorter than the flapping period the phasor ripples at twice the frequency,
with a longer one the loop locks only after seconds.) The body's acceleration is then
the model's own second derivative,

    θ̈l = −Σ_h (h ω)² (a_h cos hφ + b_h sin hφ),

with no lag at the flapping frequency once the loop is locked, and the IMU's white noise σ
reaching it only through the phasors: var(a_h) = var(b_h) ≈ μ σ², so
σ_θ̈ ≈ σ √μ √(Σ_h (h ω)⁴) (:attr:`BodyMotionObserver.acceleration_std_rad_s2`). The slow
attitude c has no acceleration in the model (a manoeuvre over seconds loads the beam by
orders of magnitude less than the flapping).

:class:`BodyMotionObserver` steps with plain floats (the streaming core).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from beaksense.config import SensorConfig
from beaksense.errors import ConfigError

_TWO_PI = 2.0 * math.pi
#: Weight of each new period in the flapping frequency after the first (which is taken as
#: it is): a running mean over about two periods.
PERIOD_WEIGHT = 0.5


@dataclass(frozen=True)
class BodyMotionSettings:
    """Constants of the body-motion observer (plain floats, SI units).

    Attributes
    ----------
    sample_period_s : float
        T [s].
    memory_s : float
        τ [s]: time constant of the attitude and of each harmonic's phasor.
    min_frequency_hz, max_frequency_hz : float
        The band the flapping frequency is searched in [Hz]; it starts at their geometric
        mean.
    harmonics : int
        Harmonics of the flapping frequency in the model (1: a sinusoid).
    imu_noise_std_rad : float
        1σ white noise of θl per sample [rad], for the acceleration's 1σ.
    """

    sample_period_s: float
    memory_s: float = 0.1
    min_frequency_hz: float = 1.0
    max_frequency_hz: float = 20.0
    harmonics: int = 1
    imu_noise_std_rad: float = math.radians(0.05)

    def __post_init__(self) -> None:
        if not 0.0 < self.sample_period_s < self.memory_s:
            raise ConfigError("body motion: memory_s must exceed the sample period")
        if not 0.0 < self.min_frequency_hz <= self.max_frequency_hz:
            raise ConfigError("body motion: 0 < min_frequency_hz ≤ max_frequency_hz needed")
        if self.harmonics * self.max_frequency_hz >= 0.5 / self.sample_period_s:
            raise ConfigError(
                "body motion: the highest harmonic of max_frequency_hz must stay below "
                "the Nyquist frequency"
            )
        if self.harmonics < 1:
            raise ConfigError("body motion: harmonics must be at least 1")

    @classmethod
    def from_config(cls, cfg: SensorConfig) -> BodyMotionSettings:
        """The settings of ``cfg``'s ``[estimator]`` keys."""
        est = cfg.estimator
        return cls(
            sample_period_s=est.sample_period_s,
            memory_s=est.body_motion_memory_s,
            min_frequency_hz=est.body_min_frequency_hz,
            max_frequency_hz=est.body_max_frequency_hz,
            imu_noise_std_rad=est.imu_noise_std_rad,
        )


class BodyMotionObserver:
    """The body's pitch θl as attitude plus harmonics of a tracked frequency (module
    docstring); after each :meth:`step`, ``acceleration_rad_s2`` is θ̈l [rad/s²] and
    ``frequency_hz`` the tracked flapping frequency.

    Parameters
    ----------
    settings : BodyMotionSettings
    """

    __slots__ = (
        "_armed",
        "_band",
        "_crossed",
        "_dc",
        "_dc_gain",
        "_hysteresis",
        "_k",
        "_last_y",
        "_lock",
        "_lp_gain",
        "_mu",
        "_omega_max",
        "_omega_min",
        "_periods",
        "_t",
        "a",
        "acceleration_rad_s2",
        "b",
        "mean_rad",
        "omega_rad_s",
        "phase_rad",
        "settings",
        "started",
    )

    def __init__(self, settings: BodyMotionSettings) -> None:
        s = self.settings = settings
        self._t = s.sample_period_s
        self._mu = s.sample_period_s / s.memory_s
        self._lock = PERIOD_WEIGHT
        self._omega_min = _TWO_PI * s.min_frequency_hz
        self._omega_max = _TWO_PI * s.max_frequency_hz
        self._dc_gain = 1.0 - math.exp(-_TWO_PI * s.min_frequency_hz * self._t)
        self._lp_gain = g = 1.0 - math.exp(-_TWO_PI * s.max_frequency_hz * self._t)
        # the band's noise level is σ √(g / (2 − g)): crossings count past 3 of it (1 µrad
        # at least, without an IMU noise)
        sigma = s.imu_noise_std_rad if s.imu_noise_std_rad > 0.0 else 1e-6
        self._hysteresis = 3.0 * sigma * math.sqrt(g / (2.0 - g))
        self.reset(0.0)

    def reset(self, theta_l_rad: float) -> None:
        """Start at rest at the attitude ``theta_l_rad`` [rad], at the band's middle
        frequency."""
        s = self.settings
        h = s.harmonics
        self.mean_rad = theta_l_rad
        self.a = [0.0] * h
        self.b = [0.0] * h
        self._armed = False
        self._crossed = math.nan
        self._last_y = 0.0
        self._k = 0
        self._periods = 0
        self._dc = theta_l_rad
        self._band = 0.0
        self.phase_rad = 0.0
        self.omega_rad_s = _TWO_PI * math.sqrt(s.min_frequency_hz * s.max_frequency_hz)
        self.acceleration_rad_s2 = 0.0
        self.started = False

    @property
    def frequency_hz(self) -> float:
        """The tracked flapping frequency [Hz]."""
        return self.omega_rad_s / _TWO_PI

    @property
    def acceleration_std_rad_s2(self) -> float:
        """1σ of θ̈l from the IMU's noise [rad/s²]: σ √μ √(Σ_h (h ω)⁴) (module docstring)."""
        w2 = self.omega_rad_s * self.omega_rad_s
        total = sum((h * h * w2) ** 2 for h in range(1, self.settings.harmonics + 1))
        return self.settings.imu_noise_std_rad * math.sqrt(self._mu * total)

    def step(self, theta_l_rad: float, ok: bool = True) -> float:
        """One sample of θl [rad] (``ok`` False: an invalid reading, the model runs on
        without it); returns θ̈l [rad/s²] at this sample."""
        if not self.started:
            if not ok:
                return 0.0
            self.reset(theta_l_rad)
            self.started = True
        phi = self.phase_rad
        a, b = self.a, self.b
        n = len(a)
        # this sample's regressors cos hφ, sin hφ (by the angle-sum recurrence)
        c1, s1 = math.cos(phi), math.sin(phi)
        cs = [0.0] * n
        ss = [0.0] * n
        ch, sh = c1, s1
        for h in range(n):
            cs[h], ss[h] = ch, sh
            ch, sh = ch * c1 - sh * s1, sh * c1 + ch * s1
        if ok:
            fit = self.mean_rad
            for h in range(n):
                fit += a[h] * cs[h] + b[h] * ss[h]
            e = theta_l_rad - fit
            mu = self._mu
            self.mean_rad += mu * e
            g = 2.0 * mu * e
            for h in range(n):
                a[h] += g * cs[h]
                b[h] += g * ss[h]
            # the flapping frequency from the period between upward zero crossings of θl
            # through a fixed band-pass (a DC block at half the band's bottom and a low-pass
            # at its top: a constant phase at each frequency, which a period does not see),
            # each crossing armed by a swing below −hysteresis
            self._dc += self._dc_gain * (theta_l_rad - self._dc)
            self._band += self._lp_gain * (theta_l_rad - self._dc - self._band)
            y = self._band
            last = self._last_y
            k = self._k
            if y < -self._hysteresis:
                self._armed = True
            elif self._armed and last < 0.0 <= y:
                self._armed = False
                at = k - 1 + last / (last - y)
                if self._crossed == self._crossed:
                    w = _TWO_PI / ((at - self._crossed) * self._t)
                    if self._omega_min <= w <= self._omega_max:
                        # the first period as it is, later ones averaged
                        g = self._lock if self._periods else 1.0
                        self.omega_rad_s += g * (w - self.omega_rad_s)
                        self._periods += 1
                self._crossed = at
            self._last_y = y
        self._k += 1
        w = self.omega_rad_s
        acc = 0.0
        for h in range(n):
            wh = (h + 1) * w
            acc -= wh * wh * (a[h] * cs[h] + b[h] * ss[h])
        self.acceleration_rad_s2 = acc
        self.phase_rad = math.fmod(phi + w * self._t, _TWO_PI)
        return acc


__all__ = ["BodyMotionObserver", "BodyMotionSettings"]
