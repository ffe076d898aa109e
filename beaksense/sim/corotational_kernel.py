"""Compiled step kernel of the co-rotational beam (scalar loops, compiled with numba).

Every function here is written in the subset of Python that numba compiles (scalar loops
over preallocated arrays). With numba installed (``pip install beaksense[fast]``) they are
compiled on first use with ``cache=True``, so later processes load the machine code from
the cache instead of compiling. Without numba they are plain Python (correct but slow);
:mod:`beaksense.sim.corotational` then uses its vectorised NumPy path instead.

The mechanics are documented in :mod:`beaksense.sim.corotational`; the functions mirror
the NumPy path one to one (a test checks that both give the same run).

Storage
-------
Full DOF vector u = (X₀, Y₀, θ₀, X₁, Y₁, θ₁, …, X_N, Y_N, θ_N) (world frame, metres and
radians). The first ``f0`` DOFs are prescribed (f0 = 3 rigid hub, 2 compliant hub). A
symmetric matrix on the free DOFs is kept in row band storage with half-bandwidth 5,
``lt[i, d] = A[f0 + i, f0 + i − d]`` (d = 0…5).
"""

from __future__ import annotations

import math

import numpy as np

try:  # pragma: no cover - depends on the environment
    import numba

    HAVE_NUMBA = True

    def _jit(func):  # type: ignore[no-untyped-def]
        return numba.njit(cache=True, nogil=True)(func)

except ImportError:  # pragma: no cover - depends on the environment
    HAVE_NUMBA = False

    def _jit(func):  # type: ignore[no-untyped-def]
        return func


BAND = 5  # half-bandwidth of a 3-DOF-per-node two-node element mesh
#: Newton iterations per step with a frozen iteration matrix before it is refreshed.
MODIFIED_ITERATIONS = 3
#: Steps between refreshes of the iteration matrix (modified Newton).
REFRESH_STEPS = 8

# indices into the float constants array of run_steps
C_L0, C_EA, C_EI, C_BETA_R, C_H = 0, 1, 2, 3, 4
C_AM, C_AF, C_BETA, C_GAMMA = 5, 6, 7, 8
C_KS, C_CS, C_THETA_L, C_GRAV = 9, 10, 11, 12
C_PX, C_PY, C_TOL, C_XI_STICK = 13, 14, 15, 16
C_S1, C_S2 = 17, 18
N_CONSTS = 19


@_jit
def wrap_angle(x: float) -> float:
    """x wrapped to (−π, π] (exact for |x| < 3π; local rotations are far smaller)."""
    if x > math.pi:
        return x - 2.0 * math.pi
    if x <= -math.pi:
        return x + 2.0 * math.pi
    return x


@_jit
def converged_update(big, prev_big, it, tol):  # type: ignore[no-untyped-def]
    """Newton stop: the update, or the error left after it, is below ``tol``.

    With the contraction ρ = |Δ_k| / |Δ_{k−1}| of the (modified) Newton iteration, the
    error left after update k is about |Δ_k| ρ / (1 − ρ).
    """
    if big <= tol:
        return True
    if it == 0 or not big < 0.5 * prev_big:
        return False
    rate = big / prev_big
    return big * rate / (1.0 - rate) <= tol


@_jit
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


@_jit
def assemble(u, v, n_el, l0, ea, ei, beta_r, f0, c_k, c_c, f, lt, want_matrix, scratch):  # type: ignore[no-untyped-def]
    """Internal + damping forces into f (full DOFs, overwritten); c_k K_t + c_c C into lt.

    Returns the strain energy [J]. ``lt`` (free DOFs, row band storage
    ``lt[i, d] = A[f0 + i, f0 + i − d]``) is added to, not cleared, and only when
    ``want_matrix``. ``scratch`` is a (6, 6) work array.
    """
    for i in range(f.size):
        f[i] = 0.0
    r = scratch[0]
    z = scratch[1]
    b1 = scratch[2]
    b2 = scratch[3]
    p1 = scratch[4]
    p2 = scratch[5]
    energy = 0.0
    ka = ea / l0
    kb = ei / l0
    for e in range(n_el):
        length, c, s, t1, t2 = element_frame(u, e, l0)
        eps = (length - l0) / l0
        nf = ea * eps
        m1 = kb * (4.0 * t1 + 2.0 * t2)
        m2 = kb * (2.0 * t1 + 4.0 * t2)
        energy += 0.5 * ea * l0 * eps * eps + kb * (2.0 * t1 * t1 + 2.0 * t1 * t2 + 2.0 * t2 * t2)
        r[0], r[1], r[2], r[3], r[4], r[5] = -c, -s, 0.0, c, s, 0.0
        z[0], z[1], z[2], z[3], z[4], z[5] = s, -c, 0.0, -s, c, 0.0
        inv = 1.0 / length
        sl = s * inv
        cl = c * inv
        b1[0], b1[1], b1[2], b1[3], b1[4], b1[5] = -sl, cl, 1.0, sl, -cl, 0.0
        b2[0], b2[1], b2[2], b2[3], b2[4], b2[5] = -sl, cl, 0.0, sl, -cl, 1.0
        i0 = 3 * e
        # deformation rates for the damping
        du = 0.0
        d1 = 0.0
        d2 = 0.0
        for k in range(6):
            du += r[k] * v[i0 + k]
            d1 += b1[k] * v[i0 + k]
            d2 += b2[k] * v[i0 + k]
        fn = nf + beta_r * ka * du
        fm1 = m1 + beta_r * kb * (4.0 * d1 + 2.0 * d2)
        fm2 = m2 + beta_r * kb * (2.0 * d1 + 4.0 * d2)
        for k in range(6):
            f[i0 + k] += fn * r[k] + fm1 * b1[k] + fm2 * b2[k]
        if want_matrix:
            cm = c_k + c_c * beta_r
            g1 = c_k * nf / length
            g2 = c_k * (m1 + m2) / (length * length)
            ca = cm * ka
            for k in range(6):
                p1[k] = cm * kb * (4.0 * b1[k] + 2.0 * b2[k])
                p2[k] = cm * kb * (2.0 * b1[k] + 4.0 * b2[k])
            for a in range(6):
                ga = i0 + a - f0
                if ga < 0:
                    continue
                for b in range(a + 1):
                    if i0 + b < f0:
                        continue
                    lt[ga, a - b] += (
                        ca * r[a] * r[b]
                        + b1[a] * p1[b]
                        + b2[a] * p2[b]
                        + g1 * z[a] * z[b]
                        + g2 * (r[a] * z[b] + z[a] * r[b])
                    )
    return energy


@_jit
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


@_jit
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


@_jit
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


@_jit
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


@_jit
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


@_jit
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


@_jit
def moment_at(u, s_m, n_el, l0, ei):  # type: ignore[no-untyped-def]
    """Bending moment Γ = EI κ [N·m] at arc length s (linear inside the element)."""
    e = min(int(s_m / l0), n_el - 1)
    xi = min(max(s_m / l0 - e, 0.0), 1.0)
    _length, _c, _s, t1, t2 = element_frame(u, e, l0)
    return ei * ((-4.0 + 6.0 * xi) * t1 + (-2.0 + 6.0 * xi) * t2) / l0


@_jit
def run_steps(  # type: ignore[no-untyped-def]
    consts,
    n_el,
    f0,
    substeps,
    contact_mode,
    max_iter,
    mdiag,
    moff,
    massless,
    fgrav,
    cmd,
    u,
    v,
    a,
    out,
    states_u,
    states_v,
):
    """March len(cmd) − 1 generalised-α steps with Newton; sample every ``substeps`` steps.

    Parameters
    ----------
    consts : float array (N_CONSTS,)
        See the C_* indices.
    contact_mode : int
        0 none, 1 sliding (frictionless), 2 sticking (one material point).
    mdiag, moff : arrays
        Constant mass: diagonal (full DOFs) and the coupling of DOF i with i + 3.
    massless : array
        1 on the DOFs without mass (the nodal angles): their rows are the equilibrium
        (1 − αf) F(u_{n+1}) = 0 instead of the force average.
    fgrav : array
        Gravity load (full DOFs).
    cmd : array (n_steps + 1, 3)
        Commanded opening angle, rate, acceleration at every step.
    u, v, a : arrays (full DOFs)
        State at t = 0 (overwritten with the final state).
    out : array (n_samples + 1, 8)
        Γ1, Γ2, absolute hub angle, tip deflection, λ, contact fraction, s_c, Newton iterations
        (sample 0 is filled by the caller).
    states_u, states_v : arrays (n_samples + 1, n_dofs) or (0, n_dofs)

    Returns
    -------
    (status, first contact time): status 0 ok, −k Newton failure at step k,
    −10⁹ − k non-positive-definite iteration matrix at step k, −2·10⁹ − k the sliding
    contact reached the free end of the beam at step k.
    """
    l0 = consts[C_L0]
    ea = consts[C_EA]
    ei = consts[C_EI]
    beta_r = consts[C_BETA_R]
    h = consts[C_H]
    am = consts[C_AM]
    af = consts[C_AF]
    bb = consts[C_BETA]
    gg = consts[C_GAMMA]
    ks = consts[C_KS]
    cs = consts[C_CS]
    theta_l = consts[C_THETA_L]
    px = consts[C_PX]
    py = consts[C_PY]
    tol = consts[C_TOL]
    xi_stick = consts[C_XI_STICK]
    s1 = consts[C_S1]
    s2 = consts[C_S2]
    nd = u.size
    nf = nd - f0
    n_steps = cmd.shape[0] - 1
    ab = np.zeros((nf, BAND + 1))
    need_factor = True
    age = 0
    fint = np.zeros(nd)
    f_old = np.zeros(nd)  # F at t_n (internal + damping − gravity + servo), full DOFs
    u_t = np.empty(nd)
    v_t = np.empty(nd)
    u1 = np.empty(nd)
    v1 = np.empty(nd)
    a1 = np.empty(nd)
    res = np.empty(nf)
    dq = np.empty(nf)
    zc = np.zeros((2, nf))
    gc = np.zeros((2, 6))
    work = np.empty(6)
    scratch = np.empty((6, 6))
    record = states_u.shape[0] > 0
    c_a = 1.0 / (bb * h * h)
    c_v = gg / (bb * h)
    e_stick = min(int(xi_stick), n_el - 1)
    xs = xi_stick - e_stick
    # F at t = 0
    assemble(u, v, n_el, l0, ea, ei, beta_r, f0, 0.0, 0.0, f_old, ab, False, scratch)
    for i in range(nd):
        f_old[i] -= fgrav[i]
    if f0 == 2:
        f_old[2] += ks * (u[2] - theta_l - cmd[0, 0]) + cs * (v[2] - cmd[0, 1])
    active = False
    lam0 = 0.0
    lam1 = 0.0
    e_c = -1
    gap_prev = 1e300
    xi_c = 0.0
    nx = 0.0
    ny = 1.0
    poss = True
    gap = 0.0
    first_contact = -1.0
    in_contact = 0
    sample = 0
    countdown = substeps
    iters_sample = 0
    s_c = math.nan
    if contact_mode != 0:
        e_c, xi_c, gap_prev, nx, ny, poss = closest_point(u, n_el, l0, px, py, -1, work)
        if not poss:
            gap_prev = 1e300
    for n in range(n_steps):
        for i in range(nd):
            u_t[i] = u[i] + h * v[i] + h * h * (0.5 - bb) * a[i]
            v_t[i] = v[i] + h * (1.0 - gg) * a[i]
        # prescribed hub
        th1 = theta_l + cmd[n + 1, 0]
        n_toggle = 0
        while True:
            # predictor: constant acceleration
            for i in range(nd):
                if massless[i] > 0.0:
                    u1[i] = u[i] + h * v[i]
                else:
                    u1[i] = u_t[i] + bb * h * h * a[i]
            u1[0] = 0.0
            u1[1] = 0.0
            if f0 == 3:
                u1[2] = th1
            converged = False
            n_con = 0
            if active:
                n_con = 1 if contact_mode == 1 else 2
            lam0 = 0.0
            lam1 = 0.0
            it = 0
            prev_big = 0.0
            slipped = False
            for it in range(max_iter):
                for i in range(nd):
                    a1[i] = (u1[i] - u_t[i]) * c_a
                    v1[i] = v_t[i] + gg * h * a1[i]
                if f0 == 3:
                    v1[2] = cmd[n + 1, 1]
                    a1[2] = cmd[n + 1, 2]
                # modified Newton: the iteration matrix is refreshed every REFRESH_STEPS
                # steps, after a slowly converging step, and after MODIFIED_ITERATIONS
                # iterations within a step (full Newton from then on)
                refactor = need_factor or it >= MODIFIED_ITERATIONS
                if refactor:
                    for j in range(nf):
                        for d in range(BAND + 1):
                            ab[j, d] = 0.0
                assemble(
                    u1,
                    v1,
                    n_el,
                    l0,
                    ea,
                    ei,
                    beta_r,
                    f0,
                    1.0 - af,
                    (1.0 - af) * c_v,
                    fint,
                    ab,
                    refactor,
                    scratch,
                )
                # residual on the free DOFs
                for j in range(nf):
                    i = j + f0
                    ma1 = mdiag[i] * a1[i]
                    ma0 = mdiag[i] * a[i]
                    if i + 3 < nd:
                        ma1 += moff[i] * a1[i + 3]
                        ma0 += moff[i] * a[i + 3]
                    if i - 3 >= 0:
                        ma1 += moff[i - 3] * a1[i - 3]
                        ma0 += moff[i - 3] * a[i - 3]
                    fi = fint[i] - fgrav[i]
                    if i == 2:
                        fi += ks * (u1[2] - theta_l - cmd[n + 1, 0]) + cs * (v1[2] - cmd[n + 1, 1])
                    res[j] = (1.0 - am) * ma1 + am * ma0 + (1.0 - af) * fi
                    if massless[i] == 0.0:  # equilibrium rows hold at t_{n+1}
                        res[j] += af * f_old[i]
                if refactor:
                    for j in range(nf):
                        i = j + f0
                        ab[j, 0] += (1.0 - am) * c_a * mdiag[i]
                        if j + 3 < nf:
                            ab[j + 3, 3] += (1.0 - am) * c_a * moff[i]
                    if f0 == 2:
                        ab[0, 0] += (1.0 - af) * (ks + cs * c_v)
                    if not band_cholesky(ab, nf):
                        return -1000000000 - n, first_contact
                    need_factor = False
                    age = 0
                for j in range(nf):
                    dq[j] = -res[j]
                # contact constraint(s): g(u1) + G Δ = 0 with Δ = Δ0 + Z λ
                gv0 = 0.0
                gv1 = 0.0
                ec = 0
                if n_con > 0:
                    if contact_mode == 1:
                        ec, xi_c, gv0, nx, ny, poss = closest_point(
                            u1, n_el, l0, px, py, e_c + xi_c, work
                        )
                        if not poss:  # the contact slid off the end of the beam
                            slipped = True
                            break
                        point_gradient(u1, ec, xi_c, l0, nx, ny, gc[0])
                    else:
                        ec = e_stick
                        curve_point(u1, ec, xs, l0, work)
                        tn = math.sqrt(work[2] ** 2 + work[3] ** 2)
                        tx = work[2] / tn
                        ty = work[3] / tn
                        nx = -ty
                        ny = tx
                        gv0 = (work[0] - px) * nx + (work[1] - py) * ny
                        gv1 = (work[0] - px) * tx + (work[1] - py) * ty
                        point_gradient(u1, ec, xs, l0, nx, ny, gc[0])
                        point_gradient(u1, ec, xs, l0, tx, ty, gc[1])
                    base = 3 * ec - f0
                    for c in range(n_con):
                        for j in range(nf):
                            zc[c, j] = 0.0
                        for k in range(6):
                            if base + k >= 0:
                                # the reaction on the equilibrium rows acts at t_{n+1}:
                                # weighted like their forces, (1 − αf)
                                wk = 1.0 - af if massless[base + k + f0] > 0.0 else 1.0
                                zc[c, base + k] = wk * gc[c, k]
                    band_solve_multi(ab, nf, dq, zc, n_con)
                    # Schur complement A = G Z, rhs = −(g + G Δ0)
                    a00 = 0.0
                    a01 = 0.0
                    a11 = 0.0
                    r0 = gv0
                    r1 = gv1
                    for k in range(6):
                        jj = base + k
                        if jj >= 0:
                            a00 += gc[0, k] * zc[0, jj]
                            r0 += gc[0, k] * dq[jj]
                            if n_con == 2:
                                a01 += gc[0, k] * zc[1, jj]
                                a11 += gc[1, k] * zc[1, jj]
                                r1 += gc[1, k] * dq[jj]
                    if n_con == 1:
                        lam0 = -r0 / a00
                        lam1 = 0.0
                    else:
                        det = a00 * a11 - a01 * a01
                        lam0 = -(a11 * r0 - a01 * r1) / det
                        lam1 = -(-a01 * r0 + a00 * r1) / det
                    for j in range(nf):
                        dq[j] += lam0 * zc[0, j]
                        if n_con == 2:
                            dq[j] += lam1 * zc[1, j]
                    e_c = ec
                else:
                    band_solve(ab, nf, dq)
                big = 0.0
                for j in range(nf):
                    u1[j + f0] += dq[j]
                    if abs(dq[j]) > big:
                        big = abs(dq[j])
                if converged_update(big, prev_big, it, tol):
                    converged = True
                    break
                prev_big = big
            if slipped:
                return -2000000000 - n, first_contact
            if not converged:
                return -1 - n, first_contact
            iters_sample += it + 1
            age += 1
            if it + 1 > MODIFIED_ITERATIONS or age >= REFRESH_STEPS:
                need_factor = True
            for i in range(nd):
                a1[i] = (u1[i] - u_t[i]) * c_a
                v1[i] = v_t[i] + gg * h * a1[i]
            if f0 == 3:
                v1[2] = cmd[n + 1, 1]
                a1[2] = cmd[n + 1, 2]
            if n_toggle >= 4 or contact_mode == 0:
                break
            if active:
                if lam0 < 0.0:  # holding the point would need a pull: release
                    active = False
                    n_toggle += 1
                    continue
                break
            ec, xi_c, gap, nx, ny, poss = closest_point(u1, n_el, l0, px, py, e_c + xi_c, work)
            if poss and gap < 0.0:
                active = True
                e_c = ec
                n_toggle += 1
                if first_contact < 0.0:
                    frac = gap_prev / (gap_prev - gap) if gap_prev > gap else 1.0
                    first_contact = n * h + h * min(max(frac, 0.0), 1.0)
                continue
            e_c = ec
            gap_prev = gap if poss else 1e300
            break
        # accept the step
        for i in range(nd):
            u[i] = u1[i]
            v[i] = v1[i]
            a[i] = a1[i]
        assemble(u, v, n_el, l0, ea, ei, beta_r, f0, 0.0, 0.0, f_old, ab, False, scratch)
        for i in range(nd):
            f_old[i] -= fgrav[i]
        if f0 == 2:
            f_old[2] += ks * (u[2] - theta_l - cmd[n + 1, 0]) + cs * (v[2] - cmd[n + 1, 1])
        if active:
            # the reaction acts at the α level (as in the linear simulator): not part of F
            in_contact += 1
            gap_prev = 0.0
            s_c = (e_c + xi_c) * l0 if contact_mode == 1 else xi_stick * l0
        countdown -= 1
        if countdown == 0:
            countdown = substeps
            sample += 1
            out[sample, 0] = moment_at(u, s1, n_el, l0, ei)
            out[sample, 1] = moment_at(u, s2, n_el, l0, ei)
            out[sample, 2] = u[2]
            last = 3 * n_el
            out[sample, 3] = -u[last] * math.sin(u[2]) + u[last + 1] * math.cos(u[2])
            out[sample, 4] = lam0 if active else 0.0
            out[sample, 5] = in_contact / substeps
            out[sample, 6] = s_c if active else math.nan
            out[sample, 7] = iters_sample / substeps
            in_contact = 0
            iters_sample = 0
            if record:
                for i in range(nd):
                    states_u[sample, i] = u[i]
                    states_v[sample, i] = v[i]
    return 0, first_contact
