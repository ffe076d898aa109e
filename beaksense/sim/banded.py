"""Banded symmetric positive-definite linear algebra for the FE simulator.

The linear beam's matrices (stiffness K, mass M, the iteration matrix S of the time
stepping) are symmetric, positive definite and banded (half-bandwidth 3 for Hermite
elements). The simulator needs three LAPACK/BLAS operations on them:

* ``dpbtrf``: the banded Cholesky factor S = Uᵀ U (once per model);
* ``dpbtrs``: a solve with that factor (every step of the pure kernel);
* ``dsbmv``: the banded product y ← α A x + β y (twice per step).

They come from SciPy's public wrappers, :func:`scipy.linalg.get_lapack_funcs` and
:func:`scipy.linalg.get_blas_funcs` (the LAPACK and BLAS that SciPy is built on), so
the factorisation is computed once and reused by every step. Importing ``scipy.linalg``
costs 0.2–0.35 s of CPU at the start of a simulation (most of it SciPy's array-API
layer).

A dense alternative with NumPy alone (the explicit inverse of S computed once, then one
dense product per step) was measured and rejected (``benchmarks/bench_sim.py``): it
differs from the banded Cholesky solve by 4.9e-12 relative at 120 elements and 6e-11 at
240 (the iteration matrix's condition number is 9e8 and 1.4e10), and its O(n²) product is
2–4× slower than ``dpbtrs`` at 240 elements.

The kernel-level calls are *bound*: :meth:`BandedLapack.bind_sbmv` and
:meth:`BandedLapack.bind_solve` take the matrix and fixed work vectors once and return a
call without arguments, so that the per-step cost is the routine itself.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from beaksense.errors import SimulationError

#: Names accepted by :func:`get_lapack` (and ``IntegratorParams.lapack``).
LAPACK_PROVIDERS = ("auto", "scipy")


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
    """The three banded routines, from ``scipy.linalg`` (imported on first use).

    Matrices are in LAPACK upper banded storage, ``ab[kd + i − j, j] = A[i, j]``, shape
    (kd + 1, n); vectors are float64 of length n.
    """

    name = "scipy"

    def __init__(self) -> None:
        from scipy.linalg import get_blas_funcs, get_lapack_funcs

        float64 = np.dtype(np.float64)
        lapack = get_lapack_funcs(("pbtrf", "pbtrs"), dtype=float64)  # a list for a tuple
        self._dpbtrf, self._dpbtrs = cast("list[Callable[..., Any]]", lapack)
        (self._dsbmv,) = get_blas_funcs(("sbmv",), dtype=float64)

    def cholesky(self, ab: NDArray[np.float64]) -> tuple[NDArray[np.float64], int]:
        """(upper banded Cholesky factor U of A = Uᵀ U, LAPACK ``info``) (``dpbtrf``)."""
        factor, info = self._dpbtrf(np.asfortranarray(ab, dtype=np.float64))
        return factor, int(info)

    def bind_solve(
        self, factor: NDArray[np.float64], b: NDArray[np.float64]
    ) -> Callable[[], object]:
        """A call that overwrites ``b`` with A⁻¹ b (``dpbtrs`` with ``factor``)."""
        _check_vector(b, factor.shape[1], "solve vector")
        dpbtrs, ff = self._dpbtrs, np.asfortranarray(factor, dtype=np.float64)
        probe = np.zeros_like(b)  # same layout as b: does the wrapper solve it in place?
        if dpbtrs(ff, probe, overwrite_b=1)[0] is probe:
            return functools.partial(dpbtrs, ff, b, overwrite_b=1)

        def solve() -> None:  # pragma: no cover - a wrapper that copies its input
            b[...] = dpbtrs(ff, b, overwrite_b=1)[0]

        return solve

    def bind_sbmv(
        self,
        ab: NDArray[np.float64],
        x: NDArray[np.float64],
        y: NDArray[np.float64],
        alpha: float,
        beta: float,
    ) -> Callable[[], object]:
        """A call that overwrites ``y`` with α A x + β y (``dsbmv``); x, y fixed vectors."""
        n, kd = ab.shape[1], ab.shape[0] - 1
        _check_vector(x, n, "product input")
        _check_vector(y, n, "product output")
        dsbmv, af = self._dsbmv, np.asfortranarray(ab, dtype=np.float64)
        alpha, beta = float(alpha), float(beta)
        probe = np.zeros_like(y)  # same layout as y: does the wrapper write it in place?
        if dsbmv(kd, alpha, af, x, beta=beta, y=probe, overwrite_y=1) is probe:
            return functools.partial(dsbmv, kd, alpha, af, x, beta=beta, y=y, overwrite_y=1)

        def sbmv() -> None:  # pragma: no cover - a wrapper that copies its input
            y[...] = dsbmv(kd, alpha, af, x, beta=beta, y=y, overwrite_y=1)

        return sbmv

    def cho_solve(self, factor: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
        """A⁻¹ b with the factor of :meth:`cholesky` (new array), in one ``dpbtrs`` call.

        ``b`` has shape (n,), or (k, n) for k right-hand sides (one per row).
        """
        x = _right_hand_sides(b, factor.shape[1])
        out, info = self._dpbtrs(np.asfortranarray(factor), x.T, overwrite_b=1)
        if info != 0:  # pragma: no cover - LAPACK argument error
            raise SimulationError(f"dpbtrs failed (info={info})")
        return np.ascontiguousarray(out.T)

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


def unknown_provider_message(what: str, provider: object) -> str:
    """The error message for a provider name not in :data:`LAPACK_PROVIDERS`."""
    removed = (
        " (the 'numpy' provider, a ctypes binding to the OpenBLAS inside NumPy's wheel, "
        "was removed: the routines come from scipy.linalg)"
        if provider == "numpy"
        else ""
    )
    return f"{what} {provider!r} must be one of {', '.join(LAPACK_PROVIDERS)}{removed}"


@functools.cache
def _scipy_lapack() -> BandedLapack:
    return BandedLapack()


def get_lapack(provider: str = "auto") -> BandedLapack:
    """The banded routines (``"auto"`` and ``"scipy"``: ``scipy.linalg``'s).

    Raises
    ------
    SimulationError
        An unknown name (``"numpy"``, the ctypes binding to the OpenBLAS inside NumPy's
        wheel, is no longer offered).
    """
    if provider not in LAPACK_PROVIDERS:
        raise SimulationError(unknown_provider_message("LAPACK provider", provider))
    return _scipy_lapack()


__all__ = ["LAPACK_PROVIDERS", "BandedLapack", "get_lapack", "unknown_provider_message"]
