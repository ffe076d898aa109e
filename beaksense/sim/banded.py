"""Banded symmetric positive-definite linear algebra for the FE simulator.

The linear beam's matrices (stiffness K, mass M, the iteration matrix S of the time
stepping) are symmetric, positive definite and banded (half-bandwidth 3 for Hermite
elements). The simulator needs three operations on them, LAPACK/BLAS routines:

* ``dpbtrf``: the banded Cholesky factor S = Uᵀ U (once per model);
* ``dpbtrs``: a solve with that factor (every step of the pure kernel);
* ``dsbmv``: the banded product y ← α A x + β y (twice per step).

Two providers of the same routines, chosen once per process (``"auto"``):

``"numpy"``
    The OpenBLAS library that NumPy's own wheels ship (``scipy-openblas64``, 64-bit
    integers), called through :mod:`ctypes`. Importing it costs nothing beyond NumPy,
    which is why ``beaksense simulate`` uses it: SciPy's ``scipy.linalg`` adds about
    0.17 s to every start (most of it SciPy's array-API layer, which imports
    ``numpy.testing`` and ``numpy.f2py``). It is found only when NumPy was built against
    that library (the PyPI wheels for Linux, Windows and Intel macOS), and used only
    after a self-check on a small system against :func:`numpy.linalg.solve`.
``"scipy"``
    ``scipy.linalg.blas`` / ``scipy.linalg.lapack``: always available, used when NumPy's
    library cannot be found (a NumPy built on MKL, Accelerate or a system BLAS).

Both call the same reference algorithms (LAPACK ``dpbtrf``/``dpbtrs``, BLAS ``dsbmv``);
their results agree to round-off (``tests/test_sim_banded.py``: one step to 1e-12
relative). A dense alternative with NumPy alone (the explicit inverse of S computed once,
then one dense product per step) was measured and rejected
(``benchmarks/bench_sim.py``): it differs from the banded Cholesky solve by 4.9e-12
relative at 120 elements and 6e-11 at 240 (the iteration matrix's condition number is 9e8
and 1.4e10), and its O(n²) product is 2–4× slower than ``dpbtrs`` at 240 elements.

The kernel-level calls are *bound*: :meth:`BandedLapack.bind_sbmv` and
:meth:`BandedLapack.bind_solve` take the matrix and fixed work vectors once and return a
call without arguments, so that the per-step cost is the routine itself.
"""

from __future__ import annotations

import ctypes
import functools
import os
from collections.abc import Callable
from glob import glob
from typing import TYPE_CHECKING

import numpy as np

from beaksense.errors import SimulationError

if TYPE_CHECKING:
    from numpy.typing import NDArray

#: Names accepted by :func:`get_lapack`.
LAPACK_PROVIDERS = ("auto", "numpy", "scipy")

_COL_MAJOR = 102  # CBLAS / LAPACKE layout and triangle codes
_UPPER = 121
# constant arguments of the ctypes calls, shared (they are passed by value)
_LAYOUT_ARG = ctypes.c_int(_COL_MAJOR)
_UPPER_ARG = ctypes.c_int(_UPPER)
_UPPER_CHAR_ARG = ctypes.c_char(b"U")
_ONE_ARG = ctypes.c_int64(1)


def _check_vector(x: NDArray[np.float64], n: int, what: str) -> None:
    """Refuse a work vector the bound calls cannot write in place."""
    if (
        x.dtype != np.float64
        or x.ndim != 1
        or x.size != n
        or not x.flags.c_contiguous
        or not x.flags.writeable
    ):
        raise SimulationError(f"{what}: a writable contiguous float64 vector of {n} is needed")


def _right_hand_sides(b: NDArray[np.float64], n: int) -> NDArray[np.float64]:
    """A C-ordered float64 copy of ``b``, shape (n,) or (k, n), checked."""
    x = np.array(b, dtype=np.float64, order="C", copy=True)
    if x.ndim not in (1, 2) or x.shape[-1] != n:
        raise SimulationError(f"right-hand side of shape {x.shape}: (n,) or (k, n), n = {n}")
    return x


class BandedLapack:
    """The three banded routines from one provider (see the module docstring).

    Matrices are in LAPACK upper banded storage, ``ab[kd + i − j, j] = A[i, j]``, shape
    (kd + 1, n); vectors are float64 of length n.
    """

    name = "abstract"

    def cholesky(self, ab: NDArray[np.float64]) -> tuple[NDArray[np.float64], int]:
        """(upper banded Cholesky factor U of A = Uᵀ U, LAPACK ``info``) (``dpbtrf``)."""
        raise NotImplementedError

    def bind_solve(
        self, factor: NDArray[np.float64], b: NDArray[np.float64]
    ) -> Callable[[], object]:
        """A call that overwrites ``b`` with A⁻¹ b (``dpbtrs`` with ``factor``)."""
        raise NotImplementedError

    def bind_sbmv(
        self,
        ab: NDArray[np.float64],
        x: NDArray[np.float64],
        y: NDArray[np.float64],
        alpha: float,
        beta: float,
    ) -> Callable[[], object]:
        """A call that overwrites ``y`` with α A x + β y (``dsbmv``); x, y fixed vectors."""
        raise NotImplementedError

    def cho_solve(self, factor: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
        """A⁻¹ b with the factor of :meth:`cholesky` (new array), in one ``dpbtrs`` call.

        ``b`` has shape (n,), or (k, n) for k right-hand sides (one per row).
        """
        raise NotImplementedError

    def solveh(self, ab: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
        """A⁻¹ b for a banded SPD A (``dpbtrf`` + ``dpbtrs``, as LAPACK ``dpbsv``).

        Raises
        ------
        SimulationError
            A is not positive definite.
        """
        factor, info = self.cholesky(ab)
        if info != 0:
            raise SimulationError(f"banded matrix is not positive definite (dpbtrf info={info})")
        return self.cho_solve(factor, b)


class _ScipyLapack(BandedLapack):
    """``scipy.linalg.blas`` / ``scipy.linalg.lapack`` (imported on first use)."""

    name = "scipy"

    def __init__(self) -> None:
        from scipy.linalg import blas, lapack

        self._dsbmv = blas.dsbmv
        self._dpbtrf, self._dpbtrs = lapack.dpbtrf, lapack.dpbtrs

    def cholesky(self, ab: NDArray[np.float64]) -> tuple[NDArray[np.float64], int]:
        factor, info = self._dpbtrf(np.asfortranarray(ab, dtype=np.float64))
        return factor, int(info)

    def bind_solve(
        self, factor: NDArray[np.float64], b: NDArray[np.float64]
    ) -> Callable[[], object]:
        _check_vector(b, factor.shape[1], "solve vector")
        dpbtrs, ff = self._dpbtrs, np.asfortranarray(factor)

        def solve() -> None:
            b[...] = dpbtrs(ff, b, overwrite_b=1)[0]

        return solve

    def cho_solve(self, factor: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
        x = _right_hand_sides(b, factor.shape[1])
        out, info = self._dpbtrs(np.asfortranarray(factor), x.T, overwrite_b=1)
        if info != 0:  # pragma: no cover - LAPACK argument error
            raise SimulationError(f"dpbtrs failed (info={info})")
        return np.ascontiguousarray(out.T)

    def bind_sbmv(
        self,
        ab: NDArray[np.float64],
        x: NDArray[np.float64],
        y: NDArray[np.float64],
        alpha: float,
        beta: float,
    ) -> Callable[[], object]:
        n, kd = ab.shape[1], ab.shape[0] - 1
        _check_vector(x, n, "product input")
        _check_vector(y, n, "product output")
        dsbmv, af = self._dsbmv, np.asfortranarray(ab, dtype=np.float64)
        alpha, beta = float(alpha), float(beta)

        def sbmv() -> None:
            y[...] = dsbmv(kd, alpha, af, x, beta=beta, y=y, overwrite_y=1)

        return sbmv


class _NumpyOpenblas(BandedLapack):
    """NumPy's bundled OpenBLAS (ILP64) through :mod:`ctypes`."""

    name = "numpy"

    def __init__(self, library: ctypes.CDLL, prefix: str) -> None:
        def fn(name: str, restype: type | None) -> ctypes._CFuncPtr:
            f = getattr(library, prefix + name)
            f.restype = restype
            return f

        self._sbmv = fn("cblas_dsbmv64_", None)
        self._pbtrf = fn("LAPACKE_dpbtrf_work64_", ctypes.c_int64)
        self._pbtrs = fn("LAPACKE_dpbtrs_work64_", ctypes.c_int64)

    def cholesky(self, ab: NDArray[np.float64]) -> tuple[NDArray[np.float64], int]:
        factor = np.array(ab, dtype=np.float64, order="F", copy=True)
        kd1, n = factor.shape
        i64 = ctypes.c_int64
        info = self._pbtrf(
            _LAYOUT_ARG,
            _UPPER_CHAR_ARG,
            i64(n),
            i64(kd1 - 1),
            ctypes.c_void_p(factor.ctypes.data),
            i64(kd1),
        )
        return factor, int(info)

    def bind_solve(
        self, factor: NDArray[np.float64], b: NDArray[np.float64]
    ) -> Callable[[], object]:
        kd1, n = factor.shape
        _check_vector(b, n, "solve vector")
        ff = np.asfortranarray(factor, dtype=np.float64)
        i64 = ctypes.c_int64
        call = functools.partial(
            self._pbtrs,
            _LAYOUT_ARG,
            _UPPER_CHAR_ARG,
            i64(n),
            i64(kd1 - 1),
            _ONE_ARG,
            ctypes.c_void_p(ff.ctypes.data),
            i64(kd1),
            ctypes.c_void_p(b.ctypes.data),
            i64(n),
        )
        call.keep_alive = (ff, b)  # the pointers above stay valid while the call lives
        return call

    def cho_solve(self, factor: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
        kd1, n = factor.shape
        x = _right_hand_sides(b, n)  # rows of a C array = columns of a Fortran one
        ff = np.asfortranarray(factor, dtype=np.float64)
        i64 = ctypes.c_int64
        info = self._pbtrs(
            _LAYOUT_ARG,
            _UPPER_CHAR_ARG,
            i64(n),
            i64(kd1 - 1),
            i64(1 if x.ndim == 1 else x.shape[0]),
            ctypes.c_void_p(ff.ctypes.data),
            i64(kd1),
            ctypes.c_void_p(x.ctypes.data),
            i64(n),
        )
        if info != 0:  # pragma: no cover - LAPACK argument error
            raise SimulationError(f"dpbtrs failed (info={info})")
        return x

    def bind_sbmv(
        self,
        ab: NDArray[np.float64],
        x: NDArray[np.float64],
        y: NDArray[np.float64],
        alpha: float,
        beta: float,
    ) -> Callable[[], object]:
        kd1, n = ab.shape
        _check_vector(x, n, "product input")
        _check_vector(y, n, "product output")
        af = np.asfortranarray(ab, dtype=np.float64)
        i64, dbl, ptr = ctypes.c_int64, ctypes.c_double, ctypes.c_void_p
        call = functools.partial(
            self._sbmv,
            _LAYOUT_ARG,
            _UPPER_ARG,
            i64(n),
            i64(kd1 - 1),
            dbl(alpha),
            ptr(af.ctypes.data),
            i64(kd1),
            ptr(x.ctypes.data),
            _ONE_ARG,
            dbl(beta),
            ptr(y.ctypes.data),
            _ONE_ARG,
        )
        call.keep_alive = (af, x, y)
        return call


def _numpy_library_candidates() -> list[str]:
    """Paths of the ILP64 OpenBLAS shipped inside NumPy's wheel, if any."""
    root = os.path.dirname(os.path.abspath(np.__file__))
    folders = [os.path.join(root, os.pardir, "numpy.libs"), os.path.join(root, ".dylibs")]
    found: list[str] = []
    for folder in folders:
        for pattern in ("*openblas64*.so*", "*openblas64*.dylib", "*openblas64*.dll"):
            found += sorted(glob(os.path.join(folder, pattern)))
    return found


def _self_check(lapack: BandedLapack) -> bool:
    """The provider factorises, solves and multiplies a small SPD band matrix right."""
    n, kd = 9, 3
    A = np.zeros((n, n))
    for i in range(n):
        for j in range(max(0, i - kd), min(n, i + kd + 1)):
            A[i, j] = 1.0 / (1 + abs(i - j)) + (4.0 + i if i == j else 0.0) + 0.01 * (i + j)
    ab = np.zeros((kd + 1, n))
    for j in range(n):
        for i in range(max(0, j - kd), j + 1):
            ab[kd + i - j, j] = A[i, j]
    b = np.arange(1.0, n + 1.0)
    factor, info = lapack.cholesky(ab)
    if info != 0:
        return False
    x = lapack.cho_solve(factor, b)
    y = np.ones(n)
    lapack.bind_sbmv(ab, b.copy(), y, 2.0, 0.5)()
    ok_solve = np.allclose(x, np.linalg.solve(A, b), rtol=1e-12, atol=0.0)
    ok_sbmv = np.allclose(y, 2.0 * A @ b + 0.5, rtol=1e-12, atol=0.0)
    return bool(ok_solve and ok_sbmv)


@functools.cache
def numpy_openblas() -> BandedLapack | None:
    """The ``"numpy"`` provider, or None when NumPy ships no usable ILP64 OpenBLAS."""
    for path in _numpy_library_candidates():
        try:
            library = ctypes.CDLL(path)
        except OSError:
            continue
        for prefix in ("scipy_", ""):  # NumPy ≥ 2 (scipy-openblas64), NumPy 1.26 (openblas64_)
            try:
                candidate = _NumpyOpenblas(library, prefix)
            except AttributeError:
                continue
            if _self_check(candidate):
                return candidate
    return None


@functools.cache
def _scipy_lapack() -> BandedLapack:
    return _ScipyLapack()


def get_lapack(provider: str = "auto") -> BandedLapack:
    """The banded routines of ``provider`` (``"auto"``: NumPy's OpenBLAS, else SciPy).

    Raises
    ------
    SimulationError
        An unknown name, or ``"numpy"`` when NumPy ships no usable OpenBLAS.
    """
    if provider not in LAPACK_PROVIDERS:
        raise SimulationError(
            f"LAPACK provider {provider!r} must be one of {', '.join(LAPACK_PROVIDERS)}"
        )
    if provider in ("auto", "numpy"):
        found = numpy_openblas()
        if found is not None:
            return found
        if provider == "numpy":
            raise SimulationError(
                "LAPACK provider 'numpy' is unavailable: this NumPy ships no ILP64 OpenBLAS"
            )
    return _scipy_lapack()


__all__ = ["LAPACK_PROVIDERS", "BandedLapack", "get_lapack", "numpy_openblas"]
