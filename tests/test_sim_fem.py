"""Simulator FE beam against closed forms: modes, contact modes, convergence orders.

References used (none of them is the simulator's own output):
* free cantilever: ω_j = (β_j L / L)² √(EI/ρ) with β_j L the roots of 1 + cos cosh = 0,
  found here with ``brentq`` (1.8751, 4.6941);
* contact modes: the core's re-derived characteristic equation
  (``beaksense.model.modes.contact_frequencies``);
* statics: the closed-form cantilever under its own weight, w(x) = −q (x⁴ − 4Lx³ + 6L²x²)
  / (24 EI), tip −qL⁴/(8EI), clamp moment −qL²/2.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import linalg
from scipy.optimize import brentq

from beaksense.errors import SimulationError
from beaksense.model.modes import contact_frequencies
from beaksense.sim.fem import build_mesh, hermite_curvature, hermite_shape
from beaksense.sim.servo import ServoParams
from beaksense.sim.simulator import BeakModel, SimulationParams

MESHES = (15, 30, 60, 120, 240)


def cantilever_roots() -> list[float]:
    return [brentq(lambda u: 1.0 + math.cos(u) * math.cosh(u), a, b) for a, b in ((1, 3), (4, 6))]


def lowest_frequencies(K: np.ndarray, M: np.ndarray, count: int) -> np.ndarray:
    """Lowest ω from M v = μ K v (largest μ = 1/ω²: accurate for the lowest modes)."""
    size = K.shape[0]
    mu = linalg.eigh(M, K, eigvals_only=True, subset_by_index=[size - count, size - 1])
    return np.sort(1.0 / np.sqrt(mu))


def dense(ab: np.ndarray) -> np.ndarray:
    """Symmetric matrix from upper banded storage."""
    u, n = ab.shape[0] - 1, ab.shape[1]
    A = np.zeros((n, n))
    for k in range(u + 1):
        d = ab[u - k, k:]
        A += np.diag(d, k)
        if k:
            A += np.diag(d, -k)
    return A


def rigid_model(cfg, n_elements: int = 120) -> BeakModel:
    return BeakModel(cfg, SimulationParams(n_elements=n_elements, servo=ServoParams(rigid=True)))


def test_shape_functions_interpolate_nodal_values_and_reproduce_cubics():
    h = 0.01
    N0, N1 = hermite_shape(0.0, h), hermite_shape(1.0, h)
    np.testing.assert_allclose(N0, [1, 0, 0, 0], atol=1e-15)
    np.testing.assert_allclose(N1, [0, 0, 1, 0], atol=1e-15)
    # a cubic p(s) = 1 + 2s − 3s² + 5s³ is reproduced exactly, with its curvature
    p = np.poly1d([5.0, -3.0, 2.0, 1.0])
    dofs = np.array([p(0), p.deriv()(0), p(h), p.deriv()(h)])
    for xi in (0.0, 0.3, 0.77, 1.0):
        assert hermite_shape(xi, h) @ dofs == pytest.approx(p(xi * h), rel=1e-13)
        assert hermite_curvature(xi, h) @ dofs == pytest.approx(p.deriv(2)(xi * h), rel=1e-9)


def test_free_cantilever_frequencies_match_closed_form(cfg):
    model = rigid_model(cfg)
    w = lowest_frequencies(dense(model.K_ab), dense(model.M_ab), 2)
    scale = math.sqrt(cfg.flexural_rigidity_nm2 / cfg.linear_density_kg_m)
    exact = [(r / cfg.length_m) ** 2 * scale for r in cantilever_roots()]
    assert exact[0] == pytest.approx((1.8751 / cfg.length_m) ** 2 * scale, rel=1e-4)
    np.testing.assert_allclose(w, exact, rtol=1e-3)  # 0.1 %


@pytest.mark.parametrize("ratio", [0.3, 0.5, 0.78, 1.0])
def test_constrained_eigenproblem_matches_contact_characteristic_equation(cfg, ratio):
    """Eigen-analysis of the simulator's constrained system (its own constraint row)."""
    model = rigid_model(cfg)
    x_c = ratio * cfg.length_m
    start, weights, _ = model.constraint(x_c)
    g = np.zeros(model.n)
    g[start : start + weights.size] = weights
    Z = linalg.null_space(g[None, :])
    K, M = dense(model.K_ab), dense(model.M_ab)
    w1 = lowest_frequencies(Z.T @ K @ Z, Z.T @ M @ Z, 1)[0]
    reference = contact_frequencies(cfg, x_c, 1)[0]
    assert w1 == pytest.approx(reference, rel=5e-3)
    # the frequencies of docs/theory.md §3, as a sanity check of the reference itself
    expected = {0.3: 116.3, 0.5: None, 0.78: 427.4, 1.0: 299.1}[ratio]
    if expected is not None:
        assert w1 == pytest.approx(expected, rel=2e-3)


@pytest.mark.parametrize("x_c", [0.1, 0.2013, 0.2987])
def test_contact_off_node_uses_shape_functions(cfg, x_c):
    """A pin between nodes gives the same frequency as the closed form (not the nearest node)."""
    model = rigid_model(cfg, 30)  # h = 10 mm, so 0.2013 is 1.3 mm from a node
    start, weights, _ = model.constraint(x_c)
    g = np.zeros(model.n)
    g[start : start + weights.size] = weights
    Z = linalg.null_space(g[None, :])
    K, M = dense(model.K_ab), dense(model.M_ab)
    w1 = lowest_frequencies(Z.T @ K @ Z, Z.T @ M @ Z, 1)[0]
    assert w1 == pytest.approx(contact_frequencies(cfg, x_c, 1)[0], rel=1e-3)


def fitted_order(n_elements, errors) -> float:
    slope, _ = np.polyfit(np.log(1.0 / np.asarray(n_elements, float)), np.log(errors), 1)
    return float(slope)


def gravity_statics(cfg, n: int):
    mesh = build_mesh(n, cfg.length_m, cfg.flexural_rigidity_nm2, cfg.linear_density_kg_m)
    q = cfg.linear_density_kg_m * cfg.environment.gravity_m_s2
    u = np.zeros(mesh.n_dofs)
    u[2:] = linalg.solveh_banded(_band(mesh.stiffness[2:, 2:]), -q * mesh.unit_load[2:])
    return mesh, u, q


def _band(A: np.ndarray, kd: int = 3) -> np.ndarray:
    n = A.shape[0]
    ab = np.zeros((kd + 1, n))
    for k in range(kd + 1):
        ab[kd - k, k:] = np.diagonal(A, k)
    return ab


def test_static_convergence_orders(cfg):
    """Tip deflection: exact at the nodes (Tong); clamp moment O(h²); L2 deflection O(h⁴)."""
    L, EI = cfg.length_m, cfg.flexural_rigidity_nm2
    tip_err, moment_err, l2_err = [], [], []
    for n in MESHES:
        mesh, u, q = gravity_statics(cfg, n)
        tip_err.append(abs(u[-2] / (-q * L**4 / (8 * EI)) - 1))
        moment_err.append(abs(mesh.moment_row(0.0) @ u / (-q * L**2 / 2) - 1))
        x = np.linspace(0, L, 3001)
        w = np.array([mesh.displacement_row(xi) @ u for xi in x])
        exact = -q * (x**4 - 4 * L * x**3 + 6 * L**2 * x**2) / (24 * EI)
        l2_err.append(math.sqrt(np.trapezoid((w - exact) ** 2, x) / np.trapezoid(exact**2, x)))
    # nodal values of Hermite elements with consistent loads are exact: only round-off,
    # which grows with cond(K) ∝ N⁴ (≈ 2e-8 at 240 elements in float64)
    assert max(tip_err) < 1e-7
    assert 1.95 < fitted_order(MESHES, moment_err) < 2.05
    # the L2 error meets that round-off floor at 120 elements: fit on 15/30/60
    assert 3.8 < fitted_order(MESHES[:3], l2_err[:3]) < 4.2
    assert max(l2_err[3:]) < 1e-7


def test_frequency_convergence_order(cfg):
    """Consistent-mass Hermite elements: ω error O(h⁴) until the eigen-solver's round-off."""
    scale = math.sqrt(cfg.flexural_rigidity_nm2 / cfg.linear_density_kg_m)
    exact = np.array([(r / cfg.length_m) ** 2 * scale for r in cantilever_roots()])
    errors = np.array([mode_errors(cfg, n, exact) for n in MESHES])
    # ω1 reaches the float64 floor (~1e-10, cond(K) ∝ N⁴) at 120 elements, ω2 at 240
    assert 3.8 < fitted_order(MESHES[:3], errors[:3, 0]) < 4.2
    assert 3.8 < fitted_order(MESHES[:4], errors[:4, 1]) < 4.2
    assert np.all(errors[3:, 0] < 1e-9)
    assert np.all(errors[:, 1] < 1e-5)


def mode_errors(cfg, n: int, exact: np.ndarray) -> np.ndarray:
    """|ω/ω_exact − 1| of the first two modes, ω² as a Rayleigh quotient of element sums."""
    from beaksense.sim.fem import element_mass, element_stiffness

    mesh = build_mesh(n, cfg.length_m, cfg.flexural_rigidity_nm2, cfg.linear_density_kg_m)
    size = mesh.n_dofs - 2
    _, vecs = linalg.eigh(
        mesh.mass[2:, 2:], mesh.stiffness[2:, 2:], subset_by_index=[size - 2, size - 1]
    )
    h = mesh.element_length_m
    ke = element_stiffness(h, cfg.flexural_rigidity_nm2)
    me = element_mass(h, cfg.linear_density_kg_m)
    out = []
    for k, vec in enumerate(vecs[:, ::-1].T):
        u = np.concatenate([[0.0, 0.0], vec])
        blocks = [u[2 * e : 2 * e + 4] for e in range(n)]
        strain = sum(b @ ke @ b for b in blocks)  # positive terms: no cancellation
        kinetic = sum(b @ me @ b for b in blocks)
        out.append(abs(math.sqrt(strain / kinetic) / exact[k] - 1))
    return np.array(out)


def test_fewer_than_four_elements_is_an_error(cfg):
    with pytest.raises(SimulationError, match="at least 4"):
        build_mesh(3, cfg.length_m, 1.0, 1.0)
    with pytest.raises(ValueError, match="at least 4"):
        BeakModel(cfg, SimulationParams(n_elements=2))


def test_four_elements_run(cfg):
    model = BeakModel(cfg, SimulationParams(n_elements=4))
    assert model.n == 2 * 4 + 1
