"""The geometrically exact (co-rotational) beam against independent references.

* statics: tip deflection, both gauge moments, the contact force and the sliding contact's
  arc length against the elastica with gravity solved by ``scipy.integrate.solve_bvp``
  (tests/reference_elastica.py), at tip deflections of 5, 20 and 40 % of L: relative
  error ≤ 1e-4 at 120 elements (measured: ≤ 9e-6);
* mesh convergence: observed order 2 (N = 30, 60, 120);
* small-amplitude frequencies: the generalised eigenvalues of the tangent at the straight
  beam equal the linear Hermite FE's (scipy.linalg.eigh), and a free vibration in time
  has the FE's first frequency;
* energy: damping off, trapezoidal rule, no contact: conserved to 1e-4 of the vibration
  energy; with ρ∞ = 0.95 at 19 % of L it only decreases (numerical dissipation ≤ 0.1 %);
* sliding contact: in a simulated grasp the recorded s_c settles where the elastica puts
  it; the sticking option holds x_c and matches the sticking elastica;
* at a small push the nonlinear beam agrees with the linear FE simulator (held moments
  and force within 2e-3, measured ≤ 7e-4; same first-contact instant);
* the numba kernel and the NumPy path give the same run.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from click.testing import CliRunner
from scipy.linalg import eigh

from beaksense.config import SensorConfig
from beaksense.errors import SimulationError
from beaksense.sim import corotational_kernel as ck
from beaksense.sim.corotational import (
    CorotationalBeak,
    section_area_m2,
    static_equilibrium,
)
from beaksense.sim.corotational_numpy import assemble_numpy
from beaksense.sim.fem import build_mesh
from beaksense.sim.integrator import IntegratorParams
from beaksense.sim.scenarios import GraspManoeuvre, simulate_grasp
from beaksense.sim.servo import ServoParams, Trajectory
from beaksense.sim.simulator import DampingParams, Obstacle, SimulationParams
from tests.reference_elastica import Rod, grasp_elastica

CFG = SensorConfig()
THETA_C = math.radians(10.0)
RIGID = SimulationParams(servo=ServoParams(rigid=True))

#: (attitude θu [deg], push [deg], target tip deflection / L): gravity at three attitudes
CASES = [(0.0, 3.0, 0.05), (30.0, 10.6, 0.20), (-30.0, 20.6, 0.40)]
X_C = 0.2


def rod(cfg: SensorConfig = CFG) -> Rod:
    return Rod(
        cfg.length_m,
        cfg.flexural_rigidity_nm2,
        cfg.beam.youngs_modulus_pa * section_area_m2(cfg),
        cfg.linear_density_kg_m,
        cfg.environment.gravity_m_s2,
    )


_REF: dict = {}


def reference(attitude_deg: float, push_deg: float, sticking: bool = False):
    key = (attitude_deg, push_deg, sticking)
    if key not in _REF:
        _REF[key] = grasp_elastica(
            rod(),
            math.radians(attitude_deg) - THETA_C,
            THETA_C,
            X_C,
            math.radians(push_deg),
            sticking=sticking,
        )[0]
    return _REF[key]


def rel(a: float, b: float) -> float:
    return abs(a / b - 1.0)


def beam_static(attitude_deg, push_deg, n=120, contact="slide"):
    params = SimulationParams(n_elements=n, servo=ServoParams(rigid=True))
    return static_equilibrium(
        CFG, X_C, math.radians(push_deg), math.radians(attitude_deg), params=params, contact=contact
    )


# --- statics against the elastica --------------------------------------------------------
@pytest.mark.parametrize(("attitude_deg", "push_deg", "target"), CASES)
def test_static_grasp_matches_the_elastica(attitude_deg, push_deg, target):
    ref = reference(attitude_deg, push_deg)
    tip_ref = ref.tip_deflection()
    # the case is the deflection it claims to be (the reference's own tip deflection)
    assert abs(abs(tip_ref) / CFG.length_m - target) < 0.01
    s = beam_static(attitude_deg, push_deg)
    errors = {
        "tip": rel(s.tip_deflection_m, tip_ref),
        "gamma1": rel(s.gamma1_nm, ref.moment(CFG.gauges.x1_m)),
        "gamma2": rel(s.gamma2_nm, ref.moment(CFG.gauges.x2_m)),
        "force": rel(s.contact_force_n, ref.lam),
    }
    assert max(errors.values()) <= 1e-4, errors
    # frictionless sliding: the contact moved along the beam as the elastica says
    assert abs(s.contact_arc_length_m - ref.s_c) <= 1e-6
    assert ref.s_c - X_C > 1e-5  # and it did move (by 0.04 to 2.6 mm)


def test_mesh_convergence_is_second_order():
    attitude, push, _ = CASES[2]
    ref = reference(attitude, push)
    err = {"gamma1": [], "force": [], "s_c": []}
    for n in (30, 60, 120):
        s = beam_static(attitude, push, n=n)
        err["gamma1"].append(rel(s.gamma1_nm, ref.moment(0.0)))
        err["force"].append(rel(s.contact_force_n, ref.lam))
        err["s_c"].append(abs(s.contact_arc_length_m - ref.s_c))
    for name, e in err.items():
        orders = np.log2(np.array(e[:-1]) / np.array(e[1:]))
        assert np.all((orders > 1.8) & (orders < 2.3)), (name, e, orders)


def test_sticking_contact_holds_the_material_point_and_matches_the_elastica():
    """A pinned point: the beam is stretched between hub and object (6.8 N of tension at a
    3° push), so the mesh error is larger than sliding's: 240 elements (9.9e-5 at 120)."""
    attitude, push, _ = CASES[0]
    ref = reference(attitude, push, sticking=True)
    s = beam_static(attitude, push, n=240, contact="stick")
    assert s.contact_arc_length_m == X_C
    assert rel(s.gamma1_nm, ref.moment(0.0)) <= 1e-4
    assert rel(s.gamma2_nm, ref.moment(CFG.gauges.x2_m)) <= 1e-4
    assert rel(s.tip_deflection_m, ref.tip_deflection()) <= 1e-4
    fx, fy = ref.force
    normal = s.contact_force_n
    assert normal > 0
    # sticking is not sliding: the held friction changes the moments
    slide = beam_static(attitude, push)
    assert rel(s.gamma1_nm, slide.gamma1_nm) > 1e-3
    assert math.hypot(fx, fy) > normal * 0.99


def test_compliant_servo_static_hub_balances_the_clamp_moment():
    params = SimulationParams(n_elements=60)  # compliant, k_s = 0.6 N·m/rad
    push = math.radians(10.0)
    s = static_equilibrium(CFG, 0.24, push, params=params)
    ks = params.servo.stiffness_nm_rad
    # the servo spring carries the beam's clamp moment: k_s (θ_cmd − φ) + Γ(0) = 0
    assert ks * ((THETA_C - push) - s.hub_angle_rad) + s.gamma1_nm == pytest.approx(0.0, abs=1e-9)
    assert s.contact_force_n > 0


# --- small-amplitude dynamics --------------------------------------------------------------
def _tangent_and_mass(model: CorotationalBeak):
    u = model.straight(0.0)
    _, ab, _ = assemble_numpy(model, u, np.zeros_like(u), True, 1.0, 0.0)
    nf = ab.shape[1]
    K = np.zeros((nf, nf))
    for d in range(ck.BAND + 1):
        i = np.arange(nf - d)
        K[i + d, i] = ab[d, : nf - d]
        K[i, i + d] = ab[d, : nf - d]
    f0 = model.f0
    M = np.diag(model.mdiag[f0:])
    i = np.arange(nf - 3)
    M[i + 3, i] = M[i, i + 3] = model.moff[f0:-3]
    if not model.rigid:
        K[0, 0] += model.params.servo.stiffness_nm_rad
    # the massless angles: condense them out (their equations are equilibrium)
    massive = model.mdiag[f0:] > 0
    Kmm, Kma, Kaa = (
        K[np.ix_(massive, massive)],
        K[np.ix_(massive, ~massive)],
        K[~massive][:, ~massive],
    )
    return Kmm - Kma @ np.linalg.solve(Kaa, Kma.T), M[np.ix_(massive, massive)]


@pytest.mark.parametrize("rigid", [True, False])
def test_small_amplitude_frequencies_equal_the_linear_fe(rigid):
    n = 120
    params = SimulationParams(n_elements=n, servo=ServoParams(rigid=rigid))
    K, M = _tangent_and_mass(CorotationalBeak(CFG, params, kernel="numpy"))
    w_nl = np.sqrt(eigh(K, M, eigvals_only=True, subset_by_index=[0, 4]))
    mesh = build_mesh(n, CFG.length_m, CFG.flexural_rigidity_nm2, CFG.linear_density_kg_m)
    first = 2 if rigid else 1
    Kl, Ml = mesh.stiffness[first:, first:].copy(), mesh.mass[first:, first:].copy()
    if not rigid:
        Kl[0, 0] += params.servo.stiffness_nm_rad
        Ml[0, 0] += params.servo.hub_inertia_kg_m2
    w_fe = np.sqrt(eigh(Kl, Ml, eigvals_only=True, subset_by_index=[0, 4]))
    err = np.abs(w_nl / w_fe - 1)
    # measured at 120 elements: 3e-6 / 8e-5 / 3e-4 / 6e-4 / 1e-3 (rigid); the chords' mass
    # converges as h², Hermite's faster
    assert err[0] <= 1e-5, err  # first mode (68.2 rad/s rigid, 45.3 rad/s compliant)
    assert np.all(err[:3] <= 3e-4), err  # up to 1.2e3 rad/s
    assert np.all(err <= 1.5e-3), err  # first five modes (up to 3.9e3 rad/s)


def test_free_vibration_has_the_fe_first_frequency():
    params = SimulationParams(
        n_elements=60, servo=ServoParams(rigid=True), damping=DampingParams(0.0)
    )
    model = CorotationalBeak(CFG, params)
    cmd = THETA_C - math.radians(0.3)
    # released from a small tip load: mostly the first mode
    u0, *_ = model.static_push(Obstacle(CFG.length_m, THETA_C), cmd, -THETA_C)
    raw = model.run(Trajectory.hold(cmd), -THETA_C, 1.0, initial_state=(u0, np.zeros_like(u0)))
    y = raw.tip_deflection_m - np.mean(raw.tip_deflection_m)
    t = raw.t_s
    k = np.nonzero(np.sign(y[:-1]) != np.sign(y[1:]))[0]
    crossings = t[k] - y[k] * (t[k + 1] - t[k]) / (y[k + 1] - y[k])
    period = 2 * np.mean(np.diff(crossings))
    mesh = build_mesh(60, CFG.length_m, CFG.flexural_rigidity_nm2, CFG.linear_density_kg_m)
    w1 = math.sqrt(eigh(mesh.stiffness[2:, 2:], mesh.mass[2:, 2:], eigvals_only=True)[0])
    assert 2 * math.pi / period == pytest.approx(w1, rel=1e-3)


def _energy_run(rho_inf: float, push_deg: float, duration: float):
    params = SimulationParams(
        n_elements=60,
        servo=ServoParams(rigid=True),
        damping=DampingParams(ratio=0.0),
        integrator=IntegratorParams(spectral_radius=rho_inf),
    )
    model = CorotationalBeak(CFG, params)
    theta_l, cmd = 0.3, 0.2 - math.radians(push_deg)
    u0, *_ = model.static_push(Obstacle(X_C, 0.2), cmd, theta_l)  # then the object vanishes
    raw = model.run(
        Trajectory.hold(cmd),
        theta_l,
        duration,
        record_states=True,
        initial_state=(u0, np.zeros_like(u0)),
    )
    us, vs = raw.states
    energy = np.array(
        [model.mechanical_energy(a, b, theta_l, cmd) for a, b in zip(us, vs, strict=True)]
    )
    u_eq = model.static_state(cmd, theta_l)
    vibration = energy[0] - model.mechanical_energy(u_eq, np.zeros_like(u_eq), theta_l, cmd)
    kinetic = np.array([0.5 * b @ (model.mdiag * b) for b in vs])
    return energy, vibration, kinetic, model.tip_deflection(u0)


def test_energy_is_conserved_without_damping():
    """Trapezoidal rule (ρ∞ = 1), ζ = 0, rigid hub at rest, 1 s of free vibration."""
    energy, vibration, kinetic, _ = _energy_run(1.0, 0.5, 1.0)
    assert vibration > 0 and kinetic.max() > 0.3 * vibration  # it is a vibration
    # measured 2.5e-5: the Newton tolerance (1e-9 L per step) is the floor
    assert np.max(np.abs(energy - energy[0])) / vibration < 1e-4


def test_large_amplitude_energy_only_decreases():
    """ρ∞ = 0.95, ζ = 0, released from 19 % of L: only the numerical dissipation remains."""
    energy, vibration, kinetic, tip0 = _energy_run(0.95, 10.0, 0.5)
    assert abs(tip0) > 0.19 * CFG.length_m
    assert kinetic.max() > 0.3 * vibration
    assert np.max(energy - energy[0]) / vibration < 1e-6  # never gains energy
    assert (energy[0] - energy[-1]) / vibration < 1e-3


# --- the sliding contact in a simulated grasp ---------------------------------------------
def test_grasp_contact_slides_to_the_elastica_arc_length():
    attitude, push, _ = CASES[1]
    man = GraspManoeuvre(open_angle_rad=THETA_C + math.radians(3), hold_s=1.0)
    res = simulate_grasp(
        CFG,
        X_C,
        math.radians(push),
        attitude_rad=math.radians(attitude),
        params=RIGID,
        manoeuvre=man,
        beam="nonlinear",
    )
    ref = reference(attitude, push)
    s_c = res.contact_arc_length_m
    assert res.beam == "nonlinear"
    in_contact = res.raw.contact_fraction == 1.0
    assert np.all(np.isfinite(s_c[in_contact]))
    assert np.all(np.isnan(s_c[res.raw.contact_fraction == 0.0]))
    # settled: the held state is the elastica's
    assert s_c[-1] == pytest.approx(ref.s_c, abs=2e-6)
    assert rel(res.final_force_n, ref.lam) < 1e-4
    assert rel(res.raw.gamma2_nm[-1], ref.moment(CFG.gauges.x2_m)) < 1e-4
    # the log carries it as ground truth
    assert np.array_equal(res.recording.extras["true_contact_arc_length_m"], s_c, equal_nan=True)


@pytest.mark.parametrize("rigid", [True, False])
def test_small_push_agrees_with_the_linear_fe_simulator(rigid):
    """A 0.5° push at 240 mm (tip deflection 0.1–0.6 % of L): the small-deflection FE
    beam is right there, and both simulators place the object the same way."""
    params = SimulationParams(servo=ServoParams(rigid=rigid))
    man = GraspManoeuvre(open_angle_rad=math.radians(12), hold_s=0.5)
    runs = [
        simulate_grasp(CFG, 0.24, math.radians(0.5), params=params, manoeuvre=man, beam=beam)
        for beam in ("nonlinear", "linear")
    ]
    nl, lin = (r.raw for r in runs)
    # measured: 7e-4 (rigid), 3e-4 (compliant) on the held values; 2e-6 s on the impact
    for name in ("gamma1_nm", "gamma2_nm", "contact_force_n", "tip_deflection_m"):
        assert rel(getattr(nl, name)[-1], getattr(lin, name)[-1]) < 2e-3, name
    assert runs[0].first_contact_time_s == pytest.approx(runs[1].first_contact_time_s, abs=2e-5)
    if not rigid:  # the whole moment history (the rigid servo's bounces differ in detail)
        err = np.max(np.abs(nl.gamma1_nm - lin.gamma1_nm)) / np.max(np.abs(lin.gamma1_nm))
        assert err < 5e-3  # measured 8e-4


@pytest.mark.skipif(not ck.HAVE_NUMBA, reason="numba is not installed")
@pytest.mark.parametrize(("rigid", "contact"), [(True, "slide"), (False, "stick")])
def test_numba_kernel_equals_the_numpy_path(rigid, contact):
    params = SimulationParams(n_elements=24, servo=ServoParams(rigid=rigid))
    traj = Trajectory.cruise(THETA_C + 0.03, THETA_C - 0.05, 0.0, 1.0, 0.02, 0.05)
    runs = []
    for kernel in ("numba", "numpy"):
        model = CorotationalBeak(CFG, params, contact=contact, kernel=kernel)
        runs.append(model.run(traj, -THETA_C, 0.12, Obstacle(0.25, THETA_C)))
    a, b = runs
    assert a.first_contact_time_s is not None
    assert np.max(a.contact_force_n) > 0.05
    scale = np.max(np.abs(b.gamma1_nm))
    for name in ("gamma1_nm", "gamma2_nm", "tip_deflection_m", "theta_hub_rad"):
        x, y = getattr(a, name), getattr(b, name)
        assert np.max(np.abs(x - y)) <= 1e-7 * max(scale, np.max(np.abs(y))), name
    assert np.allclose(a.contact_force_n, b.contact_force_n, rtol=0, atol=1e-7)
    assert np.allclose(a.contact_arc_length_m, b.contact_arc_length_m, atol=1e-9, equal_nan=True)
    assert a.first_contact_time_s == pytest.approx(b.first_contact_time_s, abs=1e-9)


# --- interface ---------------------------------------------------------------------------
def test_bad_beam_and_contact_names_are_clear_errors():
    with pytest.raises(SimulationError, match="beam 'elastic'"):
        simulate_grasp(CFG, 0.2, 0.05, beam="elastic")
    with pytest.raises(SimulationError, match="contact 'glue'"):
        CorotationalBeak(CFG, contact="glue")
    with pytest.raises(SimulationError, match="needs beam='nonlinear'"):
        simulate_grasp(CFG, 0.2, 0.05, contact="stick")


def test_contact_sliding_off_the_tip_is_a_clear_error():
    """x_c = L: a frictionless contact at the tip slides off it as soon as the beam bends."""
    params = SimulationParams(n_elements=30, servo=ServoParams(rigid=True))
    man = GraspManoeuvre(open_angle_rad=THETA_C + math.radians(1), hold_s=0.2)
    with pytest.raises(SimulationError, match="reached the tip"):
        simulate_grasp(
            CFG, CFG.length_m, math.radians(10), params=params, manoeuvre=man, beam="nonlinear"
        )
    with pytest.raises(SimulationError, match="reached the tip"):
        static_equilibrium(CFG, CFG.length_m, math.radians(10), params=params)


def test_cli_simulate_nonlinear_beam(tmp_path):
    from beaksense.cli import cli as main
    from beaksense.io.formats import read_recording

    out = tmp_path / "large.csv"
    result = CliRunner().invoke(
        main,
        [
            "simulate",
            "--contact-mm",
            "150",
            "--push-deg",
            "10",
            "--servo",
            "rigid",
            "--beam",
            "nonlinear",
            "--elements",
            "30",
            "--open-deg",
            "12",
            "--hold-s",
            "0.3",
            "--out",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.output
    rec = read_recording(out, CFG)
    s_c = rec.extras["true_contact_arc_length_m"]
    assert np.nanmax(s_c) > 0.1502  # the contact slid towards the tip
    bad = CliRunner().invoke(main, ["simulate", "--contact-mm", "150", "--beam", "x", "--out", "a"])
    assert bad.exit_code != 0 and "--beam" in bad.output
