"""Design tools: the predicted 1σ against a Monte Carlo of the estimator's own code, the
force and limit models against the paper's table and the statics, the warnings, and
``beaksense design`` / ``frequencies`` / ``--write`` end to end."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from beaksense.cli.main import cli
from beaksense.config import SensorConfig, load_config
from beaksense.design.accuracy import (
    NoiseLevels,
    PushForce,
    deflection_limited_force_n,
    design_errors,
    predicted_bias,
    predicted_errors,
    sensor_model_from_name,
    variance_fraction,
)
from beaksense.design.assessment import aliasing_warning, assess_design
from beaksense.design.montecarlo import monte_carlo_errors
from beaksense.errors import UsageError
from beaksense.model.modes import contact_frequencies
from beaksense.model.statics import static_contact

CARBON_TOML = """\
# a 0.20 m carbon rod
[beam]
length_m = 0.20          # free length
diameter_m = 0.002       # 2 mm
youngs_modulus_pa = 70e9
mass_kg = 0.001          # weighed

[gauges]
x2_m = 0.05   # second gauge

[estimator]
cutoff_rad_s = 15.0   # copied from the prototype
"""


def carbon() -> SensorConfig:
    return SensorConfig().with_values(
        beam__length_m=0.20,
        beam__diameter_m=0.002,
        beam__second_moment_m4=None,
        beam__youngs_modulus_pa=70e9,
        beam__mass_kg=0.001,
        gauges__x2_m=0.05,
    )


def glass() -> SensorConfig:
    """A stiffer, heavier GFRP rod with a far second gauge, sampled at 2 ms."""
    return SensorConfig().with_values(
        beam__length_m=0.25,
        beam__diameter_m=0.003,
        beam__second_moment_m4=None,
        beam__youngs_modulus_pa=40e9,
        beam__mass_kg=2000.0 * math.pi * 0.003**2 / 4 * 0.25,
        gauges__x2_m=0.10,
        estimator__sample_period_s=0.002,
        estimator__cutoff_rad_s=40.0,
        estimator__point_memory_s=0.15,
    )


def test_variance_fraction_is_the_sum_of_the_squared_impulse_response():
    T, tau = 0.005, 1 / 15
    a = math.exp(-T / tau)
    h = (1 - a) * a ** np.arange(20000)  # impulse response of y = a y + (1 − a) u
    assert variance_fraction(T, tau) == pytest.approx(float(np.sum(h * h)), rel=1e-12)


# --- item 4: predicted 1σ against the spread of the estimator's own code ----------------
SENSORS = {"prototype": SensorConfig, "carbon": carbon, "glass": glass}


@pytest.mark.parametrize("method", ["paper", "beaksense"])
@pytest.mark.parametrize("name", list(SENSORS))
def test_predicted_std_matches_monte_carlo_within_15_percent(name, method):
    cfg = SENSORS[name]()
    sensors = sensor_model_from_name("typical")
    noise = NoiseLevels.from_sensor_model(sensors)
    push = PushForce()
    x2, L = cfg.grasp_zone_m
    seeds = 240 if method == "paper" else 120
    for frac in (0.1, 0.5, 0.9, 1.0):
        a = x2 + frac * (L - x2)
        F = float(push.force_n(cfg.flexural_rigidity_nm2, a))
        sx, sf = predicted_errors(cfg, noise, a, F, method=method)
        mc = monte_carlo_errors(cfg, sensors, a, F, seeds=seeds, first_seed=1000, method=method)
        if frac == 1.0 and method == "beaksense":
            # at the tip the tracker reads an estimate just beyond it as the tip: its
            # spread is cut on one side, the prediction is an upper bound
            assert mc.point_std_m < float(sx), (a, method)
        else:
            assert mc.point_std_m == pytest.approx(float(sx), rel=0.15), (a, method)
        assert mc.force_std_n == pytest.approx(float(sf), rel=0.15), (a, method)


def test_prediction_scales_with_the_noise_and_inversely_with_the_force():
    cfg = SensorConfig()
    noise = NoiseLevels(2e-4, 2e-4, 0.0)
    sx1, sf1 = predicted_errors(cfg, noise, 0.2, 0.3, method="paper")
    sx2, sf2 = predicted_errors(cfg, noise.scaled(3.0), 0.2, 0.6, method="paper")
    assert float(sx2) == pytest.approx(1.5 * float(sx1))
    assert float(sf2) == pytest.approx(3.0 * float(sf1))


def test_attitude_noise_matters_only_off_horizontal():
    cfg = SensorConfig()
    imu = NoiseLevels(0.0, 0.0, 0.01)
    level, _ = predicted_errors(cfg, imu, 0.2, 0.3, method="paper", attitude_rad=0.0)
    tilted, _ = predicted_errors(cfg, imu, 0.2, 0.3, method="paper", attitude_rad=0.5)
    assert float(level) == 0.0 and float(tilted) > 0.0


def test_push_force_reproduces_the_papers_table_ii_within_10_percent():
    # the paper's measured forces for a 10° push (its Table II), compliant servo
    table = {0.12: 0.59, 0.16: 0.40, 0.20: 0.29, 0.24: 0.24, 0.28: 0.19, 0.295: 0.18}
    cfg = SensorConfig()
    for a, f in table.items():
        assert float(PushForce().force_n(cfg.flexural_rigidity_nm2, a)) == pytest.approx(
            f, rel=0.10
        )


def test_deflection_limit_force_gives_10_percent_tip_deflection_in_the_statics():
    cfg = SensorConfig()
    for a in (0.1, 0.2, 0.3):
        F = float(deflection_limited_force_n(cfg, a))
        assert static_contact(cfg, a, F).tip_deflection_m == pytest.approx(0.1 * cfg.length_m)


# --- warnings ---------------------------------------------------------------------------
def test_carbon_rod_aliases_and_the_prototype_does_not():
    assert aliasing_warning(SensorConfig()) is None
    warning = aliasing_warning(carbon())
    assert warning is not None and "aliasing" in warning and "628 rad/s" in warning
    # independent: the first contact frequency at 0.78 L exceeds π/T
    assert contact_frequencies(carbon(), 0.7834 * 0.2, 1)[0] > math.pi / 0.005


def test_assessment_warns_about_cutoff_and_x2_and_recommends_w1min_over_7():
    cfg = SensorConfig().with_values(estimator__cutoff_rad_s=30.0)
    a = assess_design(
        cfg, sensor_model_from_name("typical"), nearest_contact_m=0.06, threshold=False
    )
    text = "\n".join(a.warnings)
    assert "cut-off" in text and "x2 = 78.8 mm is beyond the nearest expected contact" in text
    grid = np.linspace(cfg.gauges.x2_m, cfg.length_m, 400)
    w1 = min(contact_frequencies(cfg, x, 1)[0] for x in grid)
    assert a.recommended_cutoff_rad_s == pytest.approx(w1 / 7, rel=1e-3)
    assert a.mass_kg == pytest.approx(0.0055)
    quiet = assess_design(SensorConfig(), sensor_model_from_name("typical"), threshold=False)
    assert quiet.warnings == []


def test_unknown_noise_name_is_a_clear_error():
    with pytest.raises(UsageError, match="'loud' is neither a preset"):
        sensor_model_from_name("loud")
    with pytest.raises(UsageError, match="unknown sensor-noise key"):
        sensor_model_from_name("gauge_noise=1")


# --- command line -----------------------------------------------------------------------
def test_design_command_on_the_carbon_rod_warns_and_writes_the_config(tmp_path):
    path = tmp_path / "carbon.toml"
    path.write_text(CARBON_TOML, encoding="utf-8")
    runner = CliRunner()
    res = runner.invoke(
        cli,
        ["design", "--config", str(path), "--no-threshold", "--write", "--out", str(tmp_path)],
    )
    assert res.exit_code == 0, res.output
    assert "warning: aliasing: the first contact mode reaches 1827 rad/s" in res.output
    assert (tmp_path / "design.png").stat().st_size > 10_000
    text = path.read_text(encoding="utf-8")
    assert "# a 0.20 m carbon rod" in text and "# weighed" in text
    assert load_config(path).estimator.cutoff_rad_s == pytest.approx(448.3 / 7, rel=1e-3)


def test_design_write_needs_a_config_file():
    res = CliRunner().invoke(cli, ["design", "--no-threshold", "--write"])
    assert res.exit_code == 2 and "--write needs --config FILE" in res.output


def test_frequencies_warns_about_aliasing(tmp_path):
    path = tmp_path / "carbon.toml"
    path.write_text(CARBON_TOML, encoding="utf-8")
    res = CliRunner().invoke(cli, ["frequencies", "--config", str(path)])
    assert res.exit_code == 0
    assert "warning: aliasing" in res.output
    res = CliRunner().invoke(cli, ["frequencies"])
    assert "aliasing" not in res.output


# --- optimiser --------------------------------------------------------------------------
def test_optimiser_best_design_meets_its_constraints_checked_independently():
    from beaksense.design.materials import MATERIALS
    from beaksense.design.optimise import optimise_design
    from beaksense.model.modes import first_mode_range

    ref = SensorConfig()
    noise = NoiseLevels.from_sensor_model(sensor_model_from_name("typical"))
    band = (0.09, 0.25)
    res = optimise_design(
        ref, noise, band, max_mass_kg=0.004, diameters_m=np.geomspace(1e-3, 5e-3, 12)
    )
    best = res.best
    assert best is not None and best.worst_total_error_m < res.reference.worst_total_error_m
    m = MATERIALS[best.material]
    cfg = SensorConfig().with_values(
        beam__length_m=best.length_m,
        beam__diameter_m=best.diameter_m,
        beam__youngs_modulus_pa=m.youngs_modulus_pa,
        beam__mass_kg=m.density_kg_m3 * math.pi * best.diameter_m**2 / 4 * best.length_m,
        gauges__x2_m=best.x2_m,
    )
    assert cfg.beam.mass <= 0.004
    # the band inside the grasp zone by the estimator's allowance
    tol = cfg.estimator.grasp_zone_tolerance_m
    assert best.x2_m <= band[0] - tol + 1e-12 and best.length_m >= band[1] + tol - 1e-12
    lo, hi, _ = first_mode_range(cfg, best.x2_m / best.length_m, 1.0)
    assert hi < math.pi / 0.005 and lo / 7 >= 15.0
    points = np.linspace(*band, 25)
    forces = PushForce().force_n(cfg.flexural_rigidity_nm2, points)
    for a, f in zip(points, forces, strict=True):
        assert abs(static_contact(cfg, a, f).tip_deflection_m) <= 0.1 * cfg.length_m + 1e-12
    # the objective: `beaksense design`'s own 1σ (noise scaled by E·Z) and the statics' bias
    z = lambda c: c.beam.youngs_modulus_pa * math.pi * c.beam.diameter_m**3 / 32  # noqa: E731
    _, sx, _ = design_errors(cfg, noise.scaled(z(cfg) / z(ref)), points, PushForce())
    bx, _ = predicted_bias(cfg, points, forces)
    assert best.worst_point_std_m == pytest.approx(float(np.max(sx)), rel=1e-9)
    total = float(np.max(np.hypot(sx, bx)))
    assert best.worst_total_error_m == pytest.approx(total, rel=1e-9)


def test_optimiser_reference_is_the_design_prediction_and_more_mass_never_hurts():
    from beaksense.design.optimise import optimise_design

    ref = SensorConfig()
    noise = NoiseLevels.from_sensor_model(sensor_model_from_name("typical"))
    grid = np.geomspace(1e-3, 6e-3, 10)
    light = optimise_design(ref, noise, ref.grasp_zone_m, max_mass_kg=0.002, diameters_m=grid)
    heavy = optimise_design(ref, noise, ref.grasp_zone_m, max_mass_kg=0.006, diameters_m=grid)
    assert heavy.best.worst_total_error_m <= light.best.worst_total_error_m
    points = np.linspace(*ref.grasp_zone_m, 25)
    _, sx, _ = design_errors(ref, noise, points, PushForce())
    assert heavy.reference.worst_point_std_m == pytest.approx(float(np.max(sx)), rel=1e-9)
    # the Pareto front gets lighter as it gets worse
    masses = [k.mass_kg for k in heavy.pareto]
    errors = [k.worst_total_error_m for k in heavy.pareto]
    assert masses == sorted(masses) and errors == sorted(errors, reverse=True)


def test_optimise_command_writes_table_plot_and_best_config(tmp_path):
    res = CliRunner().invoke(
        cli,
        [
            "optimise",
            "--band-mm",
            "90,250",
            "--max-mass-g",
            "4",
            "--materials",
            "peek,cfrp",
            "--out",
            str(tmp_path),
        ],
    )
    assert res.exit_code == 0, res.output
    assert "best: " in res.output
    cfg = load_config(tmp_path / "best.toml")
    assert cfg.gauges.x2_m <= 0.09 and cfg.length_m >= 0.25
    assert (tmp_path / "pareto.png").stat().st_size > 10_000
    bad = CliRunner().invoke(cli, ["optimise", "--band-mm", "300,90"])
    assert bad.exit_code == 2 and "--band-mm" in bad.output


def test_prediction_with_online_offsets_matches_the_auto_zero_monte_carlo():
    from beaksense.design.accuracy import auto_zero_offset_std

    cfg = SensorConfig()
    sensors = sensor_model_from_name("typical")
    noise = NoiseLevels.from_sensor_model(sensors)
    # this Monte Carlo's free motion is a rest read by the gauges alone (no free-motion
    # model, so no angle noise in the residues): the offsets' white share
    noise = NoiseLevels(noise.gauge1_std_nm, noise.gauge2_std_nm, 0.0)
    offsets = auto_zero_offset_std(cfg, noise, 0.5)
    # 0.5 s = 100 samples, 8 held back: a plain mean of 92
    assert offsets[0] == pytest.approx(noise.gauge1_std_nm / math.sqrt(92), rel=1e-9)
    for a in (0.11, 0.245):
        F = float(PushForce().force_n(cfg.flexural_rigidity_nm2, a))
        sx, sf = predicted_errors(cfg, noise, a, F, offset_std_nm=offsets)
        mc = monte_carlo_errors(cfg, sensors, a, F, seeds=150, first_seed=7, free_motion_s=0.5)
        assert mc.point_std_m == pytest.approx(float(sx), rel=0.15)
        assert mc.force_std_n == pytest.approx(float(sf), rel=0.15)


def test_the_documented_carbon_rod_output_is_what_the_command_prints():
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    doc = (root / "docs" / "design.md").read_text(encoding="utf-8")
    block = re.search(r"```\n(# beaksense design: docs/design/carbon.toml.*?)```", doc, re.S)
    assert block is not None
    res = CliRunner().invoke(
        cli,
        [
            "design",
            "--config",
            str(root / "docs" / "design" / "carbon.toml"),
            "--nearest-contact-mm",
            "40",
            "--no-threshold",
        ],
    )
    assert res.exit_code == 0, res.output
    # every line but the threshold's (simulated here with --no-threshold) and the file names
    for line in block.group(1).splitlines()[1:]:
        if line.startswith(("impact threshold", "wrote ")):
            continue
        assert line in res.output, line


# --- the offsets' covariance through the free-motion model ------------------------------
def test_offset_covariance_matches_the_auto_zero_on_the_observers_own_residues():
    """The auto-zero's own code (GaugeZero, fed the open-loop residues of the pipeline's
    FreeMotionObserver at rest, IMU and gauge noise drawn) against the closed form: the
    IMU's noise through a rigid servo's model doubles the offsets' 1σ on the prototype and
    correlates them. 300 draws: a 1σ is uncertain by ±4 %, the correlation by ±0.04."""
    from beaksense.design.accuracy import auto_zero_offset_covariance
    from beaksense.estimation.observer import FreeMotionObserver
    from beaksense.estimation.tracking import GaugeZero

    cfg = SensorConfig()  # the estimator's servo model: rigid
    est = cfg.estimator
    T, n, draws = est.sample_period_s, 100, 300
    sg, si = 2e-4, math.radians(0.05)
    obs = FreeMotionObserver(cfg)
    th_m, th_l = 0.3, -0.1
    p1, p2 = obs.static_prediction(th_m + th_l, th_l)
    rng = np.random.default_rng(11)
    b = []
    for _ in range(draws):
        tl = th_l + rng.normal(0.0, si, n)
        g = rng.normal(0.0, sg, (n, 2))
        obs.reset(th_m + tl[0], tl[0])
        obs.track_open_loop(True)
        zero = GaugeZero(T, est.offset_memory_s, 0.0)
        for k in range(n):
            g1, g2 = p1 + g[k, 0], p2 + g[k, 1]
            obs.step(th_m + tl[k], g1, g2, True, tl[k])
            r1, r2 = obs.open_loop_nm
            zero.step(r1, r2, g1, g2)
        b.append((zero.offset1_nm, zero.offset2_nm))
    mc = np.cov(np.array(b).T)
    pred = auto_zero_offset_covariance(cfg, NoiseLevels(sg, sg, si), n * T)
    white = sg / math.sqrt(n - 8)
    assert math.sqrt(pred[0, 0]) > 1.5 * white  # the IMU's share dominates
    for i in (0, 1):
        assert math.sqrt(mc[i, i]) == pytest.approx(math.sqrt(pred[i, i]), rel=3 * 0.041)
    corr = lambda c: c[0, 1] / math.sqrt(c[0, 0] * c[1, 1])  # noqa: E731
    assert corr(mc) == pytest.approx(corr(pred), abs=3 * 0.045)


# --- the statics' bias against the geometrically exact FE beam ---------------------------
def test_linear_statics_bias_matches_the_exact_fe_beam_and_elastica_has_none():
    """Noise-free grasps on the co-rotational (geometrically exact) FE beam, sliding contact,
    the compliant servo: the linear statics read the prototype's far contact 0.77 mm too
    far out, as :func:`predicted_bias` says; the elastica statics within 0.05 mm."""
    from beaksense.design.montecarlo import estimator_config_for_servo
    from beaksense.estimation.pipeline import run_batch
    from beaksense.sim.scenarios import simulate_grasp
    from beaksense.sim.servo import ServoParams

    cfg = estimator_config_for_servo(SensorConfig(), ServoParams())
    a = 0.278
    sim = simulate_grasp(cfg, a, math.radians(10), beam="nonlinear")
    s_c, force = float(sim.contact_arc_length_m[-1]), sim.final_force_n
    for statics in ("linear", "elastica"):
        c = cfg.with_values(estimator__statics=statics)
        e = run_batch(c, sim.recording).events[-1]
        measured = e.contact_point_m - s_c
        bx, _ = predicted_bias(c, s_c, force)
        assert measured == pytest.approx(float(bx), abs=0.05e-3), statics
    assert float(predicted_bias(cfg.with_values(estimator__statics="linear"), a, force)[0]) > (
        0.7e-3
    )


def test_optimiser_objective_includes_the_statics_bias():
    """With linear statics the bias enters the objective (total > σ), and the screen's
    dimensionless bias agrees with the exact one; the elastica statics have none."""
    from beaksense.design.optimise import optimise_design

    noise = NoiseLevels.from_sensor_model(sensor_model_from_name("typical"))
    grid = np.geomspace(2e-3, 5e-3, 8)
    band = (0.09, 0.24)
    linear = SensorConfig().with_values(estimator__statics="linear")
    res = optimise_design(
        linear, noise, band, max_mass_kg=0.0055, diameters_m=grid, materials=("peek",)
    )
    best = res.best
    assert best.worst_bias_m > 0.2e-3
    assert best.worst_total_error_m > 1.05 * best.worst_point_std_m
    # the screen's bias (every candidate) against the exact one (the evaluated ones)
    screened = {(k.diameter_m, k.length_m, k.x2_m): k for k in res.candidates if not k.exact}
    assert screened  # most candidates keep the screen's figures
    ref = res.reference
    assert ref.worst_bias_m == pytest.approx(0.506e-3, rel=0.05)
    elastica = optimise_design(
        SensorConfig(), noise, band, max_mass_kg=0.0055, diameters_m=grid, materials=("peek",)
    )
    assert elastica.best.worst_bias_m == 0.0
    # the bias moves the pick to a stiffer rod (less deflection)
    assert best.diameter_m > elastica.best.diameter_m


def test_screen_bias_table_matches_the_exact_bias():
    from beaksense.design.screen import screen_bias

    cfg = SensorConfig().with_values(estimator__statics="linear")
    a = np.linspace(0.09, 0.29, 8)  # (at the tip itself the estimator reads the tip)
    F = PushForce().force_n(cfg.flexural_rigidity_nm2, a)
    exact, _ = predicted_bias(cfg, a, F)
    screen = screen_bias(
        "linear",
        a[None, :],
        F[None, :],
        np.array([cfg.flexural_rigidity_nm2]),
        np.array([cfg.length_m]),
        np.array([cfg.gauges.x2_m]),
    )[0]
    # the screen leaves out the weight (ρ g L³/EI = 0.087 on the prototype)
    np.testing.assert_allclose(screen, np.abs(exact), rtol=0.15, atol=0.02e-3)


# --- design against a Monte Carlo of the estimator on FE grasps --------------------------
FAMILY_DIR = Path(__file__).resolve().parents[1] / "validation" / "cosserat" / "families"
#: Grasps per point: a sample 1σ is then uncertain by about 1/√(2n) = 8 % (from each
#: sample's own kurtosis below), the geometric mean of the three points' ratios (their
#: seeds differ) by about 4.6 %.
MC_GRASPS = 80


@pytest.mark.parametrize("family", ["prototype", "aluminium-rod", "carbon-tube"])
def test_design_sigma_within_15_percent_of_the_estimators_monte_carlo(family):
    """The compliant servo (ServoParams, the estimator configured for it), the 10° push,
    1 s of free motion, the typical noise with the family's full scale and residual offsets:
    the estimator (impact detection, auto-zero, tracker) on noisy readings of one FE grasp
    per point, 3 points of the grasp zone. The ratios of the Monte Carlo's σ to
    `beaksense design`'s must be consistent with the ±15 % target within 2 of the Monte
    Carlo's own standard errors (per point, and for their geometric mean); no false
    impacts, one event per grasp."""
    from beaksense.design.montecarlo import check_design

    cfg = load_config(FAMILY_DIR / f"{family}.toml")
    x2, L = cfg.grasp_zone_m
    points = [x2 + f * (L - x2) for f in (0.1, 0.5, 0.9)]
    checks = check_design(
        cfg,
        sensor_model_from_name("typical"),
        points,
        math.radians(10.0),
        grasps=MC_GRASPS,
        first_seed=500,
    )
    for kind in ("point", "force"):
        ratios = np.array([getattr(c, f"{kind}_ratio") for c in checks])
        errors = np.array([getattr(c, f"{kind}_ratio_error") for c in checks])
        for c, r, e in zip(checks, ratios, errors, strict=True):
            assert abs(r - 1.0) <= 0.15 + 2.0 * e, (family, kind, c.point_m, r, e)
        pooled = float(np.exp(np.mean(np.log(ratios))))
        pooled_error = float(np.sqrt(np.sum(errors**2))) / len(errors)
        assert abs(pooled - 1.0) <= 0.15 + 2.0 * pooled_error, (family, kind, pooled)
    for c in checks:
        assert c.mc.estimates == MC_GRASPS
        assert c.mc.false_impacts == () and c.mc.extra_events == ()


def test_grasp_monte_carlo_of_the_paper_method_reports_no_uncertainty():
    """The paper's estimator settles events without a 1σ (None): the Monte Carlo's
    reported σ is then NaN, not a TypeError from averaging None."""
    from beaksense.design.montecarlo import grasp_monte_carlo

    cfg = SensorConfig().with_values(estimator__method="paper")
    mc = grasp_monte_carlo(
        cfg,
        sensor_model_from_name("typical"),
        0.2,
        math.radians(5.0),
        grasps=2,
        configure_servo=False,
    )
    assert mc.estimates == 2
    assert math.isnan(mc.reported_point_std_m) and math.isnan(mc.reported_force_std_n)
    assert math.isfinite(mc.point_bias_m)
