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
from beaksense.sim.integrator import IntegratorParams, KernelInputs, run_kernel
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


def relative(a, b) -> float:
    """max |a − b| / max |b|."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def random_run(lapack: str, rigid: bool, seed: int):
    """The pure kernel on random states and inputs (no cancellation: round-off stays at
    the level of one step), with a surface that engages, holds and releases the contact."""
    m = model(rigid, lapack)
    rng = np.random.default_rng(seed)
    n, n_steps, substeps = m.n, 60, 4
    q0, v0, a0 = (rng.standard_normal(n) * s for s in (1e-3, 1e-2, 1.0))
    head = rng.standard_normal((n_steps, 2)) * 1e-3
    if rigid:
        inputs = KernelInputs(rng.uniform(-9.8, 9.8, n_steps), m.load, head)
    else:  # the free hub: implicit gravity fixed point every step
        hub = (math.radians(45.0), CFG.environment.gravity_m_s2, m.first_moment_kg)
        inputs = KernelInputs(None, m.load, head, hub)
    probe = rng.standard_normal((4, n))
    start, weights, _ = m.constraint(0.6 * CFG.length_m)
    gap0 = float(q0[start : start + weights.size] @ weights)
    bump = 2e-3 * np.sin(np.linspace(0.0, math.pi, n_steps)) ** 2
    constraint = (start, weights, gap0 - 5e-4 + bump, gap0 - 5e-4)
    return run_kernel(
        m.ops, inputs, q0, v0, a0, n_steps, substeps, probe, constraint, True, kernel="python"
    )


@needs_numpy_openblas
@pytest.mark.parametrize("rigid", [True, False], ids=["rigid", "compliant"])
def test_numpy_step_equals_the_scipy_banded_lapack_one(rigid):
    a, b = (random_run(lapack, rigid, seed=7) for lapack in ("numpy", "scipy"))
    for x, y in ((a.probes, b.probes), (a.states[0], b.states[0]), (a.states[1], b.states[1])):
        assert relative(x, y) <= 1e-12
    assert relative(a.contact_force_n, b.contact_force_n) <= 1e-12
    np.testing.assert_array_equal(a.contact_fraction, b.contact_fraction)
    # not vacuous: the contact engaged, pushed and released
    assert np.max(b.contact_force_n) > 0.0 and b.contact_fraction[-1] == 0.0
    assert np.any(b.contact_fraction > 0.0)


@needs_numpy_openblas
@pytest.mark.parametrize("rigid", [True, False], ids=["rigid", "compliant"])
def test_whole_grasps_agree_between_the_providers(rigid):
    # approach, impact, hold at the default 120 elements. Over a whole grasp round-off is
    # amplified by the beam's conditioning (cond K ≈ 8e10): two summation orders differ by
    # ≈ 1e-7 in the moments (docs/simulator.md); the same BLAS kernels agree exactly.
    man = GraspManoeuvre(open_angle_rad=math.radians(14.0), hold_s=0.3)
    runs = {}
    for lapack in ("numpy", "scipy"):
        m = model(rigid, lapack)
        assert m.ops.lapack == lapack
        runs[lapack] = simulate_grasp(CFG, 0.2, math.radians(3.0), model=m, manoeuvre=man)
    a, b = runs["numpy"], runs["scipy"]
    assert b.final_force_n > 0.01  # a real grasp, held
    for name in ("gamma1", "gamma2"):
        assert relative(getattr(a.recording, name), getattr(b.recording, name)) <= 1e-6
    for name in ("true_force_n", "theta_hub", "true_tip_deflection_m"):
        assert relative(a.recording.extras[name], b.recording.extras[name]) <= 1e-6
    assert a.first_contact_time_s == pytest.approx(b.first_contact_time_s, rel=1e-9)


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


def test_numpys_openblas_is_used_when_numpy_ships_it():
    # a NumPy wheel built on scipy-openblas64 must give the "numpy" provider (its
    # self-check passing), else a broken binding would only show as skipped tests here
    lapack = np.__config__.CONFIG["Build Dependencies"]["lapack"]
    if lapack.get("name") != "scipy-openblas" or "USE64BITINT" not in str(
        lapack.get("openblas configuration", "")
    ):
        pytest.skip(f"NumPy is built on {lapack.get('name')}, not scipy-openblas64")
    assert numpy_openblas() is not None
    assert get_lapack().name == "numpy"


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
