"""The banded LAPACK/BLAS routines of the simulator (``scipy.linalg``'s wrappers).

Each routine is checked against dense NumPy products of the same matrices, within the
standard round-off bounds of the algorithm (Higham, *Accuracy and Stability of Numerical
Algorithms*, ch. 3 and 10): the Cholesky factor of a band matrix of half-bandwidth kd
satisfies Uᵀ U = A + ΔA with |ΔA| ≤ γ_{kd+2} |Uᵀ| |U|, a solve with it
(A + ΔA) x̂ = b with |ΔA| ≤ γ_{3kd+4} |Uᵀ| |U|, and a banded product errs by at most
γ_{kd+3} (|α| |A| |x| + |β| |y|) per entry. The residuals are computed with a dense
product whose own error (γ_{2kd+2} |A| |x̂|) is added to the bound.
"""

from __future__ import annotations

import numpy as np
import pytest

from beaksense.config import SensorConfig
from beaksense.errors import SimulationError
from beaksense.sim.banded import LAPACK_PROVIDERS, get_lapack
from beaksense.sim.integrator import IntegratorParams, KernelInputs, run_kernel
from beaksense.sim.servo import ServoParams
from beaksense.sim.simulator import BeakModel, SimulationParams
from tests.roundoff import gamma

CFG = SensorConfig()


def dense(ab: np.ndarray) -> np.ndarray:
    """The symmetric matrix of an upper banded storage."""
    kd, n = ab.shape[0] - 1, ab.shape[1]
    A = np.zeros((n, n))
    for k in range(kd + 1):
        A += np.diag(ab[kd - k, k:], k)
        if k:
            A += np.diag(ab[kd - k, k:], -k)
    return A


def upper_factor(factor: np.ndarray) -> np.ndarray:
    """The dense upper-triangular U of a factor in upper banded storage."""
    kd, n = factor.shape[0] - 1, factor.shape[1]
    U = np.zeros((n, n))
    for k in range(kd + 1):
        U += np.diag(factor[kd - k, k:], k)
    return U


def model(rigid: bool, lapack: str = "auto", n_elements: int = 120) -> BeakModel:
    params = SimulationParams(
        n_elements=n_elements,
        servo=ServoParams(rigid=rigid),
        integrator=IntegratorParams(kernel="python", lapack=lapack),
    )
    return BeakModel(CFG, params)


def assert_solves(A: np.ndarray, U: np.ndarray, x: np.ndarray, b: np.ndarray, kd: int) -> None:
    """x solves A x = b with the backward error of a banded Cholesky solve (entrywise)."""
    absolute = np.abs(A) @ np.abs(x)
    bound = gamma(3 * kd + 4) * (np.abs(U.T) @ np.abs(U) @ np.abs(x)) + gamma(2 * kd + 2) * absolute
    residual = np.abs(A @ x - b)
    assert np.all(residual <= bound), float(np.max(residual / bound))
    # not vacuous: the bound is far below the size of the terms
    assert np.max(bound / absolute) < 1e-13


@pytest.mark.parametrize("rigid", [True, False], ids=["rigid", "compliant"])
def test_the_routines_solve_and_multiply_the_beam_matrices(rigid):
    routines = get_lapack("scipy")
    m = model(rigid)
    kd = m.K_ab.shape[0] - 1
    rng = np.random.default_rng(3)
    b = rng.standard_normal(m.n)
    # K and M (static states, initial accelerations): factor and solve in one call
    for ab in (m.K_ab, m.M_ab):
        A = dense(ab)
        factor, info = routines.cholesky(ab)
        assert info == 0
        assert_solves(A, upper_factor(factor), routines.solveh(ab, b), b, kd)
    # the iteration matrix S, factorised once by the operators: S = Uᵀ U to round-off
    ops = m.ops
    U = upper_factor(ops.iteration_factor)
    am, af = ops.coeffs.alpha_m, ops.coeffs.alpha_f
    bb, g, h = ops.coeffs.beta, ops.coeffs.gamma, ops.h
    from beaksense.sim.integrator import damping_banded

    C = damping_banded(
        ops.stiffness_ab, ops.beta_rayleigh, ops.stiffness_extra0, ops.damping_extra0
    )
    S = dense((1 - am) * ops.mass_ab + (1 - af) * (g * h * C + bb * h * h * ops.stiffness_ab))
    UtU = np.abs(U.T) @ np.abs(U)
    assert np.all(np.abs(U.T @ U - S) <= gamma(kd + 2) * UtU + gamma(kd + 1) * UtU)
    x = routines.cho_solve(ops.iteration_factor, b)
    assert_solves(S, U, x, b, kd)
    # several right-hand sides at once (one per row) = one at a time
    B = rng.standard_normal((3, m.n))
    X = routines.cho_solve(ops.iteration_factor, B)
    for row in range(3):
        np.testing.assert_array_equal(X[row], routines.cho_solve(ops.iteration_factor, B[row]))
    # the bound solve (the kernel's step) is the same routine on a fixed vector, in place
    r = b.copy()
    routines.bind_solve(ops.iteration_factor, r)()
    np.testing.assert_array_equal(r, x)
    # the bound product y ← α K x + β y against the dense product
    K = dense(m.K_ab)
    xv, y = rng.standard_normal(m.n), rng.standard_normal(m.n)
    expected = -0.7 * (K @ xv) + 0.5 * y
    size = 0.7 * (np.abs(K) @ np.abs(xv)) + 0.5 * np.abs(y)
    routines.bind_sbmv(m.K_ab, xv, y, -0.7, 0.5)()
    assert np.all(np.abs(y - expected) <= (gamma(kd + 3) + gamma(2 * kd + 3)) * size)


def test_both_names_give_scipys_routines():
    assert LAPACK_PROVIDERS == ("auto", "scipy")
    assert get_lapack("auto") is get_lapack("scipy")
    assert get_lapack().name == "scipy"
    assert model(True, "auto", n_elements=8).ops.lapack == "scipy"


def test_bad_names_and_bad_matrices_are_refused():
    with pytest.raises(SimulationError, match="LAPACK provider 'mkl' must be one of auto, scipy"):
        get_lapack("mkl")
    with pytest.raises(SimulationError, match=r"IntegratorParams\.lapack = 'mkl'"):
        IntegratorParams(lapack="mkl")
    # the former ctypes provider: a clear error saying where the routines come from now
    with pytest.raises(SimulationError, match=r"'numpy' provider.*was removed.*scipy\.linalg"):
        get_lapack("numpy")
    with pytest.raises(SimulationError, match=r"IntegratorParams\.lapack = 'numpy'.*removed"):
        IntegratorParams(lapack="numpy")
    routines = get_lapack()
    indefinite = np.array([[0.0, 1.0], [1.0, -1.0]])  # upper banded, kd = 1: [[-1, 1], [1, 0]]
    with pytest.raises(SimulationError, match="not positive definite"):
        routines.solveh(indefinite, np.ones(2))
    factor, info = routines.cholesky(np.array([[0.0, 1.0], [4.0, 4.0]]))
    assert info == 0
    with pytest.raises(SimulationError, match="contiguous float64 vector of 2"):
        routines.bind_solve(factor, np.ones(4)[::2])
    with pytest.raises(SimulationError, match="contiguous float64 vector of 2"):
        routines.bind_sbmv(np.ones((2, 2)), np.ones(2), np.ones(3), 1.0, 0.0)
    with pytest.raises(SimulationError, match=r"right-hand side of shape \(3,\)"):
        routines.cho_solve(factor, np.ones(3))


def test_repeated_runs_reuse_the_work_arrays_without_carrying_state():
    # closed loop calls the kernel once per sample period on the same operators: the bound
    # work arrays are kept with them, never pickled, and a busy set is never shared
    import pickle

    from beaksense.sim.integrator import _Workspace

    m = model(False, "auto", n_elements=8)
    rng = np.random.default_rng(2)
    q0, v0, a0 = (rng.standard_normal(m.n) * s for s in (1e-3, 1e-2, 1.0))
    hub = (0.3, CFG.environment.gravity_m_s2, m.first_moment_kg)
    inputs = KernelInputs(None, m.load, rng.standard_normal((12, 2)) * 1e-3, hub)
    probe = rng.standard_normal((2, m.n))

    def run(ops):
        return run_kernel(ops, inputs, q0, v0, a0, 12, 3, probe, None, True, kernel="python")

    first = run(m.ops)
    ws = m.ops._workspace
    assert ws is not None and not ws.lock.locked()
    again = run(m.ops)
    assert m.ops._workspace is ws
    np.testing.assert_array_equal(first.probes, again.probes)
    np.testing.assert_array_equal(first.states[0], again.states[0])
    restored = pickle.loads(pickle.dumps(m.ops))
    assert restored._workspace is None
    np.testing.assert_array_equal(run(restored).probes, first.probes)
    busy = _Workspace.acquire(m.ops)
    try:
        other = _Workspace.acquire(m.ops)
        assert other is not busy
        other.lock.release()
        np.testing.assert_array_equal(run(m.ops).probes, first.probes)
    finally:
        busy.lock.release()
