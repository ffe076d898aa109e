"""An independent Hermite-cubic finite-element beam, written for the tests only.

Used as the reference for the contact-mode frequencies and the free-motion base moment.
It shares no code with ``beaksense`` (not even the simulator), so agreement is evidence.
"""

from __future__ import annotations

import numpy as np
from scipy import linalg


def element_matrices(h: float, ei: float, rho: float) -> tuple[np.ndarray, np.ndarray]:
    """Euler-Bernoulli stiffness and consistent mass of one element of length h."""
    k = (ei / h**3) * np.array(
        [
            [12, 6 * h, -12, 6 * h],
            [6 * h, 4 * h * h, -6 * h, 2 * h * h],
            [-12, -6 * h, 12, -6 * h],
            [6 * h, 2 * h * h, -6 * h, 4 * h * h],
        ]
    )
    m = (rho * h / 420.0) * np.array(
        [
            [156, 22 * h, 54, -13 * h],
            [22 * h, 4 * h * h, 13 * h, -3 * h * h],
            [54, 13 * h, 156, -22 * h],
            [-13 * h, -3 * h * h, -22 * h, 4 * h * h],
        ]
    )
    return k, m


def shape(xi: float, h: float) -> np.ndarray:
    """Hermite shape functions at ξ = s/h."""
    return np.array(
        [
            1 - 3 * xi**2 + 2 * xi**3,
            h * (xi - 2 * xi**2 + xi**3),
            3 * xi**2 - 2 * xi**3,
            h * (xi**3 - xi**2),
        ]
    )


class Cantilever:
    """Clamped-free beam of n elements; DOFs (w, w') at nodes 1..n (node 0 clamped)."""

    def __init__(self, length: float, ei: float, rho: float, n: int) -> None:
        self.length, self.ei, self.rho, self.n = length, ei, rho, n
        self.h = h = length / n
        ndof = 2 * (n + 1)
        K = np.zeros((ndof, ndof))
        M = np.zeros((ndof, ndof))
        ke, me = element_matrices(h, ei, rho)
        for e in range(n):
            s = slice(2 * e, 2 * e + 4)
            K[s, s] += ke
            M[s, s] += me
        self.K, self.M = K[2:, 2:], M[2:, 2:]
        # consistent load vectors of a uniform load (∫ρN) and of ∫ρ x N
        gauss_x, gauss_w = np.polynomial.legendre.leggauss(6)
        f_uniform = np.zeros(ndof)
        f_moment = np.zeros(ndof)
        for e in range(n):
            for gx, gw in zip(gauss_x, gauss_w, strict=True):
                xi = 0.5 * (gx + 1)
                x = (e + xi) * h
                N = shape(xi, h) * gw * 0.5 * h
                f_uniform[2 * e : 2 * e + 4] += rho * N
                f_moment[2 * e : 2 * e + 4] += rho * x * N
        self.mass_vector = f_uniform[2:]
        self.moment_vector = f_moment[2:]

    def point_vector(self, x: float) -> np.ndarray:
        """Row g with g·u = w(x) (interpolated inside the element)."""
        e = min(int(x / self.h), self.n - 1)
        xi = (x - e * self.h) / self.h
        g = np.zeros(2 * (self.n + 1))
        g[2 * e : 2 * e + 4] = shape(xi, self.h)
        return g[2:]

    def frequencies(self, pin_at: float | None = None, count: int = 3) -> np.ndarray:
        """Lowest natural frequencies [rad/s], optionally with w(pin_at) = 0."""
        K, M = self.K, self.M
        if pin_at is not None:
            Z = linalg.null_space(self.point_vector(pin_at)[None, :])
            K, M = Z.T @ K @ Z, Z.T @ M @ Z
        # largest eigenvalues of M v = μ K v, μ = 1/ω²: accurate for the lowest modes
        size = K.shape[0]
        mu = linalg.eigh(M, K, eigvals_only=True, subset_by_index=[size - count, size - 1])
        return np.sort(1.0 / np.sqrt(mu))
