"""The sensor noise the accuracy prediction propagates: per-sample white-noise levels
(:class:`NoiseLevels`) and the simulator's sensor models by name or scaled to another
section (the same strain noise on a rod of another E Z).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from beaksense.errors import UsageError
from beaksense.sim.sensors import NOISE_PRESETS, SensorModel, sensor_model_from_options


@dataclass(frozen=True)
class NoiseLevels:
    """Per-sample white-noise levels the estimator sees.

    Attributes
    ----------
    gauge1_std_nm, gauge2_std_nm : float
        1σ of Γ1 and Γ2 per sample [N·m], quantisation included.
    attitude_std_rad : float
        1σ of θu per sample [rad] (the IMU's white noise).
    """

    gauge1_std_nm: float = 0.0
    gauge2_std_nm: float = 0.0
    attitude_std_rad: float = 0.0

    @classmethod
    def from_sensor_model(cls, model: SensorModel) -> NoiseLevels:
        """Levels of a simulator :class:`~beaksense.sim.sensors.SensorModel`:
        σ² = σ_noise² + q²/12 per gauge (q the ADC step), the IMU's σ on θu."""

        def std(noise: float, step: float) -> float:
            return math.sqrt(noise * noise + step * step / 12.0)

        g1, g2 = model.gauge1, model.gauge2
        return cls(
            std(g1.noise_std_nm, g1.adc_step_nm),
            std(g2.noise_std_nm, g2.adc_step_nm),
            model.imu_noise_std_rad,
        )

    def scaled(self, factor: float) -> NoiseLevels:
        """The gauge levels times ``factor`` (same strain noise on another section)."""
        return NoiseLevels(
            self.gauge1_std_nm * factor, self.gauge2_std_nm * factor, self.attitude_std_rad
        )


def scaled_sensor_model(model: SensorModel, factor: float) -> SensorModel:
    """The same gauges and amplifier on another section: every gauge figure in N·m (noise,
    ADC step, offset, full scale) times ``factor`` = (E Z)/(E Z)_ref, as a fixed strain
    noise and range give (see :meth:`NoiseLevels.scaled`); the IMU and encoder unchanged."""

    def gauge(g):
        return replace(
            g,
            offset_nm=g.offset_nm * factor,
            noise_std_nm=g.noise_std_nm * factor,
            adc_step_nm=g.adc_step_nm * factor,
            full_scale_nm=g.full_scale_nm * factor,
        )

    return replace(model, gauge1=gauge(model.gauge1), gauge2=gauge(model.gauge2))


def sensor_model_from_name(spec: str) -> SensorModel:
    """A sensor model from a preset name (``typical``, ``off``) or ``key=value`` pairs
    separated by commas, as ``beaksense simulate --noise`` takes them.

    Raises
    ------
    UsageError
        An unknown preset, key or a value that is not a number or on/off.
    """
    options: dict[str, object] = {}
    for part in (p.strip() for p in spec.split(",")):
        if not part:
            continue
        if "=" not in part:
            if part not in NOISE_PRESETS:
                raise UsageError(
                    f"--noise: {part!r} is neither a preset ({', '.join(NOISE_PRESETS)}) "
                    "nor key=value"
                )
            options.update(NOISE_PRESETS[part])
            continue
        key, _, raw = part.partition("=")
        raw = raw.strip().lower()
        if raw in ("on", "true", "yes", "off", "false", "no"):
            options[key.strip()] = raw in ("on", "true", "yes")
            continue
        try:
            options[key.strip()] = float(raw)
        except ValueError:
            raise UsageError(f"--noise: {key.strip()}={raw!r} is not a number or on/off") from None
    try:
        return sensor_model_from_options(options)
    except Exception as exc:  # SimulationError from an unknown key or a bad value
        raise UsageError(f"--noise: {exc}") from exc


__all__ = ["NoiseLevels", "scaled_sensor_model", "sensor_model_from_name"]
