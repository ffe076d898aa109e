"""The banded LAPACK/BLAS routines of the simulator, from NumPy's own OpenBLAS or SciPy.

The ``"numpy"`` provider (ctypes into the OpenBLAS that NumPy's wheel ships) keeps SciPy
out of ``beaksense simulate``; it must give the same simulations as ``scipy.linalg``'s
banded LAPACK to round-off, and both must actually solve the systems (checked against
dense products, not against each other only).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from beaksense.config import SensorConfig
from beaksense.errors import SimulationError
from beaksense.sim import banded
from beaksense.sim.banded import get_lapack, numpy_openblas
from beaksense.sim.integrator import IntegratorParams
from beaksense.sim.scenarios import GraspManoeuvre, simulate_grasp
from beaksense.sim.servo import ServoParams
from beaksense.sim.simulator import BeakModel, SimulationParams

CFG = SensorConfig()
needs_numpy_openblas = pytest.mark.skipif(
    numpy_openblas() is None, reason="this NumPy ships no ILP64 OpenBLAS"
)


def dense(ab: np.ndarray) -> np.ndarray:
    """The symmetric matrix of an upper banded storage."""
    kd, n = ab.shape[0] - 1, ab.shape[1]
    A = np.zeros((n, n))
    for k in range(kd + 1):
        A += np.diag(ab[kd - k, k:], k)
        if k:
            A += np.diag(ab[kd - k, k:], -k)
    return A


def model(rigid: bool, lapack: str, n_elements: int = 120) -> BeakModel:
    params = SimulationParams(
        n_elements=n_elements,
        servo=ServoParams(rigid=rigid),
        integrator=IntegratorParams(kernel="python", lapack=lapack),
    )
    return BeakModel(CFG, params)


@needs_numpy_openblas
@pytest.mark.parametrize("rigid", [True, False], ids=["rigid", "compliant"])
def test_numpy_step_equals_the_scipy_banded_lapack_one(rigid):
    # whole grasps (approach, impact, hold; the compliant hub adds the implicit gravity
    # fixed point) with the pure kernel, at the default 120 elements
    man = GraspManoeuvre(open_angle_rad=math.radians(14.0), hold_s=0.3)
    runs = {}
    for lapack in ("numpy", "scipy"):
        m = model(rigid, lapack)
        assert m.ops.lapack == lapack
        runs[lapack] = simulate_grasp(CFG, 0.2, math.radians(3.0), model=m, manoeuvre=man)
    a, b = runs["numpy"], runs["scipy"]
    assert b.final_force_n > 0.01  # a real grasp, held
    for name in ("gamma1", "gamma2", "theta_m"):
        x, y = getattr(a.recording, name), getattr(b.recording, name)
        assert np.max(np.abs(x - y)) <= 1e-12 * np.max(np.abs(y)), name
    for name in ("true_force_n", "theta_hub", "true_tip_deflection_m", "true_contact"):
        x, y = a.recording.extras[name], b.recording.extras[name]
        assert np.max(np.abs(x - y)) <= 1e-12 * np.max(np.abs(y)), name
    assert a.first_contact_time_s == pytest.approx(b.first_contact_time_s, rel=1e-12)


@pytest.mark.parametrize("provider", ["numpy", "scipy"])
def test_the_routines_solve_and_multiply_the_beam_matrices(provider):
    if provider == "numpy" and numpy_openblas() is None:
        pytest.skip("this NumPy ships no ILP64 OpenBLAS")
    routines = get_lapack(provider)
    m = model(False, provider)
    K = dense(m.K_ab)
    rng = np.random.default_rng(3)
    b = rng.standard_normal(m.n)
    # backward error of the Cholesky solves (K is ill-conditioned: the forward error is not
    # the test; the residual is)
    for ab in (m.K_ab, m.M_ab):
        A = dense(ab)
        x = routines.solveh(ab, b)
        residual = np.max(np.abs(A @ x - b)) / (np.max(np.abs(A)) * np.max(np.abs(x)))
        assert residual < 1e-13
    # S = Uᵀ U with the stored factor
    U = np.triu(dense(m.ops.iteration_factor))
    S = U.T @ U
    x = routines.cho_solve(m.ops.iteration_factor, b)
    assert np.max(np.abs(S @ x - b)) < 1e-12 * np.max(np.abs(S)) * np.max(np.abs(x))
    # the bound product y ← α K x + β y against the dense product
    xv, y = rng.standard_normal(m.n), rng.standard_normal(m.n)
    expected = -0.7 * (K @ xv) + 0.5 * y
    routines.bind_sbmv(m.K_ab, xv, y, -0.7, 0.5)()
    assert np.max(np.abs(y - expected)) < 1e-13 * np.max(np.abs(expected))


@needs_numpy_openblas
def test_both_providers_factorise_alike():
    a, b = model(True, "numpy"), model(True, "scipy")
    fa, fb = a.ops.iteration_factor, b.ops.iteration_factor
    assert np.max(np.abs(fa - fb)) <= 1e-14 * np.max(np.abs(fb))


def test_without_numpys_openblas_auto_falls_back_to_scipy(monkeypatch):
    monkeypatch.setattr(banded, "numpy_openblas", lambda: None)
    assert get_lapack("auto").name == "scipy"
    assert model(True, "auto", n_elements=8).ops.lapack == "scipy"
    with pytest.raises(SimulationError, match="'numpy' is unavailable"):
        get_lapack("numpy")


def test_bad_names_and_bad_matrices_are_refused():
    with pytest.raises(SimulationError, match="LAPACK provider 'mkl'"):
        get_lapack("mkl")
    with pytest.raises(SimulationError, match=r"IntegratorParams\.lapack = 'mkl'"):
        IntegratorParams(lapack="mkl")
    indefinite = np.array([[0.0, 1.0], [1.0, -1.0]])  # upper banded, kd = 1: [[-1, 1], [1, 0]]
    for provider in ("numpy", "scipy"):
        if provider == "numpy" and numpy_openblas() is None:
            continue
        routines = get_lapack(provider)
        with pytest.raises(SimulationError, match="not positive definite"):
            routines.solveh(indefinite, np.ones(2))
        factor, info = routines.cholesky(np.array([[0.0, 1.0], [4.0, 4.0]]))
        assert info == 0
        with pytest.raises(SimulationError, match="contiguous float64 vector of 2"):
            routines.bind_solve(factor, np.ones(4)[::2])
