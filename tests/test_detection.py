"""The impact detector: the cone statistic, the CUSUM against its theory, the fixed rule.

References are independent of the code under test: a brute-force maximum over contact
points for the closed-form cone statistic, Siegmund's approximation of a CUSUM's mean run
length on white Gaussian input, and the step-change delay h/(δ − κ) of a CUSUM.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from beaksense.config import SensorConfig
from beaksense.errors import ModelError
from beaksense.estimation.detection import DetectorSettings, ImpactDetector
from beaksense.estimation.observer import observer_design
from beaksense.estimation.pipeline import run_batch
from beaksense.sim.scenarios import GraspManoeuvre, simulate_grasp
from beaksense.sim.sensors import NOISE_PRESETS, sensor_model_from_options
from beaksense.sim.servo import ServoParams
from beaksense.sim.simulator import SimulationParams

CFG = SensorConfig()
SETTINGS = DetectorSettings.from_config(CFG)


def _whitened_noise(settings: DetectorSettings, n: int, seed: int) -> np.ndarray:
    """Gaussian innovations with the design covariance S."""
    S = np.array(settings.innovation_covariance)
    return np.random.default_rng(seed).standard_normal((n, 2)) @ np.linalg.cholesky(S).T


def test_cone_statistic_is_the_maximum_over_contact_points():
    det = ImpactDetector(SETTINGS)
    S = np.array(SETTINGS.innovation_covariance)
    W = np.linalg.inv(S * (1 + 0.25))  # a fresh detector: C = S, floor 0.25 S
    M = np.array(SETTINGS.dc_gain)
    L, x2 = SETTINGS.length_m, SETTINGS.x2_m
    xs = np.concatenate(([0.5 * x2], np.linspace(x2, L, 4001)))
    V = np.array([M @ np.array([x, max(x - x2, 0.0)]) for x in xs])
    norms = np.sqrt(np.einsum("ij,jk,ik->i", V, W, V))
    rng = np.random.default_rng(3)
    for nu in rng.standard_normal((300, 2)) * np.sqrt(np.diag(S)) * 3:
        brute = float(np.max(V @ W @ nu / norms))
        assert det.cone_statistic(*nu) == pytest.approx(brute, abs=1e-4 * (1 + abs(brute)))


def _run_length(settings: DetectorSettings, seed: int, limit: int) -> int:
    det = ImpactDetector(settings)
    noise = _whitened_noise(settings, limit, seed)
    for k, (a, b) in enumerate(noise):
        det._n = 1e12  # the covariance stays at the design (no learning noise)
        if det.step(a, b):
            return k + 1
    return limit


def test_mean_time_between_false_alarms_follows_the_cusum_theory():
    """White Gaussian innovations with the design covariance, κ = 1, h = 3: the run length
    is at least Siegmund's approximation e^{2κ(h+1.166)}/(2κ²) for a standard-normal
    statistic (the cone's maximum over directions is a little above one direction's, so it
    alarms a little earlier: the test allows a factor 3), and not absurdly shorter."""
    s = DetectorSettings.from_config(CFG, alarm_sigmas=3.0, drift_sigmas=1.0)
    kappa, h = s.drift_sigmas, s.alarm_sigmas
    siegmund = math.exp(2 * kappa * (h + 1.166)) / (2 * kappa**2)
    runs = [_run_length(s, seed, 20000) for seed in range(30)]
    mean = float(np.mean(runs))
    assert siegmund / 3 < mean < siegmund * 3, (mean, siegmund)


def test_default_detector_gives_no_alarm_on_a_quarter_hour_of_design_noise():
    """180 000 samples (15 min at 200 Hz) of white innovations with the design covariance:
    no alarm with the default κ = 1, h = 10 (theory: one per ~2.5e9 samples)."""
    det = ImpactDetector(SETTINGS)
    noise = _whitened_noise(SETTINGS, 180_000, 11)
    assert not any(det.step(a, b) for a, b in noise)


@pytest.mark.parametrize("x_c", [0.05, 0.1, 0.2, 0.29])
def test_a_step_contact_is_found_after_about_h_over_delta_minus_kappa(x_c):
    """A lasting contact shifts the innovations by M F (x_c, x_c − x2); in σ of z that is
    δ per sample, and the CUSUM needs about h/(δ − κ) samples (+1 for the crossing)."""
    s = SETTINGS
    M = np.array(s.dc_gain)
    S = np.array(s.innovation_covariance) * 1.25
    v = M @ np.array([x_c, max(x_c - s.x2_m, 0.0)])
    per_newton = math.sqrt(v @ np.linalg.solve(S, v))  # δ per N
    for delta in (3.0, 6.0):
        F = delta / per_newton
        det = ImpactDetector(s)
        k = 0
        while not det.step(*(F * v)):
            k += 1
        expected = s.alarm_sigmas / (delta - s.drift_sigmas)
        assert expected - 1 <= k <= expected + 1, (x_c, delta, k, expected)
        # the change point is the onset: every sample since it carried the contact
        assert det.change_samples == k + 1


def test_a_pull_is_not_a_contact():
    """−F (the object pulling the beam down: a negative moment at both gauges in the
    contact's ratio) is outside the cone: a thousand such samples raise no alarm, however
    large."""
    s = SETTINGS
    M = np.array(s.dc_gain)
    for scale in (1e-3, 1.0):
        nu = -(M @ np.array([0.2, 0.2 - s.x2_m])) * scale
        det = ImpactDetector(s)
        assert not any(det.step(*nu) for _ in range(1000))


def test_invalid_samples_never_trigger_and_change_nothing():
    det = ImpactDetector(SETTINGS)
    det.step(1e-4, 5e-5)
    before = (det.statistic, det.change_samples, det.threshold_nm)
    for bad in ((math.nan, 0.0), (math.inf, 1.0), (1.0, -math.inf)):
        assert not det.step(*bad)
    assert not det.step(1.0, 1.0, ok=False)
    assert (det.statistic, det.change_samples, det.threshold_nm) == before


def test_fixed_rule_is_the_papers_threshold_on_the_first_residue():
    s = DetectorSettings(method="fixed", threshold_nm=0.01)
    det = ImpactDetector(s)
    assert not det.step(0.0099) and not det.step(-0.0099)
    assert det.step(0.0101) and det.step(-0.0101)
    assert not ImpactDetector(DetectorSettings(method="fixed", threshold_nm=math.inf)).step(1e9)


def test_an_offset_still_uncertain_raises_the_drift():
    """Right after a start the offsets' 1σ enters κ: a contact-sized shift that alarms with
    known offsets does not while they could be that far off."""
    s = SETTINGS
    M = np.array(s.dc_gain)
    v = M @ np.array([0.2, 0.2 - s.x2_m]) * 2e-3  # 0.4 mN·m at the base
    known = ImpactDetector(s)
    assert any(known.step(*v) for _ in range(200))
    unsure = ImpactDetector(s)
    assert not any(unsure.step(*v, offset_std_nm=1e-3) for _ in range(200))


@pytest.mark.parametrize(
    "bad",
    [
        {"method": "adaptive"},
        {"drift_sigmas": 0.0},
        {"alarm_sigmas": math.nan},
        {"memory_s": -1.0},
        {"x2_m": 0.4},
        {"innovation_covariance": ((1.0, 2.0), (2.0, 1.0))},
    ],
)
def test_bad_settings_name_the_field(bad):
    with pytest.raises(ModelError):
        DetectorSettings(**bad)


def test_settings_come_from_the_configuration_keys():
    cfg = CFG.with_values(
        estimator__impact_drift_sigmas=1.5,
        estimator__impact_alarm_sigmas=12.0,
        estimator__detection_memory_s=3.0,
    )
    s = DetectorSettings.from_config(cfg)
    assert (s.drift_sigmas, s.alarm_sigmas, s.memory_s) == (1.5, 12.0, 3.0)
    assert s.dc_gain == observer_design(cfg).dc_gain
    assert DetectorSettings.from_config(cfg, method="fixed").method == "fixed"


@pytest.mark.parametrize("x_c", [0.09, 0.2, 0.295])
def test_fe_grasps_with_typical_noise_are_found_within_four_samples_and_never_before(x_c):
    """The project's FE beak, compliant servo (configured), 1 rad/s, 3 noise seeds."""
    servo = ServoParams()
    params = SimulationParams(servo=servo)
    cfg = CFG.with_values(estimator__servo_compliance_rad_per_nm=1 / servo.stiffness_nm_rad)
    sim = simulate_grasp(
        CFG, x_c, math.radians(10), params=params, manoeuvre=GraspManoeuvre(hold_s=0.3)
    )
    raw = sim.raw
    k0 = sim.first_contact_index
    for seed in range(3):
        model = sensor_model_from_options(dict(NOISE_PRESETS["typical"], seed=seed))
        g1, g2, tm, tl = model.read(
            CFG,
            raw.gamma1_nm,
            raw.gamma2_nm,
            raw.theta_motor_rad,
            np.full(raw.t_s.size, raw.theta_l_rad),
        )
        from beaksense.recording import Recording

        events = run_batch(cfg, Recording.from_arrays(raw.t_s, g1, g2, tm, tl)).events
        assert events and 0 <= events[0].impact_index - k0 <= 4, (seed, events)


def test_fixed_rule_twins_equal_beyond_threshold():
    """The paper's rule |r| > γ has one implementation, beyond_threshold; the batch
    search's array twin (|r| > γ with np.abs) must decide every residue alike, the edges
    included (exactly ±γ, ±0, ±inf, NaN): comparisons and |·| are exact, tolerance 0."""
    from beaksense.estimation.batch import beyond_threshold_arrays
    from beaksense.estimation.detection import beyond_threshold

    rng = np.random.default_rng(5)
    for gamma in (0.0, 1e-4, 0.01, math.inf):
        r = np.concatenate(
            [
                rng.normal(scale=0.02, size=500),
                [gamma, -gamma, np.nextafter(gamma, np.inf), -np.nextafter(gamma, np.inf)],
                [0.0, -0.0, math.inf, -math.inf, math.nan],
            ]
        )
        expected = [beyond_threshold(x, gamma) for x in r.tolist()]
        assert beyond_threshold_arrays(r.copy(), gamma).tolist() == expected
        fixed = ImpactDetector(DetectorSettings(method="fixed", threshold_nm=gamma))
        assert [fixed.jump(x, 0.0) for x in r.tolist()] == expected
        finite = np.isfinite(r)
        assert [fixed.step(x) for x in r.tolist()] == [
            bool(e and f) for e, f in zip(expected, finite, strict=True)
        ]
    assert not beyond_threshold(0.01, 0.01) and beyond_threshold(-0.0101, 0.01)


def test_detector_defaults_are_the_configuration_defaults():
    """DetectorSettings' defaults are the configuration keys' (stated once)."""
    s, est = DetectorSettings(), SensorConfig().estimator
    assert (s.method, s.threshold_nm, s.sample_period_s) == (
        est.impact_method,
        est.impact_threshold_nm,
        est.sample_period_s,
    )
    assert (s.drift_sigmas, s.alarm_sigmas, s.memory_s) == (
        est.impact_drift_sigmas,
        est.impact_alarm_sigmas,
        est.detection_memory_s,
    )
    assert (s.length_m, s.x2_m) == (CFG.length_m, CFG.gauges.x2_m)
