"""The PyElastica engine (an independent simulator) against the project's beams and closed forms.

Each PyElastica run costs seconds of CPU (an explicit step of ~7 µs), so the tests use few
runs: the held state of two grasps against the co-rotational beam's statics (≤ 0.5 %),
the first contact mode against the characteristic equation of the contact modes (≤ 1 %;
the co-rotational and linear FE beams meet it within 0.15 %, tests/test_sim_*.py), a soft
object against the series-spring closed form, a slowly pitching body against the rigid
rod's moment, and free motion against the linear FE simulator.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import curve_fit

pytest.importorskip("elastica")

from beaksense.config import SensorConfig
from beaksense.model.modes import contact_frequencies
from beaksense.sim.corotational import static_equilibrium
from beaksense.sim.cosserat import (
    BodyMotion,
    CosseratBeak,
    CosseratParams,
    ObjectModel,
)
from beaksense.sim.scenarios import (
    GraspManoeuvre,
    simulate_free_motion,
    simulate_grasp,
)
from beaksense.sim.servo import ServoParams, Trajectory
from beaksense.sim.simulator import SimulationParams

CFG = SensorConfig()
RIGID = SimulationParams(servo=ServoParams(rigid=True))
COMPLIANT = SimulationParams()
G = 9.80665


@pytest.mark.parametrize(
    ("params", "xc", "push_deg", "attitude_deg"),
    [(RIGID, 0.10, 3.0, 0.0), (COMPLIANT, 0.285, 10.0, -30.0)],
    ids=["rigid-100mm", "compliant-285mm-tilted"],
)
def test_held_moments_and_force_match_the_corotational_statics(params, xc, push_deg, attitude_deg):
    rod = CosseratBeak(CFG, params).static_grasp(
        xc, math.radians(push_deg), math.radians(attitude_deg)
    )
    ref = static_equilibrium(
        CFG, xc, math.radians(push_deg), math.radians(attitude_deg), params=params
    )
    assert rod["gamma1_nm"] == pytest.approx(ref.gamma1_nm, rel=5e-3)
    assert rod["gamma2_nm"] == pytest.approx(ref.gamma2_nm, rel=5e-3)
    assert rod["contact_force_n"] == pytest.approx(ref.contact_force_n, rel=5e-3)
    assert rod["contact_arc_length_m"] == pytest.approx(ref.contact_arc_length_m, abs=1e-4)
    assert rod["tip_deflection_m"] == pytest.approx(ref.tip_deflection_m, rel=5e-3)


def test_a_soft_object_and_the_beam_act_as_springs_in_series():
    """Rigid servo, small push Δθ: the object's stiffness k and the beam's 3EI/x_c³ share
    the motor's travel x_c Δθ, so F = x_c Δθ / (1/k + x_c³/(3EI)) (linear statics)."""
    xc, push, k = 0.15, math.radians(2.0), 200.0
    rod = CosseratBeak(CFG, RIGID, obj=ObjectModel(stiffness_n_per_m=k)).static_grasp(xc, push)
    expected = xc * push / (1.0 / k + xc**3 / (3.0 * CFG.flexural_rigidity_nm2))
    assert rod["contact_force_n"] == pytest.approx(expected, rel=1e-2)
    # at 150 mm the beam (3EI/x_c³ ≈ 50 N/m) is the softer spring: 20 % below a rigid object
    rigid = 3.0 * CFG.flexural_rigidity_nm2 * push / xc**2
    assert rod["contact_force_n"] == pytest.approx(0.80 * rigid, rel=0.02)


def _fit_ring(t, y):
    """(ω [rad/s], decay rate [1/s]) of a damped cosine plus a linear drift fitted to y(t)."""
    t0 = t[0]
    centred = y - y.mean()
    spectrum = np.abs(np.fft.rfft(centred * np.hanning(y.size)))
    w0 = np.fft.rfftfreq(y.size, t[1] - t[0])[spectrum.argmax()] * 2 * np.pi

    def ring(tt, a, w, p, z, c, s):
        return a * np.exp(-z * (tt - t0)) * np.cos(w * (tt - t0) + p) + c + s * (tt - t0)

    p0 = [1.4 * centred.std(), w0, 0.0, 1.0, y.mean(), 0.0]
    popt, _ = curve_fit(ring, t, y, p0=p0, maxfev=20000)
    return popt[1], popt[3]


def test_first_contact_mode_within_one_percent_and_about_one_percent_damped():
    xc = 0.15
    sim = simulate_grasp(
        CFG,
        xc,
        math.radians(3.0),
        params=RIGID,
        manoeuvre=GraspManoeuvre(hold_s=0.5),
        engine="pyelastica",
    )
    t, g1 = sim.raw.t_s, sim.raw.gamma1_nm
    ring = t > sim.first_contact_time_s + 0.1
    w, decay = _fit_ring(t[ring], g1[ring])
    reference = contact_frequencies(CFG, xc, 1)[0]
    assert w == pytest.approx(reference, rel=1e-2)
    zeta = decay / w
    assert 0.005 < zeta < 0.02  # the Rayleigh damping: ≈ 1 % on the first contact modes


def test_free_motion_equals_the_linear_fe_simulator():
    a = simulate_free_motion(CFG, math.radians(30.0), 0.0, peak_rate_rad_s=2.0, hold_s=0.2)
    b = simulate_free_motion(
        CFG, math.radians(30.0), 0.0, peak_rate_rad_s=2.0, hold_s=0.2, engine="pyelastica"
    )
    dynamic = np.ptp(a.raw.gamma1_nm)
    assert np.max(np.abs(a.raw.gamma1_nm - b.raw.gamma1_nm)) < 0.01 * dynamic
    assert np.max(np.abs(a.raw.gamma2_nm - b.raw.gamma2_nm)) < 0.01 * np.ptp(a.raw.gamma2_nm)


def test_a_slowly_pitching_body_gives_the_rigid_rod_moment():
    """The body pitches 10° at 1 Hz about a pivot 50 mm behind the hub, far below the first
    mode (68 rad/s): the base moment is the rigid rod's, −ρ ∫ x (g cos θ + a⊥(x)) dx with
    a⊥ the acceleration across the rod of its point x (the hub's plus x θ̈), within the
    dynamic amplification (ω/ω1)² ≈ 1 % of the inertial part."""
    amp, f, pivot = math.radians(10.0), 1.0, 0.05
    body = BodyMotion(amp, f, 0.0, pivot, 0.1)
    model = CosseratBeak(CFG, RIGID, body=body)
    sim = simulate_free_motion(
        CFG, 0.0, 1e-6, pre_hold_s=1.0, hold_s=0.2, model=model, ramp_rad=None
    )
    t = sim.raw.t_s
    theta, _, acc = body.pitch(t)
    rho, L = CFG.linear_density_kg_m, CFG.length_m
    # the hub moves on a circle of radius `pivot` about the pivot: its acceleration across
    # the rod is pivot θ̈ (the centripetal part is along the rod)
    expected = -rho * (G * np.cos(theta) * L**2 / 2 + acc * (pivot * L**2 / 2 + L**3 / 3))
    inertial = np.ptp(rho * acc * (pivot * L**2 / 2 + L**3 / 3))
    assert np.max(np.abs(sim.raw.gamma1_nm - expected)) < 0.03 * inertial
    # the recorded attitude is the documented motion
    np.testing.assert_allclose(sim.raw.theta_l_rad, theta, atol=1e-12)


def test_bad_parameters_are_errors_naming_them():
    from beaksense.errors import SimulationError

    with pytest.raises(SimulationError, match="stiffness_n_per_m"):
        ObjectModel(stiffness_n_per_m=0.0)
    with pytest.raises(SimulationError, match="frame"):
        ObjectModel(frame="air")
    with pytest.raises(SimulationError, match="n_elements"):
        CosseratParams(n_elements=3)
    with pytest.raises(SimulationError, match="pitch_frequency_hz"):
        BodyMotion(pitch_amplitude_rad=0.1)
    with pytest.raises(SimulationError, match="duration"):
        CosseratBeak(CFG).run(Trajectory.hold(0.0), 0.0, 0.0)
