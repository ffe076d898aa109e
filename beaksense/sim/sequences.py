"""Random free-motion sequences: beak moves, rests and attitude changes, no object.

For false-alarm studies of the impact detector. A sequence is drawn from a seed: the beak
(θm) and the robot's attitude (θl) each follow their own random chain of rests and moves
between random angles, at random peak rates, with the peak acceleration capped. Each move
is either a cruise (smoothstep speed-up, constant rate, slow-down) or one minimum-jerk
move (:class:`~beaksense.sim.servo.Trajectory`).

Attitude changes: the simulator holds θl constant, so a sequence is simulated with the
beam's absolute command θl0 + θm(t) + (θl(t) − θl0) and the constant attitude θl0; the
encoder then reads θm = command − (θl(t) − θl0) and the IMU θl(t). For a body rotating
about the beak's joint axis this is exact: the beam, the hub and the servo's spring and
damper only see absolute angles and the motor angle relative to the body.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from beaksense.config import SensorConfig
from beaksense.recording import Recording
from beaksense.sim.sensors import SensorModel
from beaksense.sim.servo import QuinticSegment, Trajectory
from beaksense.sim.simulator import BeakModel, SimulationParams

_MIN_MOVE_RAD = math.radians(0.5)


@dataclass(frozen=True)
class SequenceParams:
    """How random free-motion sequences are drawn.

    Attributes
    ----------
    duration_s : float
        Length of a sequence [s].
    beak_range_rad : (float, float)
        Range of the beak's opening angle θm [rad] (default 0–35°).
    max_rate_rad_s : float
        Largest peak rate of a beak move [rad/s] (drawn uniformly from 0.2 up to it).
    max_acceleration_rad_s2 : float
        Cap on the peak acceleration of every move [rad/s²] (the default grasp at
        2 rad/s has 17 rad/s²).
    rest_s : (float, float)
        Range of the rests between beak moves [s].
    attitude_range_rad : float
        θl is drawn in ±this [rad] (default 30°); 0 keeps the attitude at 0.
    attitude_max_rate_rad_s : float
        Largest peak rate of an attitude change [rad/s].
    attitude_rest_s : (float, float)
        Range of the rests between attitude changes [s].
    """

    duration_s: float = 30.0
    beak_range_rad: tuple[float, float] = (0.0, math.radians(35.0))
    max_rate_rad_s: float = 2.0
    max_acceleration_rad_s2: float = 20.0
    rest_s: tuple[float, float] = (0.1, 1.5)
    attitude_range_rad: float = math.radians(30.0)
    attitude_max_rate_rad_s: float = 1.0
    attitude_rest_s: tuple[float, float] = (0.3, 3.0)


def random_moves(
    rng: np.random.Generator,
    end_time_s: float,
    low_rad: float,
    high_rad: float,
    max_rate_rad_s: float,
    max_acceleration_rad_s2: float,
    rest_s: tuple[float, float],
) -> Trajectory:
    """Rests and moves between random angles in [low, high] that end by ``end_time_s``.

    Peak accelerations: a cruise from rest with speed-up angle ψ reaches 0.75 ω²/ψ, a
    minimum-jerk move over Δ 1.64 ω²/Δ; ψ or ω are chosen to stay below the cap.
    """
    angle = float(rng.uniform(low_rad, high_rad))
    initial = angle
    t = float(rng.uniform(*rest_s))
    segments: list[QuinticSegment] = []
    if high_rad - low_rad < 2 * _MIN_MOVE_RAD:
        return Trajectory(initial)
    while t < end_time_s:
        target = float(rng.uniform(low_rad, high_rad))
        delta = abs(target - angle)
        if delta < _MIN_MOVE_RAD:
            continue
        rate = float(rng.uniform(0.2, max_rate_rad_s))
        acc = max_acceleration_rad_s2
        if rng.random() < 0.5:
            ramp = max(0.75 * rate**2 / acc, float(rng.uniform(math.radians(3), math.radians(15))))
            if 2 * ramp > delta:
                ramp = delta / 2
                rate = min(rate, math.sqrt(acc * ramp / 0.75))
            move = Trajectory.cruise(angle, target, t, rate, ramp)
        else:
            rate = min(rate, math.sqrt(acc * delta / 1.64))
            move = Trajectory.move(angle, target, t, rate)
        if move.end_time_s > end_time_s:
            break
        segments.extend(move.segments)
        angle = target
        t = move.end_time_s + float(rng.uniform(*rest_s))
    return Trajectory(initial, segments)


class _BodyCommand:
    """θm(t) + θl(t) − θl(0): the beam's absolute command with the attitude held at θl(0)."""

    def __init__(self, beak: Trajectory, attitude: Trajectory) -> None:
        self.beak, self.attitude = beak, attitude
        self.initial_rad = beak.initial_rad
        self.final_rad = beak.final_rad + attitude.final_rad - attitude.initial_rad

    def evaluate(self, t_s: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
        b, a = self.beak.evaluate(t_s), self.attitude.evaluate(t_s)
        return b[0] + a[0] - self.attitude.initial_rad, b[1] + a[1], b[2] + a[2]


@dataclass
class FreeSequence:
    """A simulated sequence, noise-free; :meth:`recording` applies a sensor model.

    Attributes
    ----------
    t_s, gamma1_nm, gamma2_nm, theta_m_rad, theta_l_rad : ndarray
        Sample times, FE moments, motor-side angle and attitude, exact.
    seed : int
    """

    t_s: NDArray[np.float64]
    gamma1_nm: NDArray[np.float64]
    gamma2_nm: NDArray[np.float64]
    theta_m_rad: NDArray[np.float64]
    theta_l_rad: NDArray[np.float64]
    seed: int

    def recording(self, cfg: SensorConfig, sensors: SensorModel | None = None) -> Recording:
        """The log as ``sensors`` read it (exact signals by default)."""
        signals = (self.gamma1_nm, self.gamma2_nm, self.theta_m_rad, self.theta_l_rad)
        if sensors is not None:
            signals = sensors.read(cfg, *signals)
        return Recording.from_arrays(self.t_s, *signals, source=f"<free sequence {self.seed}>")


def simulate_free_sequence(
    cfg: SensorConfig,
    seed: int,
    params: SequenceParams | None = None,
    *,
    model: BeakModel | None = None,
) -> FreeSequence:
    """Draw and simulate one random free-motion sequence (starts at rest, static).

    Parameters
    ----------
    cfg : SensorConfig
    seed : int
        Seed of the draw.
    params : SequenceParams, optional
    model : BeakModel, optional
        A prebuilt FE model (default: :class:`SimulationParams` ()).
    """
    p = params or SequenceParams()
    model = model or BeakModel(cfg, SimulationParams())
    rng = np.random.default_rng(seed)
    end = p.duration_s - 0.3
    beak = random_moves(
        rng, end, *p.beak_range_rad, p.max_rate_rad_s, p.max_acceleration_rad_s2, p.rest_s
    )
    att = p.attitude_range_rad
    attitude = random_moves(
        rng,
        end,
        -att,
        att,
        p.attitude_max_rate_rad_s,
        p.max_acceleration_rad_s2,
        p.attitude_rest_s,
    )
    raw = model.run(_BodyCommand(beak, attitude), attitude.initial_rad, p.duration_s, None)  # type: ignore[arg-type]
    theta_l = attitude.evaluate(raw.t_s)[0]
    theta_m = raw.theta_motor_rad - (theta_l - attitude.initial_rad)
    return FreeSequence(raw.t_s, raw.gamma1_nm, raw.gamma2_nm, theta_m, theta_l, seed)


__all__ = [
    "FreeSequence",
    "SequenceParams",
    "random_moves",
    "simulate_free_sequence",
]
