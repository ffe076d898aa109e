"""The co-rotational beam's element frames and centre-line geometry (compiled kernels).

Each element follows a frame that turns with its chord (:func:`element_frame`: length,
chord direction and the local end rotations θ1l, θ2l, wrapped by :func:`wrap_angle`); the
centre line inside it is the chord plus the local Hermite deflection
(:func:`curve_point`), whose gradient along a fixed direction (:func:`point_gradient`)
is the contact constraint's row. :func:`closest_point` finds the point of the centre line
nearest the object (the sliding contact, and the gap), :func:`moment_at` the bending
moment EI κ at an arc length. The DOF storage is that of
:mod:`beaksense.sim.corotational_kernel`; compiled by :func:`beaksense.sim.corotational_jit.kernel`.
"""

from __future__ import annotations

import math

from beaksense.sim.corotational_jit import kernel


@kernel
def wrap_angle(x: float) -> float:
    """x wrapped to (−π, π] (exact for |x| < 3π; local rotations are far smaller)."""
    if x > math.pi:
        return x - 2.0 * math.pi
    if x <= -math.pi:
        return x + 2.0 * math.pi
    return x


@kernel
def element_frame(u, e, l0):  # type: ignore[no-untyped-def]
    """(l, c, s, θ1l, θ2l) of element e: current length, chord direction, local rotations."""
    i = 3 * e
    dx = u[i + 3] - u[i]
    dy = u[i + 4] - u[i + 1]
    length = math.sqrt(dx * dx + dy * dy)
    inv = 1.0 / length
    c = dx * inv
    s = dy * inv
    beta = math.atan2(dy, dx)
    t1 = wrap_angle(u[i + 2] - beta)
    t2 = wrap_angle(u[i + 5] - beta)
    return length, c, s, t1, t2


@kernel
def curve_point(u, e, xi, l0, out):  # type: ignore[no-untyped-def]
    """Point, dr/dξ and d²r/dξ² of the beam's centre line in element e at ξ (into out[0:6]).

    The co-rotational interpolation: r(ξ) = x_a + ξ d + w(ξ) e₂ with the chord d = x_b − x_a,
    e₂ ⊥ d and the local Hermite deflection w = l (N₂(ξ) θ1l + N₄(ξ) θ2l).
    """
    length, c, s, t1, t2 = element_frame(u, e, l0)
    i = 3 * e
    n2 = xi - 2.0 * xi * xi + xi**3
    n4 = -xi * xi + xi**3
    dn2 = 1.0 - 4.0 * xi + 3.0 * xi * xi
    dn4 = -2.0 * xi + 3.0 * xi * xi
    w = length * (n2 * t1 + n4 * t2)
    dw = length * (dn2 * t1 + dn4 * t2)
    ddw = length * ((-4.0 + 6.0 * xi) * t1 + (-2.0 + 6.0 * xi) * t2)
    dx = length * c
    dy = length * s
    out[0] = u[i] + xi * dx - w * s
    out[1] = u[i + 1] + xi * dy + w * c
    out[2] = dx - dw * s
    out[3] = dy + dw * c
    out[4] = -ddw * s
    out[5] = ddw * c


@kernel
def point_gradient(u, e, xi, l0, nx, ny, grad):  # type: ignore[no-untyped-def]
    """grad[0:6] = n·∂r(ξ)/∂(u of element e) for a fixed direction n (ξ held fixed)."""
    length, c, s, t1, t2 = element_frame(u, e, l0)
    n2 = xi - 2.0 * xi * xi + xi**3
    n4 = -xi * xi + xi**3
    w = length * (n2 * t1 + n4 * t2)
    ne1 = nx * c + ny * s
    ne2 = -nx * s + ny * c
    # n·∂r/∂d = ξ n + (n·e2) [(w/l) e1 − (N2+N4) e2] − (w/l)(n·e1) e2
    wl = w / length
    gdx = xi * nx + ne2 * (wl * c + (n2 + n4) * s) + wl * ne1 * s
    gdy = xi * ny + ne2 * (wl * s - (n2 + n4) * c) - wl * ne1 * c
    grad[0] = nx - gdx
    grad[1] = ny - gdy
    grad[2] = length * n2 * ne2
    grad[3] = gdx
    grad[4] = gdy
    grad[5] = length * n4 * ne2


@kernel
def closest_point(u, n_el, l0, px, py, start, work):  # type: ignore[no-untyped-def]
    """(element, ξ, gap, nx, ny, possible) of the point of the centre line closest to P.

    ``start`` < 0 searches every chord first; otherwise Newton starts at element
    int(start), ξ = start − int(start) (the previous contact point).
    The gap is (r − P)·n with n the unit normal on the opening side (+e₂); ``possible`` is
    False when the closest point is an end of the beam with P beyond it (no contact).
    """
    if start < 0:
        best = 1e300
        e_best = 0
        xi_best = 0.0
        for e in range(n_el):
            i = 3 * e
            dx = u[i + 3] - u[i]
            dy = u[i + 4] - u[i + 1]
            t = ((px - u[i]) * dx + (py - u[i + 1]) * dy) / (dx * dx + dy * dy)
            t = min(max(t, 0.0), 1.0)
            ex = u[i] + t * dx - px
            ey = u[i + 1] + t * dy - py
            dist = ex * ex + ey * ey
            if dist < best:
                best = dist
                e_best = e
                xi_best = t
        e = e_best
        xi = xi_best
    else:
        e = min(int(start), n_el - 1)
        xi = min(max(start - e, 0.0), 1.0)
    for _ in range(30):
        curve_point(u, e, xi, l0, work)
        ex = work[0] - px
        ey = work[1] - py
        phi = ex * work[2] + ey * work[3]
        dphi = work[2] * work[2] + work[3] * work[3] + ex * work[4] + ey * work[5]
        step = -phi / dphi
        xi_new = xi + step
        if xi_new > 1.0 and e < n_el - 1:
            e += 1
            xi = xi_new - 1.0
            continue
        if xi_new < 0.0 and e > 0:
            e -= 1
            xi = xi_new + 1.0
            continue
        xi_new = min(max(xi_new, 0.0), 1.0)
        done = abs(xi_new - xi) < 1e-14
        xi = xi_new
        if done:
            break
    curve_point(u, e, xi, l0, work)
    tn = math.sqrt(work[2] * work[2] + work[3] * work[3])
    tx = work[2] / tn
    ty = work[3] / tn
    nx = -ty
    ny = tx
    ex = work[0] - px
    ey = work[1] - py
    gap = ex * nx + ey * ny
    along = -(ex * tx + ey * ty)  # (P − r)·t
    possible = True
    if (e == n_el - 1 and xi >= 1.0 and along > 1e-12 * l0) or (
        e == 0 and xi <= 0.0 and along < -1e-12 * l0
    ):
        possible = False
    return e, xi, gap, nx, ny, possible


@kernel
def moment_at(u, s_m, n_el, l0, ei):  # type: ignore[no-untyped-def]
    """Bending moment Γ = EI κ [N·m] at arc length s (linear inside the element)."""
    e = min(int(s_m / l0), n_el - 1)
    xi = min(max(s_m / l0 - e, 0.0), 1.0)
    _length, _c, _s, t1, t2 = element_frame(u, e, l0)
    return ei * ((-4.0 + 6.0 * xi) * t1 + (-2.0 + 6.0 * xi) * t2) / l0


__all__ = [
    "closest_point",
    "curve_point",
    "element_frame",
    "moment_at",
    "point_gradient",
    "wrap_angle",
]
