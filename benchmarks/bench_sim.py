"""Simulator speed and accuracy, for ``make bench``.

Speed: wall time per simulated second of a 2 s grasp. Target: at 120 elements the
simulator runs at least 20× faster than real time. Written as results, never asserted (no
timed asserts). Run alone with ``python benchmarks/bench_sim.py`` (speed) or
``python benchmarks/bench_sim.py --accuracy`` (:func:`accuracy`).
"""

from __future__ import annotations

import math
import time

ELEMENTS = (30, 60, 120, 240)
SIMULATED_S = 2.0
REPEATS = 3


def _time_grasp(n_elements: int, rigid: bool) -> tuple[float, float, int]:
    """(best wall time [s] of a 2 s grasp, internal step [s], substeps)."""
    from beaksense.config import SensorConfig
    from beaksense.sim.scenarios import GraspManoeuvre, simulate_grasp
    from beaksense.sim.servo import ServoParams
    from beaksense.sim.simulator import BeakModel, SimulationParams

    cfg = SensorConfig()
    params = SimulationParams(n_elements=n_elements, servo=ServoParams(rigid=rigid))
    model = BeakModel(cfg, params)
    man = GraspManoeuvre()
    best = math.inf
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        simulate_grasp(
            cfg, 0.24, math.radians(3.0), model=model, manoeuvre=man, duration_s=SIMULATED_S
        )
        best = min(best, time.perf_counter() - t0)
    return best, model.step_s, model.substeps


def run(results: list[str]) -> None:
    """Append markdown lines: wall time per simulated second and the ratio to real time."""
    results.append("## Simulator speed (2 s grasp, x_c = 240 mm, push 3°)")
    results.append("")
    results.append(
        "| elements | servo | internal step [ms] | wall time per simulated s [ms] | × real time |"
    )
    results.append("|---:|---|---:|---:|---:|")
    for n in ELEMENTS:
        for rigid in (False, True):
            wall, step, _ = _time_grasp(n, rigid)
            per_s = wall / SIMULATED_S
            results.append(
                f"| {n} | {'rigid' if rigid else 'compliant'} | {step * 1e3:.4f} | "
                f"{per_s * 1e3:.1f} | {1.0 / per_s:.1f} |"
            )
    results.append("")
    results.append(
        "Target: ≥ 20× real time at 120 elements. Best of "
        f"{REPEATS} runs, model assembly excluded (it is done once per sweep)."
    )
    results.append("")


def accuracy(results: list[str]) -> None:
    """Append the simulator's accuracy checks (not its speed) as markdown lines.

    Statics against eq. 8, free and contact frequencies against the characteristic
    equations, mesh convergence, energy drift and the detector/estimator on simulated grasps.

    Run with ``python benchmarks/bench_sim.py --accuracy``; the tests in
    ``tests/test_sim_*.py`` assert the same quantities.
    """
    import numpy as np
    from scipy import linalg

    from beaksense.config import SensorConfig
    from beaksense.estimation.impact import calibrate_threshold
    from beaksense.estimation.pipeline import run_batch
    from beaksense.model.modes import contact_frequencies, free_cantilever_frequencies
    from beaksense.model.statics import gauge_moments
    from beaksense.sim.fem import build_mesh
    from beaksense.sim.integrator import IntegratorParams
    from beaksense.sim.scenarios import GraspManoeuvre, free_motion_set, simulate_grasp
    from beaksense.sim.servo import ServoParams, Trajectory
    from beaksense.sim.simulator import BeakModel, DampingParams, SimulationParams

    cfg = SensorConfig()
    rigid = SimulationParams(servo=ServoParams(rigid=True))
    results.append("## Simulator accuracy (statics, frequencies, convergence, estimator)")
    results.append("")
    # statics
    worst = 0.0
    for servo in (ServoParams(rigid=True), ServoParams()):
        params = SimulationParams(servo=servo, damping=DampingParams(ratio=0.05))
        push = math.radians(3.0 if servo.rigid else 10.0)
        for x_c in (0.150, 0.2013):
            for att in (0.0, math.radians(45.0), math.radians(-45.0)):
                res = simulate_grasp(
                    cfg,
                    x_c,
                    push,
                    attitude_rad=att,
                    params=params,
                    manoeuvre=GraspManoeuvre(closing_rate_rad_s=0.5, hold_s=1.0),
                )
                rec = res.recording
                thu = float(rec.theta_l[-1] + rec.extras["theta_hub"][-1])
                g1, g2 = gauge_moments(cfg, x_c, res.final_force_n, thu)
                worst = max(worst, abs(rec.gamma1[-1] / g1 - 1), abs(rec.gamma2[-1] / g2 - 1))
    results.append(
        f"- statics vs eq. 8 (x_c 150/201.3 mm, 0°/±45°, rigid+compliant): "
        f"max relative error {100 * worst:.4f} %"
    )
    # modes
    model = BeakModel(cfg, rigid)

    def dense(ab):
        u, n = ab.shape[0] - 1, ab.shape[1]
        A = np.zeros((n, n))
        for k in range(u + 1):
            A += np.diag(ab[u - k, k:], k) + (np.diag(ab[u - k, k:], -k) if k else 0)
        return A

    K, M = dense(model.K_ab), dense(model.M_ab)

    def lowest(K, M, count):
        size = K.shape[0]
        mu = linalg.eigh(M, K, eigvals_only=True, subset_by_index=[size - count, size - 1])
        return np.sort(1 / np.sqrt(mu))

    w = lowest(K, M, 2)
    exact = free_cantilever_frequencies(cfg, 2)
    results.append(
        f"- free cantilever ω1, ω2 = {w[0]:.3f}, {w[1]:.3f} rad/s, errors "
        f"{100 * (w[0] / exact[0] - 1):.2e} %, {100 * (w[1] / exact[1] - 1):.2e} %"
    )
    for ratio in (0.3, 0.5, 0.78, 1.0):
        x_c = ratio * cfg.length_m
        start, weights, _ = model.constraint(x_c)
        g = np.zeros(model.n)
        g[start : start + weights.size] = weights
        Z = linalg.null_space(g[None, :])
        we = lowest(Z.T @ K @ Z, Z.T @ M @ Z, 1)[0]
        ref = contact_frequencies(cfg, x_c, 1)[0]
        results.append(
            f"- contact mode λ = {ratio}: eigen {we:.2f} rad/s vs characteristic "
            f"equation {ref:.2f} rad/s ({100 * (we / ref - 1):+.4f} %)"
        )
    # convergence
    L, EI, rho = cfg.length_m, cfg.flexural_rigidity_nm2, cfg.linear_density_kg_m
    q = rho * cfg.environment.gravity_m_s2
    rows = []
    for n in (15, 30, 60, 120, 240):
        mesh = build_mesh(n, L, EI, rho)
        u = np.zeros(mesh.n_dofs)
        u[2:] = linalg.solve(mesh.stiffness[2:, 2:], -q * mesh.unit_load[2:], assume_a="pos")
        tip = abs(u[-2] / (-q * L**4 / (8 * EI)) - 1)
        mom = abs(mesh.moment_row(0.0) @ u / (-q * L**2 / 2) - 1)
        w1 = lowest(mesh.stiffness[2:, 2:], mesh.mass[2:, 2:], 1)[0]
        rows.append((n, tip, mom, abs(w1 / exact[0] - 1)))
    results.append("")
    results.append("| elements | tip deflection error | clamp moment error | ω1 error |")
    results.append("|---:|---:|---:|---:|")
    for n, tip, mom, w1 in rows:
        results.append(f"| {n} | {tip:.2e} | {mom:.2e} | {w1:.2e} |")
    ns = np.array([r[0] for r in rows], float)
    order_m = np.polyfit(np.log(1 / ns), np.log([r[2] for r in rows]), 1)[0]
    order_w = np.polyfit(np.log(1 / ns[:3]), np.log([r[3] for r in rows[:3]]), 1)[0]
    results.append("")
    results.append(
        f"- fitted orders: clamp moment {order_m:.3f} (all meshes), ω1 {order_w:.3f} "
        "(15/30/60; 120/240 are at float64's floor); tip deflection exact to "
        "round-off (nodal exactness of Hermite elements)"
    )
    # energy
    params = SimulationParams(
        servo=ServoParams(damping_nms_rad=0.0),
        damping=DampingParams(ratio=0.0),
        integrator=IntegratorParams(spectral_radius=1.0),
    )
    m2 = BeakModel(cfg, params)
    q0 = m2.static_state(0.05, 0.6, 0.0)
    run = m2.run(
        Trajectory.hold(0.0),
        0.6,
        5.0,
        initial_state=(q0, np.zeros(m2.n)),
        record_states=True,
        reference_rad=0.0,
    )
    qs, vs = run.states
    E = np.array([m2.mechanical_energy(qs[i], vs[i], 0.0, 0.6, 0.0) for i in range(len(qs))])
    e_eq = m2.mechanical_energy(m2.static_state(0.0, 0.6, 0.0), np.zeros(m2.n), 0.0, 0.6, 0.0)
    results.append(
        f"- energy, compliant hub, θl = 0.6 rad, 5 s: drift "
        f"{100 * np.max(np.abs(E - E[0])) / (E[0] - e_eq):.2e} % of the vibration energy"
    )
    # detector and estimator
    for name, params, push in (
        ("rigid, 3°", rigid, 3.0),
        ("compliant, 10°", SimulationParams(), 10.0),
    ):
        gamma = calibrate_threshold(cfg, [r.recording for r in free_motion_set(cfg, params=params)])
        c = cfg.with_values(estimator__impact_threshold_nm=gamma)
        mdl = BeakModel(cfg, params)
        delays, dx, df = [], [], []
        for x_c in [0.09 + 0.03 * k for k in range(8)] + [0.1013, 0.1377, 0.1955, 0.2561, 0.2893]:
            res = simulate_grasp(cfg, x_c, math.radians(push), model=mdl)
            ev = run_batch(c, res.recording).events[0]
            delays.append(ev.impact_index - res.first_contact_index)
            if ev.valid:
                dx.append(abs(ev.contact_point_m - x_c))
                df.append(abs(ev.force_n / res.final_force_n - 1))
        results.append(
            f"- {name}: γ = {gamma:.4g} N·m; detection delay (samples) "
            f"{min(delays)}–{max(delays)}; max |x_c err| {1e3 * max(dx):.3f} mm, "
            f"max |F err| {100 * max(df):.3f} % ({len(dx)}/{len(delays)} valid)"
        )
    results.append("")


if __name__ == "__main__":
    import sys

    lines: list[str] = []
    (accuracy if "--accuracy" in sys.argv else run)(lines)
    print("\n".join(lines))
