"""The controller's plant model (``beaksense.control.plant``) against the simulator.

Independent references: the closed-form plant gain G(x_c) = 3EI/(x_c (x_c + 3EI c)), the
analytical first contact mode of the clamped–pinned beam (``beaksense.model.modes``), and
the FE simulator's own behaviour — a push past the contact held until it settles (the DC
gain) and the ring it leaves (the first contact mode, fitted as a damped sinusoid on the
5 ms samples).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from beaksense.config import SensorConfig
from beaksense.control import plant as plant_mod
from beaksense.control import plant_model
from beaksense.control.schedule import plant_gain_n_per_rad
from beaksense.model.modes import contact_frequencies
from beaksense.sim.servo import ServoParams
from beaksense.sim.simulator import DampingParams, SimulationParams
from beaksense.sim.stepped import SteppedBeak

control = pytest.importorskip("control")

CFG = SensorConfig()
COMPLIANT = CFG.with_values(estimator__servo_compliance_rad_per_nm=1.0 / 0.6)
THETA_C = math.radians(10.0)
N_EL = plant_mod.N_ELEMENTS


def _cfg(rigid: bool) -> SensorConfig:
    return CFG if rigid else COMPLIANT


def _lowest_mode(sys: object) -> float:
    """|s| of the lowest lightly damped oscillatory pole [rad/s]."""
    poles = np.linalg.eigvals(np.asarray(sys.A))  # type: ignore[attr-defined]
    osc = [abs(p) for p in poles if abs(p.imag) > 1.0 and -p.real < 0.3 * abs(p)]
    return float(min(osc))


def _simulated_push(rigid: bool, x: float, push_rad: float = 0.004) -> tuple[float, float]:
    """The FE beak (no noise, no gravity change: the contact at θ_c) pushed ``push_rad``
    past the contact in 50 ms and held: (static force / push [N/rad], ring frequency
    [rad/s] fitted on the force's 5 ms samples)."""
    from scipy.optimize import curve_fit

    params = SimulationParams(servo=ServoParams(rigid=rigid), n_elements=N_EL)
    beak = SteppedBeak(
        _cfg(rigid),
        params,
        theta_l_rad=-THETA_C,
        initial_command_rad=THETA_C,
        contact_angle_rad=THETA_C,
        contact_point_m=x,
    )
    n_ramp, n_hold = 10, 600
    cmds = [THETA_C - push_rad * (i + 1) / n_ramp for i in range(n_ramp)]
    cmds += [THETA_C - push_rad] * n_hold
    f = np.array([beak.advance(c).contact_force_n for c in cmds])
    assert np.all(f[n_ramp:] > 0.0)  # held all along
    t = np.arange(f.size) * beak.sample_period_s
    ring = slice(n_ramp + 2, n_ramp + 200)
    w_guess = float(contact_frequencies(_cfg(rigid), x, 1)[0])

    def model(tt, a, w, zeta, phi, c):
        return c + a * np.exp(-zeta * w * tt) * np.cos(w * math.sqrt(1 - zeta**2) * tt + phi)

    best = None
    for phi0 in np.linspace(-math.pi, math.pi, 8, endpoint=False):
        try:
            p, _ = curve_fit(
                model,
                t[ring] - t[ring][0],
                f[ring],
                p0=(np.ptp(f[ring]) / 2, w_guess, 0.02, phi0, f[-1]),
                maxfev=20000,
            )
        except RuntimeError:
            continue
        err = float(np.sum((model(t[ring] - t[ring][0], *p) - f[ring]) ** 2))
        if best is None or err < best[0]:
            best = (err, p)
    assert best is not None
    return float(f[-1]) / push_rad, abs(float(best[1][1]))


def test_the_plant_models_defaults_are_the_simulators():
    s, d = ServoParams(), DampingParams()
    assert s.damping_nms_rad == plant_mod.SERVO_DAMPING_NMS_RAD
    assert s.hub_inertia_kg_m2 == plant_mod.HUB_INERTIA_KG_M2
    assert d.ratio == plant_mod.DAMPING_RATIO and d.reference_frequency_rad_s is None


@pytest.mark.parametrize("rigid", [False, True])
@pytest.mark.parametrize("x", [0.1, 0.19, 0.285])
def test_dc_gain_is_the_closed_form_plant_gain(rigid, x):
    """DC gain −G(x_c) (closing raises the force), continuous and sampled; the contact
    spring's 1e5 stiffness ratio and the FE's load between nodes leave 2e-5."""
    cfg = _cfg(rigid)
    g = plant_gain_n_per_rad(
        x, cfg.flexural_rigidity_nm2, cfg.estimator.servo_compliance_rad_per_nm
    )
    assert float(control.dcgain(plant_model(cfg, x, continuous=True))) == pytest.approx(
        -g, rel=2e-5
    )
    assert float(control.dcgain(plant_model(cfg, x))) == pytest.approx(-g, rel=2e-5)


@pytest.mark.parametrize("rigid", [False, True])
@pytest.mark.parametrize("x", [0.1, 0.19])
def test_dc_gain_and_first_contact_mode_match_the_simulator(rigid, x):
    """The same FE beak, simulated: the force of a held push over the push equals the
    model's DC gain (to the 1e-5 of the linearised contact and the settling left after
    3 s), and the ring the push leaves has the model's first contact mode (fit to 0.5 %)."""
    cfg = _cfg(rigid)
    sim_gain, sim_w = _simulated_push(rigid, x)
    model = plant_model(cfg, x, continuous=True)
    assert sim_gain == pytest.approx(-float(control.dcgain(model)), rel=2e-3)
    assert sim_w == pytest.approx(_lowest_mode(model), rel=5e-3)


@pytest.mark.parametrize("x", [0.1, 0.19, 0.285])
def test_rigid_servo_mode_is_the_analytical_contact_mode(x):
    """With a rigid servo the beam is clamped at the hub and pinned at x_c: the model's
    first contact mode is the root of the re-derived characteristic equation."""
    w = _lowest_mode(plant_model(CFG, x, continuous=True))
    assert w == pytest.approx(float(contact_frequencies(CFG, x, 1)[0]), rel=2e-3)


def test_compliant_object_in_series():
    """A compliant object in series: the motor's push x_c Δθ is shared by the beam
    (x_c³/3EI per newton), the servo (c x_c²) and the object (C_o)."""
    c_o = 1.0 / 200.0
    x = 0.19
    cs = COMPLIANT.estimator.servo_compliance_rad_per_nm
    g = x / (x**3 / (3.0 * CFG.flexural_rigidity_nm2) + cs * x * x + c_o)
    sys = plant_model(COMPLIANT, x, object_compliance_m_per_n=c_o, continuous=True)
    assert float(control.dcgain(sys)) == pytest.approx(-g, rel=1e-6)


def test_loop_response_is_the_state_space_one_and_the_loop_is_stable():
    """The mode-by-mode evaluation equals python-control's on the assembled loop, and the
    scheduled loop keeps its margins at three contact points, both servos."""
    n = 30  # elements: the margins come from the first contact mode, converged by then
    w = np.array([1.0, 10.0, 20.0, 100.0, 300.0, 600.0])
    ss = control.frequency_response(plant_mod.loop_transfer(COMPLIANT, 0.19, n_elements=n), w)
    mine = plant_mod.loop_response(COMPLIANT, 0.19, w, n_elements=n)
    assert np.allclose(mine, np.asarray(ss.complex).ravel(), rtol=1e-6)
    for cfg in (COMPLIANT, CFG):
        for x in (0.1, 0.19, 0.285):
            gm, pm, _, wc = plant_mod.loop_margins(cfg, x, n_elements=n, n_frequencies=3000)
            assert gm > 6.0 and pm > 45.0, (x, gm, pm)
            assert wc == pytest.approx(1.0 / cfg.control.loop_time_constant_s, rel=0.1)


@pytest.mark.parametrize("x", [0.1, 0.15, 0.2, 0.29])
def test_free_modal_mass_is_the_fe_plants_soft_spring_shift(x):
    """A soft object's spring k shifts the first free mode by ω² − ω_f² = k / m_f to first
    order (Rayleigh): m_f from the analytic mode shape against the FE plant's poles with a
    spring of 0.5 N/m at x_c (the second-order term and the FE discretisation: < 0.2 %)."""
    from beaksense.control.damping import free_modal_mass_kg
    from beaksense.model.modes import free_cantilever_roots

    w0 = _lowest_mode(plant_model(CFG, x, object_compliance_m_per_n=1e6, continuous=True))
    k = 0.5
    w = _lowest_mode(plant_model(CFG, x, object_compliance_m_per_n=1.0 / k, continuous=True))
    beta = float(free_cantilever_roots(1)[0])
    m_f = free_modal_mass_kg(x, CFG.length_m, CFG.linear_density_kg_m, beta)
    assert k / (w * w - w0 * w0) == pytest.approx(m_f, rel=5e-3)


@pytest.mark.parametrize("rigid", [True, False])
@pytest.mark.parametrize("x", [0.1, 0.15, 0.19, 0.23, 0.28])
@pytest.mark.parametrize("stiffness", [20.0, 200.0, 2000.0])
def test_series_mode_frequency_is_the_fe_plants_first_mode(rigid, x, stiffness):
    """The first mode with an object of 20–2000 N/m at x_c, the rational interpolation of
    the settings' tables (:func:`beaksense.control.damping.series_frequency_rad_s`) against
    the FE plant's lowest pole: within 13 % with a rigid servo; with the compliant one the
    hub's spring lowers the free mode the interpolation starts from (ω_f of the clamped
    beam), within 13 % from 200 N/m and 27 % at 20 N/m (the hub end)."""
    from beaksense.control.damping import interp_clamped, series_frequency_rad_s
    from beaksense.control.settings import ControlSettings

    cfg = _cfg(rigid)
    s = ControlSettings.from_config(cfg)
    wp = interp_clamped(s.mode_points_m, s.mode_frequencies_rad_s, x)
    m = interp_clamped(s.mode_points_m, s.mode_masses_kg, x)
    w = series_frequency_rad_s(wp, s.free_frequency_rad_s, m, 1.0 / stiffness)
    fe = _lowest_mode(
        plant_model(cfg, x, object_compliance_m_per_n=1.0 / stiffness, continuous=True)
    )
    tol = 0.13 if rigid or stiffness >= 200.0 else 0.27
    assert w == pytest.approx(fe, rel=tol)
    assert series_frequency_rad_s(wp, s.free_frequency_rad_s, m, 0.0) == wp
