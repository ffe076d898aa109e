"""Euler–Bernoulli beam elements of the beak simulator and of the controller's plant model
(paper III, eq. 1; docs/theory.md §2).

Coordinates
-----------
The upper mandible is a uniform Euler–Bernoulli beam of length L clamped to a hub that
turns about the origin. With φ the hub angle and w(x, t) the small transverse deflection
measured from the rigid line that rotates with the hub (paper hypotheses 1–3), the
kinetic and strain energies are

    T = ½ J_hub φ̇² + ½ ∫₀ᴸ ρ (x φ̇ + ẇ)² dx,     U = ½ ∫₀ᴸ EI w''² dx.

The simulator uses the generalised coordinate v(x, t) = x φ(t) + w(x, t). Then
T = ½ J_hub φ̇² + ½ ∫ρ v̇² and U = ½ ∫EI v''² (x φ has no curvature) exactly: the
hub–beam inertial coupling ∫ρ x N dx of the (φ, w) form becomes the ordinary consistent
mass matrix, the hub angle is simply the slope DOF of node 0 (v(0) = 0, v'(0) = φ), and
every matrix stays banded. This is a change of coordinates, not an approximation: the
Hermite space contains the linear field x φ, so the discrete spaces of (φ, w) and v are
the same. The bending moment is Γ = EI w'' = EI v''.

Elements
--------
Two-node Hermite cubic elements (DOFs v, v' at each node), consistent mass::

    K_e = EI/h³ [[12, 6h, −12, 6h], [6h, 4h², −6h, 2h²], [−12, −6h, 12, −6h],
                 [6h, 2h², −6h, 4h²]]
    M_e = ρh/420 [[156, 22h, 54, −13h], [22h, 4h², 13h, −3h²], [54, 13h, 156, −22h],
                  [−13h, −3h², −22h, 4h²]]

Global DOF order: (v₀, v₀', v₁, v₁', …, v_N, v_N'), so an element couples four
consecutive DOFs and the matrices have half-bandwidth 3. Banded arrays use LAPACK's
upper storage, ``ab[u + i − j, j] = A[i, j]`` (``scipy.linalg.cholesky_banded``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from beaksense.errors import SimulationError

HALF_BANDWIDTH = 3
MIN_ELEMENTS = 4


def hermite_shape(xi: float | NDArray[np.float64], h: float) -> NDArray[np.float64]:
    """Hermite cubic shape functions N₁…N₄ at local coordinate ξ = s/h ∈ [0, 1].

    Returns an array of shape (4,) or (4, len(xi)) for DOFs (v_a, v'_a, v_b, v'_b).
    """
    x = np.asarray(xi, dtype=float)
    return np.array(
        [
            1.0 - 3.0 * x**2 + 2.0 * x**3,
            h * (x - 2.0 * x**2 + x**3),
            3.0 * x**2 - 2.0 * x**3,
            h * (-(x**2) + x**3),
        ]
    )


def hermite_curvature(xi: float | NDArray[np.float64], h: float) -> NDArray[np.float64]:
    """Second x-derivatives N₁''…N₄'' [1/m², 1/m, 1/m², 1/m] at ξ (linear in ξ)."""
    x = np.asarray(xi, dtype=float)
    return np.array(
        [
            (-6.0 + 12.0 * x) / h**2,
            (-4.0 + 6.0 * x) / h,
            (6.0 - 12.0 * x) / h**2,
            (-2.0 + 6.0 * x) / h,
        ]
    )


def element_stiffness(h: float, flexural_rigidity_nm2: float) -> NDArray[np.float64]:
    """Hermite element stiffness K_e (4×4) for an element of length h."""
    return (flexural_rigidity_nm2 / h**3) * np.array(
        [
            [12.0, 6 * h, -12.0, 6 * h],
            [6 * h, 4 * h * h, -6 * h, 2 * h * h],
            [-12.0, -6 * h, 12.0, -6 * h],
            [6 * h, 2 * h * h, -6 * h, 4 * h * h],
        ]
    )


def element_mass(h: float, linear_density_kg_m: float) -> NDArray[np.float64]:
    """Consistent element mass M_e (4×4) = ∫ρ NᵀN ds."""
    return (linear_density_kg_m * h / 420.0) * np.array(
        [
            [156.0, 22 * h, 54.0, -13 * h],
            [22 * h, 4 * h * h, 13 * h, -3 * h * h],
            [54.0, 13 * h, 156.0, -22 * h],
            [-13 * h, -3 * h * h, -22 * h, 4 * h * h],
        ]
    )


def element_uniform_load(h: float) -> NDArray[np.float64]:
    """Consistent load of a unit distributed load, ∫N ds = h (½, h/12, ½, −h/12)."""
    return h * np.array([0.5, h / 12.0, 0.5, -h / 12.0])


@dataclass(frozen=True)
class BeamMesh:
    """Uniform mesh of the beam, with the assembled global matrices (all 2(N+1) DOFs).

    Attributes
    ----------
    n_elements : int
        N ≥ 4.
    length_m, flexural_rigidity_nm2, linear_density_kg_m : float
        L, EI, ρ.
    stiffness, mass : ndarray, shape (2N+2, 2N+2)
        Global K and consistent M (dense; the simulator converts the free block to
        banded storage once).
    unit_load : ndarray, shape (2N+2,)
        ∫N dx: consistent load of a unit distributed transverse load.
    """

    n_elements: int
    length_m: float
    flexural_rigidity_nm2: float
    linear_density_kg_m: float
    stiffness: NDArray[np.float64]
    mass: NDArray[np.float64]
    unit_load: NDArray[np.float64]

    @property
    def element_length_m(self) -> float:
        """h = L / N [m]."""
        return self.length_m / self.n_elements

    @property
    def n_dofs(self) -> int:
        """2(N + 1)."""
        return 2 * (self.n_elements + 1)

    @property
    def nodes_m(self) -> NDArray[np.float64]:
        """Node positions x_i = i h [m]."""
        return np.linspace(0.0, self.length_m, self.n_elements + 1)

    def locate(self, x_m: float) -> tuple[int, float]:
        """(element index e, local ξ) of the point x ∈ [0, L]; x = L is in the last element."""
        if not (0.0 <= x_m <= self.length_m) or not math.isfinite(x_m):
            raise SimulationError(f"point x = {x_m} m is outside the beam [0, {self.length_m}] m")
        h = self.element_length_m
        e = min(int(x_m / h), self.n_elements - 1)
        xi = (x_m - e * h) / h
        return e, min(max(xi, 0.0), 1.0)

    def displacement_row(self, x_m: float) -> NDArray[np.float64]:
        """Row r (length 2N+2) with v(x) = r·u: the element's shape functions at x."""
        e, xi = self.locate(x_m)
        row = np.zeros(self.n_dofs)
        row[2 * e : 2 * e + 4] = hermite_shape(xi, self.element_length_m)
        return row

    def moment_row(self, x_m: float) -> NDArray[np.float64]:
        """Row r with Γ(x) = EI v''(x) = r·u, interpolated inside the element containing x.

        At an interior node the element to the right is used (x = L: the last element).
        """
        e, xi = self.locate(x_m)
        row = np.zeros(self.n_dofs)
        row[2 * e : 2 * e + 4] = self.flexural_rigidity_nm2 * hermite_curvature(
            xi, self.element_length_m
        )
        return row

    def rigid_rotation(self) -> NDArray[np.float64]:
        """DOF vector of the field v = x (unit rigid rotation about the clamp)."""
        t = np.empty(self.n_dofs)
        t[0::2] = self.nodes_m
        t[1::2] = 1.0
        return t


def build_mesh(
    n_elements: int, length_m: float, flexural_rigidity_nm2: float, linear_density_kg_m: float
) -> BeamMesh:
    """Assemble K, M and the unit load vector of a uniform Hermite mesh.

    Raises
    ------
    SimulationError
        Fewer than 4 elements, or a non-positive length, EI or ρ.
    """
    if isinstance(n_elements, bool) or int(n_elements) != n_elements:
        raise SimulationError(f"number of elements must be an integer, got {n_elements!r}")
    n_elements = int(n_elements)
    if n_elements < MIN_ELEMENTS:
        raise SimulationError(
            f"the beam needs at least {MIN_ELEMENTS} finite elements, got {n_elements}"
        )
    for name, value in (
        ("length_m", length_m),
        ("flexural_rigidity_nm2", flexural_rigidity_nm2),
        ("linear_density_kg_m", linear_density_kg_m),
    ):
        if not (math.isfinite(value) and value > 0):
            raise SimulationError(f"{name} = {value} must be a positive finite number")
    h = length_m / n_elements
    ke = element_stiffness(h, flexural_rigidity_nm2)
    me = element_mass(h, linear_density_kg_m)
    fe = element_uniform_load(h)
    n = 2 * (n_elements + 1)
    K = np.zeros((n, n))
    M = np.zeros((n, n))
    f = np.zeros(n)
    for e in range(n_elements):
        s = slice(2 * e, 2 * e + 4)
        K[s, s] += ke
        M[s, s] += me
        f[s] += fe
    return BeamMesh(n_elements, length_m, flexural_rigidity_nm2, linear_density_kg_m, K, M, f)


def to_banded(A: NDArray[np.float64], u: int = HALF_BANDWIDTH) -> NDArray[np.float64]:
    """Upper banded storage ``ab[u + i − j, j] = A[i, j]`` of a symmetric matrix."""
    n = A.shape[0]
    ab = np.zeros((u + 1, n))
    for k in range(u + 1):
        ab[u - k, k:] = np.diagonal(A, k)
    return ab


def banded_matvec(ab: NDArray[np.float64], x: NDArray[np.float64]) -> NDArray[np.float64]:
    """y = A x for a symmetric matrix in upper banded storage (reference implementation)."""
    u = ab.shape[0] - 1
    y = ab[u] * x
    for k in range(1, u + 1):
        d = ab[u - k, k:]
        y[:-k] += d * x[k:]
        y[k:] += d * x[:-k]
    return y


__all__ = [
    "HALF_BANDWIDTH",
    "MIN_ELEMENTS",
    "BeamMesh",
    "banded_matvec",
    "build_mesh",
    "element_mass",
    "element_stiffness",
    "element_uniform_load",
    "hermite_curvature",
    "hermite_shape",
    "to_banded",
]
