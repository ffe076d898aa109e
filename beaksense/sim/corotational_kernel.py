"""Compiled step kernel of the co-rotational beam (scalar loops, compiled with numba).

Every function here is written in the subset of Python that numba compiles (scalar loops
over preallocated arrays): the element loop (:func:`assemble`), the Newton stop and the
generalised-α march with the contact's active set (:func:`run_steps`). The functions they
call are in :mod:`beaksense.sim.corotational_geometry` (element frames, centre line,
closest point, moment) and :mod:`beaksense.sim.corotational_band` (banded Cholesky and
solves), all importable from here. With numba installed (``pip install beaksense[fast]``)
they are compiled on first use with ``cache=True`` (:mod:`beaksense.sim.corotational_jit`),
so later processes load the machine code from the cache instead of compiling. Without
numba they are plain Python (correct but slow); :mod:`beaksense.sim.corotational` then
uses its vectorised NumPy path instead.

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

from beaksense.sim.corotational_band import BAND, band_cholesky, band_solve, band_solve_multi
from beaksense.sim.corotational_geometry import (
    closest_point,
    curve_point,
    element_frame,
    moment_at,
    point_gradient,
    wrap_angle,
)
from beaksense.sim.corotational_jit import HAVE_NUMBA, kernel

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


@kernel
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


@kernel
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


@kernel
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


__all__ = [
    "BAND",
    "HAVE_NUMBA",
    "MODIFIED_ITERATIONS",
    "N_CONSTS",
    "REFRESH_STEPS",
    "assemble",
    "band_cholesky",
    "band_solve",
    "band_solve_multi",
    "closest_point",
    "converged_update",
    "curve_point",
    "element_frame",
    "moment_at",
    "point_gradient",
    "run_steps",
    "wrap_angle",
]
