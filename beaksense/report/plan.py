"""The run plan of the paper's reproduction: the contact points, pushes and holds of each
experiment, the experiment-like sensor model (:data:`NOISE`, drawn per seed by
:func:`experiment_sensors`), what a full or quick run computes (:class:`RunPlan`) and the
simulator's parameters of a run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from beaksense.estimation.pipeline import PipelineResult
from beaksense.report import paper
from beaksense.sim.scenarios import (
    SimulationResult,
)
from beaksense.sim.sensors import GaugeModel, SensorModel
from beaksense.sim.servo import ServoParams
from beaksense.sim.simulator import SimulationParams

#: Table I contact points [m]: the paper's 90…270 mm in 30 mm steps, its 290 mm column
#: and the 300 mm of its text.
TABLE1_POINTS_M: tuple[float, ...] = (0.09, 0.12, 0.15, 0.18, 0.21, 0.24, 0.27, 0.29, 0.30)
#: Table II contact points [m].
TABLE2_POINTS_M: tuple[float, ...] = tuple(x / 1e3 for x in paper.TABLE2_X_MM)
#: Push past first contact for Table I (rigid servo; statics: F ≈ 3 EI Δθ / x_c²) [°].
TABLE1_PUSH_DEG = 3.0
#: Push past first contact in the experiments (paper V) [°].
EXPERIMENT_PUSH_DEG = paper.HEADLINES["push_deg"]
#: Impact threshold of every run, the paper's γ [N·m].
THRESHOLD_NM = paper.HEADLINES["threshold_nm"]
#: Fig. 4 contact point [m].
FIG4_POINT_M = 0.24
#: Fig. 6 contact points [m] (four of Table II's, spread over the grasp zone).
FIG6_POINTS_M: tuple[float, ...] = (0.14, 0.20, 0.24, 0.28)
#: Fig. 5 contact point [m].
FIG5_POINT_M = 0.24
#: The noise seed whose Fig. 5 and Fig. 6 runs are kept for the figures.
FIGURE_SEED = 0
#: Motor step between the positions of Fig. 4 [°].
FIG4_STEP_DEG = 1.0
#: Hold time per motor position in Fig. 4 [s].
FIG4_HOLD_S = 1.5
#: Duration of each motor step in Fig. 4 [s].
FIG4_STEP_S = 0.3
#: λ = x_c / L range of the paper's frequency statement.
FREQUENCY_LAMBDA_RANGE: tuple[float, float] = (0.3, 1.0)
#: Number of λ samples of the ω1 curve of the frequency figure.
FREQUENCY_CURVE_POINTS = 120
#: Amplitude of the free motions of the threshold check [°].
FREE_MOTION_AMPLITUDE_DEG = 25.0
#: The last part of a hold over which the filtered noise is measured [s].
NOISE_WINDOW_S = 1.0
#: Offset levels of the sensitivity study [N·m] (full run only).
SENSITIVITY_OFFSETS_NM: tuple[float, ...] = (0.0, 1e-4, 3e-4, 1e-3)


@dataclass(frozen=True)
class ExperimentNoise:
    """The experiment-like sensor model (gauge values in N·m).

    The paper gives no noise figure for its gauges; these are our assumption (the report's
    sensor-model section): an INA125-class amplifier, a 12-bit ADC over the full scale,
    calibration residual offsets of about one ADC step, the prototype's encoder and a small
    IMU. ``encoder_quantisation`` is 1.0 (on) or 0.0, a number as in ``metrics.json``.
    """

    gauge_noise_std_nm: float = 5e-4
    gauge_offset_std_nm: float = 1e-4
    gauge_adc_step_nm: float = 1e-4
    gauge_full_scale_nm: float = 0.2
    imu_noise_std_deg: float = 0.05
    encoder_quantisation: float = 1.0


#: The experiment-like sensor model of every noisy run.
NOISE = ExperimentNoise()


@dataclass(frozen=True)
class RunPlan:
    """What a run computes; ``quick`` shrinks the sweeps, never the model.

    Attributes
    ----------
    quick : bool
    n_elements : int
        FE elements (120 in both runs, as the paper's Adams model).
    seeds : int
        Noise seeds of the experiment-like grasps.
    fig4_steps : int
        Motor positions (1°, 2°, …) in Fig. 4.
    free_rates_rad_s, free_attitudes_deg : tuple
        Free motions used to check the 0.01 N·m threshold against the paper's rule.
    sensitivity_seeds : int
        Seeds per offset level of the sensitivity study (0 = skipped).
    """

    quick: bool
    n_elements: int = 120
    seeds: int = 20
    fig4_steps: int = 5
    free_rates_rad_s: tuple[float, ...] = (0.5, 1.0, 2.0)
    free_attitudes_deg: tuple[float, ...] = (0.0, -30.0, 30.0)
    sensitivity_seeds: int = 5

    @classmethod
    def make(cls, quick: bool) -> RunPlan:
        """The full plan, or the quick one (fewer seeds, steps, free motions; no sweep)."""
        if not quick:
            return cls(quick=False)
        return cls(
            quick=True,
            seeds=3,
            fig4_steps=3,
            free_rates_rad_s=(1.0, 2.0),
            free_attitudes_deg=(0.0,),
            sensitivity_seeds=0,
        )

    @property
    def n_free_motions(self) -> int:
        """Free motions of the threshold check (opening and closing at each rate, attitude)."""
        return 2 * len(self.free_rates_rad_s) * len(self.free_attitudes_deg)

    def n_simulations(self) -> int:
        """Number of FE runs (for the progress bar)."""
        n = len(TABLE1_POINTS_M) + 1 + self.n_free_motions
        n += self.seeds * len(TABLE2_POINTS_M)
        n += self.sensitivity_seeds * len(TABLE2_POINTS_M) * len(SENSITIVITY_OFFSETS_NM)
        return n


class GraspRun(NamedTuple):
    """A simulated grasp and the pipeline's run on it (kept for the figures)."""

    sim: SimulationResult
    result: PipelineResult


def sim_params(
    n_elements: int, rigid: bool, sensors: SensorModel | None = None
) -> SimulationParams:
    """The simulator's parameters of a run: ``n_elements`` elements, a rigid or compliant
    servo, ``sensors`` (default: ideal sensors)."""
    return SimulationParams(
        n_elements=n_elements,
        servo=ServoParams(rigid=rigid),
        sensors=sensors if sensors is not None else SensorModel(),
    )


def experiment_sensors(seed: int, offset_std_nm: float | None = None) -> SensorModel:
    """The experiment-like :class:`~beaksense.sim.sensors.SensorModel` of one seed.

    Gauge offsets are drawn once per seed (N(0, σ_o²) per gauge, from a generator seeded
    with ``seed``), as a calibration residual that stays for the whole grasp.

    Parameters
    ----------
    seed : int
        Noise seed.
    offset_std_nm : float, optional
        σ_o of the offsets [N·m] (default: :data:`NOISE`'s).
    """
    sigma_o = NOISE.gauge_offset_std_nm if offset_std_nm is None else offset_std_nm
    rng = np.random.default_rng(10_000 + seed)
    o1, o2 = (float(v) for v in rng.normal(0.0, 1.0, 2) * sigma_o)
    common = {
        "noise_std_nm": NOISE.gauge_noise_std_nm,
        "adc_step_nm": NOISE.gauge_adc_step_nm,
        "full_scale_nm": NOISE.gauge_full_scale_nm,
    }
    return SensorModel(
        gauge1=GaugeModel(offset_nm=o1, **common),
        gauge2=GaugeModel(offset_nm=o2, **common),
        encoder_quantisation=bool(NOISE.encoder_quantisation),
        imu_noise_std_rad=math.radians(NOISE.imu_noise_std_deg),
        seed=seed,
    )


__all__ = [
    "EXPERIMENT_PUSH_DEG",
    "FIG4_HOLD_S",
    "FIG4_POINT_M",
    "FIG4_STEP_DEG",
    "FIG4_STEP_S",
    "FIG5_POINT_M",
    "FIG6_POINTS_M",
    "FIGURE_SEED",
    "FREE_MOTION_AMPLITUDE_DEG",
    "FREQUENCY_CURVE_POINTS",
    "FREQUENCY_LAMBDA_RANGE",
    "NOISE",
    "NOISE_WINDOW_S",
    "SENSITIVITY_OFFSETS_NM",
    "TABLE1_POINTS_M",
    "TABLE1_PUSH_DEG",
    "TABLE2_POINTS_M",
    "THRESHOLD_NM",
    "ExperimentNoise",
    "GraspRun",
    "RunPlan",
    "experiment_sensors",
    "sim_params",
]
