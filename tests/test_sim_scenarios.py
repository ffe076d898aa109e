"""Scenarios end to end: estimator accuracy, impact detection, bad input, logs, sensors.

The reference for the estimator is the simulator's ground truth (x_c and the held contact
force, itself checked against eqs. 5–8 in ``test_sim_statics``); the detector is checked
against the true first-contact instant.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from click.testing import CliRunner

from beaksense.errors import SimulationError
from beaksense.estimation.impact import calibrate_threshold
from beaksense.estimation.pipeline import run_batch, run_streaming
from beaksense.io.formats import write_recording
from beaksense.io.logs import read_log_csv
from beaksense.sim.integrator import IntegratorParams
from beaksense.sim.scenarios import (
    free_motion_set,
    simulate_free_motion,
    simulate_grasp,
)
from beaksense.sim.sensors import GaugeModel, SensorModel
from beaksense.sim.servo import ServoParams, Trajectory
from beaksense.sim.simulator import BeakModel, SimulationParams

GRID_M = [0.09 + 0.03 * k for k in range(8)]  # 90 … 300 mm
OFF_GRID_M = [0.1013, 0.1377, 0.1955, 0.2561, 0.2893]
RIGID = SimulationParams(servo=ServoParams(rigid=True))
COMPLIANT = SimulationParams()


@pytest.fixture(scope="module")
def thresholds(cfg):
    """γ from calibrate-threshold on free motions up to twice the nominal closing speed."""
    out = {}
    for name, params in (("rigid", RIGID), ("compliant", COMPLIANT)):
        recs = [r.recording for r in free_motion_set(cfg, params=params)]
        out[name] = calibrate_threshold(cfg, recs)
    return out


@pytest.fixture(scope="module")
def rigid_grasps(cfg):
    model = BeakModel(cfg, RIGID)
    return [simulate_grasp(cfg, x, math.radians(3.0), model=model) for x in GRID_M + OFF_GRID_M]


@pytest.fixture(scope="module")
def compliant_grasps(cfg):
    model = BeakModel(cfg, COMPLIANT)
    return [simulate_grasp(cfg, x, math.radians(10.0), model=model) for x in GRID_M + OFF_GRID_M]


def test_estimator_on_noise_free_grasps(cfg, rigid_grasps, thresholds):
    """Horizontal, rigid servo, push 3° (Table I): |x_c error| ≤ 2 mm, |F error| ≤ 2 %."""
    c = cfg.with_values(estimator__impact_threshold_nm=thresholds["rigid"])
    for res in rigid_grasps:
        events = run_streaming(c, res.recording).events
        assert len(events) == 1, res.contact_point_m
        ev = events[0]
        assert ev.valid, res.contact_point_m
        assert abs(ev.contact_point_m - res.contact_point_m) <= 2e-3
        assert abs(ev.force_n / res.final_force_n - 1) <= 0.02


def test_estimator_on_compliant_servo_grasps(cfg, compliant_grasps, thresholds):
    """Table II conditions (k_s = 0.6 N·m/rad, push 10°); x_c = L itself is left out, as the
    estimate of a tip contact may fall a hair beyond L, outside the grasp zone."""
    c = cfg.with_values(estimator__impact_threshold_nm=thresholds["compliant"])
    for res in compliant_grasps:
        if res.contact_point_m >= cfg.length_m - 1e-9:
            continue
        ev = run_streaming(c, res.recording).events[0]
        assert ev.valid
        assert abs(ev.contact_point_m - res.contact_point_m) <= 2e-3
        assert abs(ev.force_n / res.final_force_n - 1) <= 0.02


@pytest.mark.parametrize("servo", ["rigid", "compliant"])
def test_impact_detected_within_two_samples(cfg, rigid_grasps, compliant_grasps, thresholds, servo):
    grasps = rigid_grasps if servo == "rigid" else compliant_grasps
    c = cfg.with_values(estimator__impact_threshold_nm=thresholds[servo])
    for res in grasps:
        ev = run_batch(c, res.recording).events[0]
        delay = ev.impact_index - res.first_contact_index
        assert 0 <= delay <= 2, (res.contact_point_m, delay)


@pytest.mark.parametrize("servo", ["rigid", "compliant"])
def test_no_false_impact_in_free_motion(cfg, thresholds, servo):
    """Other free motions (amplitudes, attitudes, speeds) than the calibration set, up to
    2 rad/s, with the same 10° speed-up ramps: the residue scales with θ̈, so the threshold
    holds for motions no more violent than the calibration ones."""
    params = RIGID if servo == "rigid" else COMPLIANT
    c = cfg.with_values(estimator__impact_threshold_nm=thresholds[servo])
    model = BeakModel(cfg, params)
    for rate in (0.7, 1.4, 2.0):
        for theta_l in (math.radians(-50.0), math.radians(15.0), math.radians(60.0)):
            for a, b in ((math.radians(35.0), math.radians(5.0)), (0.0, math.radians(22.0))):
                rec = simulate_free_motion(
                    cfg, a, b, peak_rate_rad_s=rate, theta_l_rad=theta_l, model=model
                ).recording
                assert run_batch(c, rec).events == [], (rate, theta_l, a, b)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"contact_point_m": 0.0}, "must lie in"),
        ({"contact_point_m": -0.1}, "must lie in"),
        ({"contact_point_m": 0.3001}, "must lie in"),
        ({"push_rad": -0.01}, "push"),
        ({"push_rad": 0.0}, "push"),
    ],
)
def test_bad_scenarios_are_clear_errors(cfg, kwargs, match):
    args = {"contact_point_m": 0.2, "push_rad": 0.05} | kwargs
    with pytest.raises(SimulationError, match=match):
        simulate_grasp(cfg, args["contact_point_m"], args["push_rad"], params=RIGID)


def test_trajectory_that_never_reaches_the_object_is_an_error(cfg):
    short = Trajectory.move(math.radians(30.0), math.radians(15.0), 0.1, 1.0)
    with pytest.raises(ValueError, match="never reaches the object"):
        simulate_grasp(cfg, 0.2, 0.05, params=RIGID, trajectory=short)


def test_too_few_elements_and_too_coarse_step_are_errors(cfg):
    with pytest.raises(ValueError, match="at least 4"):
        simulate_grasp(cfg, 0.2, 0.05, params=SimulationParams(n_elements=3))
    coarse = SimulationParams(integrator=IntegratorParams(max_step_s=5e-3))
    with pytest.raises(ValueError, match="too coarse"):
        simulate_grasp(cfg, 0.2, 0.05, params=coarse)


def test_log_round_trip_and_ground_truth_columns(cfg, rigid_grasps, tmp_path):
    res = rigid_grasps[3]
    path = tmp_path / "grasp.csv"
    write_recording(res.recording, path, cfg, comments=res.comments())
    rec = read_log_csv(path)
    for name in ("true_force_n", "true_contact", "theta_hub", "true_first_contact_s"):
        assert name in rec.extras
    np.testing.assert_array_equal(rec.gamma1, res.recording.gamma1)
    a = run_streaming(cfg, rec).events
    b = run_streaming(cfg, res.recording).events
    assert [e.to_json() for e in a] == [e.to_json() for e in b]
    assert rec.extras["true_first_contact_s"][0] == res.first_contact_time_s


def test_gauge_noise_without_a_generator_is_a_clear_error():
    with pytest.raises(SimulationError, match="noise_std_nm"):
        GaugeModel(noise_std_nm=1e-3).read(np.zeros(3), None)
    # no noise: no generator needed
    np.testing.assert_array_equal(GaugeModel(offset_nm=1.0).read(np.zeros(3), None), 1.0)


def test_sensor_imperfections_are_off_by_default_and_seeded(cfg):
    res = simulate_grasp(cfg, 0.2, 0.05, params=RIGID)
    rec = res.recording
    np.testing.assert_array_equal(rec.gamma1, rec.extras["true_gamma1"])
    np.testing.assert_array_equal(rec.theta_m, rec.extras["true_theta_m"])
    noisy = SensorModel(
        gauge1=GaugeModel(noise_std_nm=1e-3, adc_step_nm=1e-4, full_scale_nm=0.02),
        gauge2=GaugeModel(gain=1.1, offset_nm=2e-3),
        encoder_quantisation=True,
        imu_noise_std_rad=0.01,
        seed=7,
    )
    raw = res.raw
    theta_l = np.full(raw.t_s.size, raw.theta_l_rad)
    out1 = noisy.read(cfg, raw.gamma1_nm, raw.gamma2_nm, raw.theta_motor_rad, theta_l)
    out2 = noisy.read(cfg, raw.gamma1_nm, raw.gamma2_nm, raw.theta_motor_rad, theta_l)
    for x, y in zip(out1, out2, strict=True):
        np.testing.assert_array_equal(x, y)
    g1, g2, th_m, th_l = out1
    assert np.max(np.abs(g1)) <= 0.02 + 1e-15  # saturation
    steps = g1 / 1e-4
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)  # ADC quantisation
    np.testing.assert_allclose(g2, 1.1 * raw.gamma2_nm + 2e-3)
    q = cfg.calibration.rad_per_count
    np.testing.assert_allclose(th_m / q, np.round(th_m / q), atol=1e-6)
    assert np.max(np.abs(th_m - raw.theta_motor_rad)) <= q / 2 + 1e-12
    assert 0.008 < np.std(th_l - theta_l) < 0.012


def test_simulate_command_writes_a_log_estimate_reads(tmp_path):
    from beaksense.cli import cli

    runner = CliRunner()
    out = tmp_path / "log.csv"
    result = runner.invoke(
        cli,
        [
            "simulate",
            "--contact-mm",
            "240",
            "--push-deg",
            "3",
            "--servo",
            "rigid",
            "--hold-s",
            "1.5",
            "--out",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.output
    rec = read_log_csv(out)
    assert rec.extras["true_contact_point_m"][0] == pytest.approx(0.24)
    est = runner.invoke(cli, ["estimate", str(out), "--json"])
    assert est.exit_code == 0, est.output
    bad = runner.invoke(cli, ["simulate", "--contact-mm", "400", "--out", str(out), "--force"])
    assert bad.exit_code != 0 and "must lie in" in bad.output
    bad = runner.invoke(
        cli, ["simulate", "--contact-mm", "200", "--push-deg", "-2", "--out", str(out)]
    )
    assert bad.exit_code != 0 and "push" in bad.output
    bad = runner.invoke(
        cli, ["simulate", "--contact-mm", "200", "--noise", "loud", "--out", str(out)]
    )
    assert bad.exit_code != 0
    free = runner.invoke(
        cli,
        [
            "simulate",
            "--free",
            "--speed",
            "2",
            "--hold-s",
            "0.2",
            "--noise",
            "typical",
            "--out",
            str(tmp_path / "free.csv"),
        ],
    )
    assert free.exit_code == 0, free.output
