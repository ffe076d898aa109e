"""Sensor models: strain gauges, encoder and IMU.

Every imperfection is off by default, so a default simulation logs the exact FE moments,
the exact motor-side angle and the exact lower-mandible angle. All random draws come from
one ``numpy.random.Generator`` seeded with :attr:`SensorModel.seed`.

Gauge chain (per gauge, in this order): Γ_read = sat(quant(gain · Γ + offset + n)),
n ~ N(0, σ²) white per sample, quant rounds to the ADC step, sat clips to ±full scale.
Encoder: θm = θ0 + round((θ_motor − θ0)/q) q with q = 2π/(counts · n)
(``cfg.calibration.rad_per_count``: 12 counts × n = 250 by default) and θ0 =
``cfg.calibration.theta_m_zero_rad``. IMU: θl + N(0, σ²) white per sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from beaksense.config import SensorConfig
from beaksense.errors import SimulationError


@dataclass(frozen=True)
class GaugeModel:
    """One strain-gauge channel (values in the moment domain, N·m).

    Attributes
    ----------
    gain : float
        Multiplicative gain error (1 = exact).
    offset_nm : float
        Additive offset [N·m].
    noise_std_nm : float
        Standard deviation of white noise per sample [N·m].
    adc_step_nm : float
        ADC quantisation step [N·m] (0 = off).
    full_scale_nm : float
        Saturation at ± this value [N·m] (inf = off).
    """

    gain: float = 1.0
    offset_nm: float = 0.0
    noise_std_nm: float = 0.0
    adc_step_nm: float = 0.0
    full_scale_nm: float = math.inf

    def __post_init__(self) -> None:
        if not math.isfinite(self.gain) or self.gain == 0:
            raise SimulationError(f"GaugeModel.gain = {self.gain} must be finite and non-zero")
        for name in ("noise_std_nm", "adc_step_nm"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise SimulationError(f"GaugeModel.{name} = {value} must be >= 0")
        if not self.full_scale_nm > 0:
            raise SimulationError(f"GaugeModel.full_scale_nm = {self.full_scale_nm} must be > 0")

    def read(
        self, moment_nm: NDArray[np.float64], rng: np.random.Generator | None
    ) -> NDArray[np.float64]:
        """Apply gain, offset, noise, quantisation and saturation (``rng`` draws the noise;
        it may be None when ``noise_std_nm`` is 0)."""
        y = self.gain * moment_nm + self.offset_nm
        if self.noise_std_nm > 0:
            if rng is None:
                raise SimulationError(
                    f"GaugeModel.noise_std_nm = {self.noise_std_nm}: the noise needs a generator"
                )
            y = y + rng.normal(0.0, self.noise_std_nm, size=y.shape)
        if self.adc_step_nm > 0:
            y = np.round(y / self.adc_step_nm) * self.adc_step_nm
        if math.isfinite(self.full_scale_nm):
            y = np.clip(y, -self.full_scale_nm, self.full_scale_nm)
        return y


@dataclass(frozen=True)
class SensorModel:
    """All sensor imperfections of a simulation (all off by default).

    Attributes
    ----------
    gauge1, gauge2 : GaugeModel
        The gauges at x1 and x2.
    encoder_quantisation : bool
        Quantise θm to ``cfg.calibration.rad_per_count``.
    imu_noise_std_rad : float
        White noise on θl per sample [rad].
    seed : int
        Seed of the random generator.
    """

    gauge1: GaugeModel = field(default_factory=GaugeModel)
    gauge2: GaugeModel = field(default_factory=GaugeModel)
    encoder_quantisation: bool = False
    imu_noise_std_rad: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.imu_noise_std_rad) and self.imu_noise_std_rad >= 0):
            raise SimulationError(
                f"SensorModel.imu_noise_std_rad = {self.imu_noise_std_rad} must be >= 0"
            )

    def read(
        self,
        cfg: SensorConfig,
        gamma1_nm: NDArray[np.float64],
        gamma2_nm: NDArray[np.float64],
        theta_motor_rad: NDArray[np.float64],
        theta_l_rad: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """(Γ1, Γ2, θm, θl) as logged, from the true signals."""
        noisy = max(self.gauge1.noise_std_nm, self.gauge2.noise_std_nm, self.imu_noise_std_rad)
        # the generator only when noise is drawn: numpy.random takes ~10 ms to import
        rng = np.random.default_rng(self.seed) if noisy > 0 else None
        g1 = self.gauge1.read(np.asarray(gamma1_nm, dtype=float), rng)
        g2 = self.gauge2.read(np.asarray(gamma2_nm, dtype=float), rng)
        theta_m = np.asarray(theta_motor_rad, dtype=float)
        if self.encoder_quantisation:
            q = cfg.calibration.rad_per_count
            zero = cfg.calibration.theta_m_zero_rad
            theta_m = zero + np.round((theta_m - zero) / q) * q
        theta_l = np.asarray(theta_l_rad, dtype=float)
        if self.imu_noise_std_rad > 0:  # then noisy > 0: rng is a generator
            rng = cast(np.random.Generator, rng)
            theta_l = theta_l + rng.normal(0.0, self.imu_noise_std_rad, size=theta_l.shape)
        return g1, g2, theta_m, theta_l


#: Named noise presets for the command line (``--noise typical``). Illustrative values
#: for an INA125-class amplifier, a 14-bit ADC over ±0.75 N·m (the prototype's
#: ``[gauges] range_nm``, where the estimator flags a reading as saturated), the
#: prototype's encoder and a small IMU; not measured on the paper's prototype. Simulating
#: another sensor, set ``gauge_full_scale_nm`` to its ``range_nm``.
NOISE_PRESETS: dict[str, dict[str, Any]] = {
    "off": {},
    "typical": {
        "gauge_noise_std_nm": 2e-4,
        "gauge_adc_step_nm": 1e-4,
        "gauge_full_scale_nm": 0.75,
        "encoder": True,
        "imu_noise_std_rad": math.radians(0.05),
    },
}

_FLAT_KEYS = {
    "gauge_gain": ("gauge", "gain"),
    "gauge_offset_nm": ("gauge", "offset_nm"),
    "gauge1_offset_nm": ("gauge1", "offset_nm"),
    "gauge2_offset_nm": ("gauge2", "offset_nm"),
    "gauge_noise_std_nm": ("gauge", "noise_std_nm"),
    "gauge_adc_step_nm": ("gauge", "adc_step_nm"),
    "gauge_full_scale_nm": ("gauge", "full_scale_nm"),
    "encoder": ("model", "encoder_quantisation"),
    "imu_noise_std_rad": ("model", "imu_noise_std_rad"),
    "seed": ("model", "seed"),
}


def sensor_model_from_options(options: dict[str, Any]) -> SensorModel:
    """Build a :class:`SensorModel` from flat keys (command line ``--noise key=value``).

    Keys: ``gauge_gain``, ``gauge_offset_nm`` (both gauges), ``gauge1_offset_nm``,
    ``gauge2_offset_nm``, ``gauge_noise_std_nm``, ``gauge_adc_step_nm``,
    ``gauge_full_scale_nm``, ``encoder`` (bool), ``imu_noise_std_rad``, ``seed``.

    Raises
    ------
    SimulationError
        An unknown key.
    """
    g1: dict[str, Any] = {}
    g2: dict[str, Any] = {}
    model: dict[str, Any] = {}
    for key, value in options.items():
        if key not in _FLAT_KEYS:
            raise SimulationError(
                f"unknown sensor-noise key {key!r} (known: {', '.join(sorted(_FLAT_KEYS))})"
            )
        target, name = _FLAT_KEYS[key]
        if target in ("gauge", "gauge1"):
            g1[name] = float(value)
        if target in ("gauge", "gauge2"):
            g2[name] = float(value)
        if target == "model":
            model[name] = value
    if "encoder_quantisation" in model:
        model["encoder_quantisation"] = bool(model["encoder_quantisation"])
    if "seed" in model:
        model["seed"] = int(model["seed"])
    if "imu_noise_std_rad" in model:
        model["imu_noise_std_rad"] = float(model["imu_noise_std_rad"])
    return SensorModel(gauge1=GaugeModel(**g1), gauge2=GaugeModel(**g2), **model)


__all__ = [
    "NOISE_PRESETS",
    "GaugeModel",
    "SensorModel",
    "sensor_model_from_options",
]
