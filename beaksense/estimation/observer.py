"""The free-motion observer: both gauges' free-motion model, corrected by a Kalman gain.

The open-loop free-motion model (:mod:`beaksense.model.free_motion`) predicts the gauge
moments from the measured angles. Its residue r = Γ − Γ^p is not the gauges' white noise:
the angles themselves are noisy (the encoder's quantisation, the IMU's noise), and the
model rings with every count the encoder adds — a noise coloured at the beam's modes and
shared by both gauges in the first mode's moment ratio. A detector that treats it as white
either false-alarms or has to be blunt.

The observer treats it as what it is. With u the angle's white input noise (σ_u² = q²/12
for an encoder step q, plus the IMU's σ²) and g the gauges' white noise (σ_g), the residue
of the discrete model (Φ, Γ, C, D) (first-order hold, the model's inputs θt and g cos θu)
is r = −(C x_u + D u) + g with x_u⁺ = Φ x_u + Γ u: a linear system driven by known white
noises. Its steady-state Kalman predictor (the discrete algebraic Riccati equation, with
the cross-covariance of u in both equations) gives innovations

    ν = (Γ − b) − ŷ,        x⁺ = Φ x + Γ_u u + K ν,

white under free motion with covariance S = H P Hᵀ + R. Written on the model's own state
(the prediction plus the noise's response), the observer is the free-motion model itself
with the correction K ν: one state for both gauges, the same order as one open-loop model.

A contact adds a step F (x_c, x_c − x2) to the gauges; through the observer a constant
input y₀ becomes the steady innovation M y₀, M = I − C (I − Φ + K C)⁻¹ K (the filter's DC
gain): the impact detector (:mod:`beaksense.estimation.detection`) looks for that signature,
and the online offsets (auto-zero) are learned as M⁻¹ ν. At low frequency the angle noise
hardly moves the model (a static rotation produces no moment), so the innovations keep the
gauges' own signal-to-noise ratio for a lasting contact: the steady per-sample SNR of
M y₀ in S equals that of y₀ in σ_g² alone (``tests/test_observer.py``).

:class:`FreeMotionObserver` steps with plain floats (the streaming core); its constants
come from NumPy and SciPy once per configuration, the SciPy parts (the discretisation, the
Riccati equation) once per set of inputs, then read from the disk cache
(:mod:`beaksense.cache`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from beaksense.cache import cached, float_array
from beaksense.config import SensorConfig
from beaksense.errors import ModelError
from beaksense.model.free_motion import discretise_foh, free_motion_model
from beaksense.model.free_motion_servo import ServoModel, free_motion_system

#: Format version of the cached Riccati solution (bump it when its computation changes).
_CACHE_VERSION = 1

#: Gauge noise [N·m] the observer is designed for when ``gauge_noise_std_nm`` is 0.
NOMINAL_GAUGE_NOISE_NM = 2e-4


@dataclass(frozen=True)
class ObserverDesign:
    """The observer's constants (plain tuples, for the per-sample step).

    Attributes
    ----------
    n_states : int
    phi, gamma, c, d, k : tuple of tuple of float
        Φ (n×n), Γ (n×3, inputs θt, g cos θu and θl), C (2×n), D (2×3), K (n×2).
    innovation_covariance : tuple of tuple of float
        S (2×2) [N·m²].
    dc_gain : tuple of tuple of float
        M (2×2): the steady innovation of a constant moment added to the gauges.
    dc_gain_inverse : tuple of tuple of float
        M⁻¹.
    sag_rad_per_m_s2 : float
        The compliant servo's static sag per unit transverse gravity, B(0)/k [rad/(m/s²)]:
        the hub angle for the gravity input is θt − sag · g cos θt.
    input_noise_rad, gauge_noise_nm : float
        σ_u and σ_g of the design.
    """

    n_states: int
    phi: tuple[tuple[float, ...], ...]
    gamma: tuple[tuple[float, ...], ...]
    c: tuple[tuple[float, ...], ...]
    d: tuple[tuple[float, ...], ...]
    k: tuple[tuple[float, ...], ...]
    innovation_covariance: tuple[tuple[float, ...], ...]
    dc_gain: tuple[tuple[float, ...], ...]
    dc_gain_inverse: tuple[tuple[float, ...], ...]
    static_gain: tuple[tuple[float, ...], ...]
    sag_rad_per_m_s2: float
    input_noise_rad: float
    gauge_noise_nm: float


def _rows(a: NDArray[np.floating[Any]]) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(float(v) for v in row) for row in np.atleast_2d(a))


def input_noise_rad(cfg: SensorConfig) -> float:
    """σ_u [rad]: the encoder's quantisation q/√12 and the IMU's σ, as one white noise on
    the commanded absolute angle θt = θm + θl."""
    q = cfg.calibration.rad_per_count
    return math.sqrt(q * q / 12.0 + cfg.estimator.imu_noise_std_rad**2)


@functools.lru_cache(maxsize=16)
def observer_design(cfg: SensorConfig) -> ObserverDesign:
    """The steady-state observer of ``cfg`` (module docstring), cached per configuration.

    Raises
    ------
    ModelError
        The Riccati equation has no stabilising solution (a degenerate model).
    """
    T = cfg.estimator.sample_period_s
    A, B, C, D = free_motion_system(cfg)
    Phi, Gam, Cd, Dd = discretise_foh(A, B, C, D, T)
    n = Phi.shape[0]
    su = input_noise_rad(cfg)
    sg = cfg.estimator.gauge_noise_std_nm or NOMINAL_GAUGE_NOISE_NM
    # two white input noises: the encoder's quantisation on θt, the IMU's on θt and θl
    q = cfg.calibration.rad_per_count / math.sqrt(12.0)
    si = cfg.estimator.imu_noise_std_rad
    G = np.column_stack((Gam[:, 0] * q, (Gam[:, 0] + Gam[:, 2]) * si))
    Du = np.column_stack((Dd[:, 0] * q, (Dd[:, 0] + Dd[:, 2]) * si))
    H = -Cd  # the residue is −(C x_u + D u) + g
    Q = G @ G.T
    R = Du @ Du.T + sg * sg * np.eye(2)
    Sx = -(G @ Du.T)
    P = _riccati(Phi.T, H.T, Q + 1e-30 * np.eye(n), R, Sx)
    S = H @ P @ H.T + R
    K_res = (Phi @ P @ H.T + Sx) @ np.linalg.inv(S)
    # on the model's own state (prediction + noise response) the correction is −K_res ν
    # of the residue's state, i.e. K = −K_res on ν = y − ŷ with ŷ = C x + D u
    K = -K_res
    closed = Phi - K @ Cd
    M = np.eye(2) - Cd @ np.linalg.solve(np.eye(n) - closed, K)
    # the static state for constant inputs u: x = (I − Φ)⁻¹ Γ u (first-order hold)
    static = np.linalg.solve(np.eye(n) - Phi, Gam)
    servo = ServoModel.from_config(cfg)
    sag = 0.0 if servo.rigid else free_motion_model(cfg).gravity_arm_kg / servo.stiffness_nm_rad
    return ObserverDesign(
        n_states=n,
        phi=_rows(Phi),
        gamma=_rows(Gam),
        c=_rows(Cd),
        d=_rows(Dd),
        k=_rows(K),
        innovation_covariance=_rows(S),
        dc_gain=_rows(M),
        dc_gain_inverse=_rows(np.linalg.inv(M)),
        static_gain=_rows(static),
        sag_rad_per_m_s2=float(sag),
        input_noise_rad=su,
        gauge_noise_nm=float(sg),
    )


def _riccati(
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    q: NDArray[np.float64],
    r: NDArray[np.float64],
    s: NDArray[np.float64],
) -> NDArray[np.float64]:
    """The stabilising solution of the discrete algebraic Riccati equation
    (``scipy.linalg.solve_discrete_are(a, b, q, r, s=s)``), computed once per set of
    matrices and then read from the disk cache.

    Raises
    ------
    ModelError
        There is none (a degenerate model; nothing is cached).
    """

    def build() -> dict[str, NDArray[Any]]:
        from scipy import linalg

        try:
            return {"p": linalg.solve_discrete_are(a, b, q, r, s=s)}
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise ModelError(f"the free-motion observer has no steady state: {exc}") from None

    inputs = (a, b, q, r, s)
    return cached("riccati", _CACHE_VERSION, inputs, build, lambda z: float_array(z["p"], a.shape))


class FreeMotionObserver:
    """Both gauges' free-motion prediction, corrected by the steady-state Kalman gain.

    :meth:`reset` starts at static equilibrium on the first sample's command; :meth:`step`
    takes one sample (plain floats) and returns its innovations (ν1, ν2) [N·m]; the one-step
    predictions are ``prediction1_nm`` and ``prediction2_nm``.

    Parameters
    ----------
    cfg : SensorConfig
    """

    __slots__ = (
        "_cols",
        "_corr_rows",
        "_g",
        "_rows",
        "_v",
        "correction",
        "design",
        "open_loop_nm",
        "prediction1_nm",
        "prediction2_nm",
        "x",
    )

    def __init__(self, cfg: SensorConfig) -> None:
        self.design = d = observer_design(cfg)
        self._g = cfg.environment.gravity_m_s2
        n = d.n_states
        # per state i: (Φ_i·, Γ_i·, K_i·) as one flat row over (x, θt, g cos θu, ν1, ν2)
        self._rows = tuple(d.phi[i] + d.gamma[i] + d.k[i] for i in range(n))
        # per output: (C_j·, D_j·) over (x, θt, g cos θu)
        self._cols = tuple(d.c[j] + d.d[j] for j in range(2))
        # per state i: (Φ_i·, K_i·) over (x_corr, ν1, ν2), the correction's own state
        self._corr_rows = tuple(d.phi[i] + d.k[i] for i in range(n))
        self.x = [0.0] * n
        self.correction: list[float] | None = None
        self.open_loop_nm = (math.nan, math.nan)
        self.prediction1_nm = self.prediction2_nm = math.nan
        self._v: list[float] = []

    def gravity_input(self, theta_t_rad: float) -> float:
        """g cos θu with θu the hub's angle: the command less a compliant servo's static sag
        s g cos θu (two fixed-point steps: the error is third order in s g ≈ 0.01 rad)."""
        g = self._g
        sag = self.design.sag_rad_per_m_s2
        if sag == 0.0:
            return g * math.cos(theta_t_rad)
        hub = theta_t_rad - sag * g * math.cos(theta_t_rad)
        hub = theta_t_rad - sag * g * math.cos(hub)
        return g * math.cos(hub)

    def reset(self, theta_t_rad: float, theta_l_rad: float = 0.0) -> None:
        """Static equilibrium on the command ``theta_t_rad`` = θm + θl and the attitude
        ``theta_l_rad`` = θl [rad]."""
        u = (theta_t_rad, self.gravity_input(theta_t_rad), theta_l_rad)
        self.x = [
            sum(a * b for a, b in zip(row, u, strict=True)) for row in self.design.static_gain
        ]
        if self.correction is not None:
            self.correction = [0.0] * self.design.n_states

    def track_open_loop(self, on: bool) -> None:
        """Keep (or stop keeping) the correction's own state x_c = x − x_open-loop: each
        :meth:`step` then also sets ``open_loop_nm``, the residues y − ŷ_ol = ν + C x_c that
        the uncorrected model would have left (offsets plus noise at every sample)."""
        self.correction = [0.0] * self.design.n_states if on else None

    def static_prediction(
        self, theta_t_rad: float, theta_l_rad: float = 0.0
    ) -> tuple[float, float]:
        """(Γ1^p, Γ2^p) [N·m] of the beam at rest on these angles (the model's static
        output: the beam's weight)."""
        u = (theta_t_rad, self.gravity_input(theta_t_rad), theta_l_rad)
        x = [sum(a * b for a, b in zip(row, u, strict=True)) for row in self.design.static_gain]
        v = [*x, *u]
        c1, c2 = self._cols
        return (
            sum(a * b for a, b in zip(c1, v, strict=True)),
            sum(a * b for a, b in zip(c2, v, strict=True)),
        )

    def predict(self, theta_t_rad: float, theta_l_rad: float = 0.0) -> tuple[float, float]:
        """This sample's one-step predictions (Γ1^p, Γ2^p) [N·m] for the command θt and the
        attitude θl [rad]; :meth:`advance` then moves the observer on with the sample's
        innovations. :meth:`step` is the two together."""
        v = [*self.x, theta_t_rad, self.gravity_input(theta_t_rad), theta_l_rad]
        c1, c2 = self._cols
        y1 = sum(a * b for a, b in zip(c1, v, strict=True))
        y2 = sum(a * b for a, b in zip(c2, v, strict=True))
        self._v = v
        self.prediction1_nm, self.prediction2_nm = y1, y2
        return y1, y2

    def advance(self, nu1_nm: float, nu2_nm: float, correct: bool = True) -> None:
        """Move on from the sample :meth:`predict` was given, corrected by its innovations
        (ν1, ν2) [N·m] — or not (``correct`` False, or a non-finite ν: the model runs open
        loop through the sample, as through an invalid one)."""
        v = self._v
        nu1, nu2 = nu1_nm, nu2_nm
        if not correct or not (-math.inf < nu1 < math.inf and -math.inf < nu2 < math.inf):
            v.extend((0.0, 0.0))
            self.x = [sum(a * b for a, b in zip(row, v, strict=True)) for row in self._rows]
            return
        v.extend((nu1, nu2))
        self.x = [sum(a * b for a, b in zip(row, v, strict=True)) for row in self._rows]
        xc = self.correction
        if xc is not None:  # this step's open-loop residues, then the next x_c
            d1, d2 = self.design.c
            self.open_loop_nm = (
                nu1 + sum(a * b for a, b in zip(d1, xc, strict=True)),
                nu2 + sum(a * b for a, b in zip(d2, xc, strict=True)),
            )
            w = [*xc, nu1, nu2]
            self.correction = [
                sum(a * b for a, b in zip(row, w, strict=True)) for row in self._corr_rows
            ]

    def step(
        self,
        theta_t_rad: float,
        gamma1_nm: float,
        gamma2_nm: float,
        ok: bool = True,
        theta_l_rad: float = 0.0,
        correct: bool = True,
    ) -> tuple[float, float]:
        """One sample: the innovations (Γ1 − Γ1^p, Γ2 − Γ2^p) [N·m] of offset-free moments,
        for the command θt = θm + θl and the attitude θl [rad].

        An invalid sample (``ok`` False) advances the model without correction and returns
        the innovations it would have had (not to be used); ``correct=False`` does the same
        for a valid one (the open-loop model: its residues are the offsets plus noise at
        every sample, what the auto-zero starts from)."""
        y1, y2 = self.predict(theta_t_rad, theta_l_rad)
        nu1, nu2 = gamma1_nm - y1, gamma2_nm - y2
        self.advance(nu1, nu2, ok and correct)
        return nu1, nu2


__all__ = [
    "NOMINAL_GAUGE_NOISE_NM",
    "FreeMotionObserver",
    "ObserverDesign",
    "input_noise_rad",
    "observer_design",
]
