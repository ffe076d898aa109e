"""Banded Cholesky factor and solves of the co-rotational beam's iteration matrix
(compiled kernels).

A symmetric positive definite matrix on the free DOFs is kept in row band storage,
``lt[i, d] = A[f0 + i, f0 + i − d]`` (d = 0…:data:`BAND`): :func:`band_cholesky` factors it
in place (the diagonal stored inverted), :func:`band_solve` solves with the factor and
:func:`band_solve_multi` solves for the step and up to two constraint columns in one pass.
Compiled by :func:`beaksense.sim.corotational_jit.kernel`.
"""

from __future__ import annotations

import math

from beaksense.sim.corotational_jit import kernel

BAND = 5  # half-bandwidth of a 3-DOF-per-node two-node element mesh


@kernel
def band_cholesky(lt, n):  # type: ignore[no-untyped-def]
    """In-place Cholesky A = L Lᵀ of a row band matrix (half-bandwidth lt.shape[1] − 1).

    The diagonal is stored inverted, lt[i, 0] = 1 / L_ii (the solves multiply instead of
    dividing). Returns False if A is not positive definite.
    """
    p = lt.shape[1] - 1
    for i in range(n):
        k0 = max(0, i - p)
        for j in range(k0, i + 1):
            acc = lt[i, i - j]
            for k in range(k0, j):
                acc -= lt[i, i - k] * lt[j, j - k]
            if j < i:
                lt[i, i - j] = acc * lt[j, 0]
            else:
                if not acc > 0.0:
                    return False
                lt[i, 0] = 1.0 / math.sqrt(acc)
    return True


@kernel
def band_solve(lt, n, x):  # type: ignore[no-untyped-def]
    """x ← A⁻¹ x with the factor of :func:`band_cholesky` (in place; half-bandwidth 5)."""
    for i in range(min(n, BAND)):
        acc = x[i]
        for k in range(i):
            acc -= lt[i, i - k] * x[k]
        x[i] = acc * lt[i, 0]
    for i in range(BAND, n):  # the band is full: unrolled
        x[i] = (
            x[i]
            - lt[i, 1] * x[i - 1]
            - lt[i, 2] * x[i - 2]
            - lt[i, 3] * x[i - 3]
            - lt[i, 4] * x[i - 4]
            - lt[i, 5] * x[i - 5]
        ) * lt[i, 0]
    for i in range(n - 1, BAND - 1, -1):
        xi = x[i] * lt[i, 0]
        x[i] = xi
        x[i - 1] -= lt[i, 1] * xi
        x[i - 2] -= lt[i, 2] * xi
        x[i - 3] -= lt[i, 3] * xi
        x[i - 4] -= lt[i, 4] * xi
        x[i - 5] -= lt[i, 5] * xi
    for i in range(min(n, BAND) - 1, -1, -1):
        xi = x[i] * lt[i, 0]
        x[i] = xi
        for k in range(i):
            x[k] -= lt[i, i - k] * xi


@kernel
def band_solve_multi(lt, n, x, zs, m):  # type: ignore[no-untyped-def]
    """x ← A⁻¹ x and zs[c] ← A⁻¹ zs[c] for c < m (m ≤ 2), in one pass over the factor."""
    p = lt.shape[1] - 1
    for i in range(n):
        acc = x[i]
        acc0 = zs[0, i]
        acc1 = zs[1, i]
        for k in range(max(0, i - p), i):
            lik = lt[i, i - k]
            acc -= lik * x[k]
            acc0 -= lik * zs[0, k]
            acc1 -= lik * zs[1, k]
        d = lt[i, 0]
        x[i] = acc * d
        if m > 0:
            zs[0, i] = acc0 * d
        if m > 1:
            zs[1, i] = acc1 * d
    for i in range(n - 1, -1, -1):
        d = lt[i, 0]
        xi = x[i] * d
        z0 = zs[0, i] * d
        z1 = zs[1, i] * d
        x[i] = xi
        if m > 0:
            zs[0, i] = z0
        if m > 1:
            zs[1, i] = z1
        for k in range(max(0, i - p), i):
            lik = lt[i, i - k]
            x[k] -= lik * xi
            if m > 0:
                zs[0, k] -= lik * z0
            if m > 1:
                zs[1, k] -= lik * z1


__all__ = ["BAND", "band_cholesky", "band_solve", "band_solve_multi"]
