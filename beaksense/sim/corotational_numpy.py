"""The co-rotational beak's NumPy path: element assembly and the time loop, vectorised.

The same arithmetic as the compiled per-step kernel
(:mod:`beaksense.sim.corotational_kernel`), written with whole-array NumPy operations so
that :class:`beaksense.sim.corotational.CorotationalBeak` runs without numba
(``kernel="numpy"``) and the static solutions need no compilation; the two are tested to
give the same run (tests/test_sim_nonlinear.py). The formulation is in the docstring of
:mod:`beaksense.sim.corotational`.
"""

from __future__ import annotations

import math
from typing import Any, Literal, cast, overload

import numpy as np
from numpy.typing import NDArray

from beaksense.sim import corotational_kernel as ck

#: The model these functions take: a :class:`beaksense.sim.corotational.CorotationalBeak`
#: (its geometry, stiffness and DOF layout; typed loosely: that module imports this one).
Beak = Any


def python_original(func):  # type: ignore[no-untyped-def]
    """The plain-Python original of a kernel function (no compilation for one-off calls)."""
    return getattr(func, "py_func", func)


def contact_geometry(
    model: Beak,
    u: NDArray[np.float64],
    target: NDArray[np.float64],
    stick_s_m: float | None,
) -> tuple[float, float, list[NDArray[np.float64]], list[float]]:
    """(normal gap, s_c, constraint rows on the free DOFs, constraint values)."""
    work = np.empty(6)
    grad = np.empty(6)
    px, py = float(target[0]), float(target[1])
    rows: list[NDArray[np.float64]] = []
    vals: list[float] = []

    def row(e: int, g6: NDArray[np.float64]) -> NDArray[np.float64]:
        full = np.zeros(model.n_dofs)
        full[3 * e : 3 * e + 6] = g6
        return full[model.f0 :].copy()

    if stick_s_m is None:
        e, xi, gap, nx, ny, possible = python_original(ck.closest_point)(
            u, model.n_el, model.l0, px, py, -1, work
        )
        if not possible:
            return math.inf, math.nan, [], []
        python_original(ck.point_gradient)(u, e, xi, model.l0, nx, ny, grad)
        rows.append(row(e, grad))
        vals.append(gap)
        return gap, (e + xi) * model.l0, rows, vals
    e = min(int(stick_s_m / model.l0), model.n_el - 1)
    xi = stick_s_m / model.l0 - e
    python_original(ck.curve_point)(u, e, xi, model.l0, work)
    tn = math.hypot(work[2], work[3])
    tx, ty = work[2] / tn, work[3] / tn
    nx, ny = -ty, tx
    gap = (work[0] - px) * nx + (work[1] - py) * ny
    along = (work[0] - px) * tx + (work[1] - py) * ty
    for dx, dy, value in ((nx, ny, gap), (tx, ty, along)):
        python_original(ck.point_gradient)(u, e, xi, model.l0, dx, dy, grad)
        rows.append(row(e, grad))
        vals.append(value)
    return gap, stick_s_m, rows, vals


# --- the vectorised NumPy path ---------------------------------------------------------
def _wrap(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Angles wrapped to (−π, π] like :func:`beaksense.sim.corotational_kernel.wrap_angle`."""
    return np.where(x > math.pi, x - 2 * math.pi, np.where(x <= -math.pi, x + 2 * math.pi, x))


@overload
def assemble_numpy(
    model: Beak,
    u: NDArray[np.float64],
    v: NDArray[np.float64],
    want_matrix: Literal[True],
    c_k: float,
    c_c: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64], float]: ...
@overload
def assemble_numpy(
    model: Beak,
    u: NDArray[np.float64],
    v: NDArray[np.float64],
    want_matrix: bool,
    c_k: float,
    c_c: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None, float]: ...
def assemble_numpy(
    model: Beak,
    u: NDArray[np.float64],
    v: NDArray[np.float64],
    want_matrix: bool,
    c_k: float,
    c_c: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None, float]:
    """(f_int + f_damping on all DOFs, c_k K_t + c_c C in lower band storage, strain energy)."""
    l0, ea, ei, br = model.l0, model.ea, model.ei, model.beta_rayleigh
    X, Y, T = u[0::3], u[1::3], u[2::3]
    dx, dy = np.diff(X), np.diff(Y)
    length = np.hypot(dx, dy)
    c, s = dx / length, dy / length
    beta = np.arctan2(dy, dx)
    t1 = _wrap(T[:-1] - beta)
    t2 = _wrap(T[1:] - beta)
    eps = (length - l0) / l0
    nf_ = ea * eps
    kb, ka = ei / l0, ea / l0
    m1 = kb * (4 * t1 + 2 * t2)
    m2 = kb * (2 * t1 + 4 * t2)
    energy = float(np.sum(0.5 * ea * l0 * eps**2 + kb * (2 * t1**2 + 2 * t1 * t2 + 2 * t2**2)))
    zero = np.zeros_like(c)
    one = np.ones_like(c)
    r = np.stack([-c, -s, zero, c, s, zero], axis=1)
    z = np.stack([s, -c, zero, -s, c, zero], axis=1)
    sl, cl = s / length, c / length
    b1 = np.stack([-sl, cl, one, sl, -cl, zero], axis=1)
    b2 = np.stack([-sl, cl, zero, sl, -cl, one], axis=1)
    n_el = model.n_el
    idx = 3 * np.arange(n_el)[:, None] + np.arange(6)[None, :]
    ve = v[idx]
    du = np.sum(r * ve, axis=1)
    d1 = np.sum(b1 * ve, axis=1)
    d2 = np.sum(b2 * ve, axis=1)
    fn = nf_ + br * ka * du
    fm1 = m1 + br * kb * (4 * d1 + 2 * d2)
    fm2 = m2 + br * kb * (2 * d1 + 4 * d2)
    fe = fn[:, None] * r + fm1[:, None] * b1 + fm2[:, None] * b2
    f = np.zeros(u.size)
    np.add.at(f, idx, fe)
    if not want_matrix:
        return f, None, energy

    def outer(p: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.float64]:
        return p[:, :, None] * q[:, None, :]

    mat = ka * outer(r, r) + kb * (
        4 * outer(b1, b1) + 2 * (outer(b1, b2) + outer(b2, b1)) + 4 * outer(b2, b2)
    )
    geo = (nf_ / length)[:, None, None] * outer(z, z) + ((m1 + m2) / length**2)[:, None, None] * (
        outer(r, z) + outer(z, r)
    )
    ke = (c_k + c_c * br) * mat + c_k * geo
    f0 = model.f0
    nfree = u.size - f0
    ab = np.zeros((ck.BAND + 1, nfree))
    for a_ in range(6):
        for b_ in range(a_ + 1):
            gb = idx[:, b_]
            keep = gb >= f0
            np.add.at(ab, (a_ - b_, gb[keep] - f0), ke[keep, a_, b_])
    return f, ab, energy


def run_steps_numpy(
    model: Beak,
    consts: NDArray[np.float64],
    n_el: int,
    f0: int,
    substeps: int,
    contact_mode: int,
    max_iter: int,
    mdiag: NDArray[np.float64],
    moff: NDArray[np.float64],
    massless: NDArray[np.float64],
    fgrav: NDArray[np.float64],
    cmd: NDArray[np.float64],
    u: NDArray[np.float64],
    v: NDArray[np.float64],
    a: NDArray[np.float64],
    out: NDArray[np.float64],
    states_u: NDArray[np.float64],
    states_v: NDArray[np.float64],
) -> tuple[int, float]:
    """The vectorised NumPy twin of :func:`beaksense.sim.corotational_kernel.run_steps`."""
    from scipy.linalg import cho_solve_banded, cholesky_banded

    l0 = consts[ck.C_L0]
    h, am, af = consts[ck.C_H], consts[ck.C_AM], consts[ck.C_AF]
    bb, gg = consts[ck.C_BETA], consts[ck.C_GAMMA]
    ks, cs, theta_l = consts[ck.C_KS], consts[ck.C_CS], consts[ck.C_THETA_L]
    P = np.array([consts[ck.C_PX], consts[ck.C_PY]])
    tol, xi_stick = consts[ck.C_TOL], consts[ck.C_XI_STICK]
    s1, s2 = consts[ck.C_S1], consts[ck.C_S2]
    nd = u.size
    n_steps = cmd.shape[0] - 1
    c_a = 1.0 / (bb * h * h)
    c_v = gg / (bb * h)
    record = states_u.shape[0] > 0
    stick_s = xi_stick * l0 if contact_mode == 2 else None

    def mass_times(x: NDArray[np.float64]) -> NDArray[np.float64]:
        y = mdiag * x
        y[:-3] += moff[:-3] * x[3:]
        y[3:] += moff[:-3] * x[:-3]
        return y

    mass_band = np.zeros((ck.BAND + 1, nd - f0))
    mass_band[0] = mdiag[f0:]
    mass_band[3, :-3] = moff[f0:-3]

    def forces(uu: NDArray[np.float64], vv: NDArray[np.float64], cmd_row: NDArray[np.float64]):  # type: ignore[no-untyped-def]
        f, _, _ = assemble_numpy(model, uu, vv, False, 0.0, 0.0)
        f = f - fgrav
        if f0 == 2:
            f[2] += ks * (uu[2] - theta_l - cmd_row[0]) + cs * (vv[2] - cmd_row[1])
        return f

    f_old = forces(u, v, cmd[0])
    active = False
    gap_prev = math.inf
    if contact_mode != 0:
        gap_prev = contact_geometry(model, u, P, None)[0]
    first_contact = -1.0
    in_contact = 0
    sample = 0
    countdown = substeps
    iters_sample = 0
    s_c = math.nan
    lam = np.zeros(2)
    need_factor = True
    age = 0
    factor = mass_band
    for n in range(n_steps):
        u_t = u + h * v + h * h * (0.5 - bb) * a
        v_t = v + h * (1.0 - gg) * a
        th1 = theta_l + cmd[n + 1, 0]
        n_toggle = 0
        while True:
            u1 = np.where(massless > 0, u + h * v, u_t + bb * h * h * a)
            u1[0] = u1[1] = 0.0
            if f0 == 3:
                u1[2] = th1
            lam[:] = 0.0
            converged = False
            it = 0
            prev_big = 0.0
            slipped = False
            for it in range(max_iter):
                a1 = (u1 - u_t) * c_a
                v1 = v_t + gg * h * a1
                if f0 == 3:
                    v1[2], a1[2] = cmd[n + 1, 1], cmd[n + 1, 2]
                refactor = need_factor or it >= ck.MODIFIED_ITERATIONS
                fint, ab, _ = assemble_numpy(model, u1, v1, refactor, 1.0 - af, (1.0 - af) * c_v)
                fi = fint - fgrav
                if f0 == 2:
                    fi[2] += ks * (u1[2] - theta_l - cmd[n + 1, 0]) + cs * (v1[2] - cmd[n + 1, 1])
                res = (
                    (1 - am) * mass_times(a1)
                    + am * mass_times(a)
                    + (1 - af) * fi
                    + af * (1.0 - massless) * f_old
                )[f0:]
                if refactor:
                    assert ab is not None
                    ab = ab + (1 - am) * c_a * mass_band
                    if f0 == 2:
                        ab[0, 0] += (1 - af) * (ks + cs * c_v)
                    try:
                        factor = cholesky_banded(ab, lower=True)
                    except np.linalg.LinAlgError:
                        return -1_000_000_000 - n, first_contact
                    need_factor = False
                    age = 0
                dq = cho_solve_banded((factor, True), -res)
                if active:
                    _gap, _s, rows, vals = contact_geometry(model, u1, P, stick_s)
                    if not rows:  # the contact slid off the end of the beam
                        slipped = True
                        break
                    G = np.array(rows)
                    weight = np.where(massless[f0:] > 0, 1.0 - af, 1.0)
                    Z = cho_solve_banded((factor, True), (G * weight).T)
                    lam_vec = -np.linalg.solve(G @ Z, np.array(vals) + G @ dq)
                    dq = dq + Z @ lam_vec
                    lam[: lam_vec.size] = lam_vec
                u1[f0:] += dq
                big = float(np.max(np.abs(dq)))
                if python_original(ck.converged_update)(big, prev_big, it, tol):
                    converged = True
                    break
                prev_big = big
            if slipped:
                return -2_000_000_000 - n, first_contact
            if not converged:
                return -1 - n, first_contact
            iters_sample += it + 1
            age += 1
            if it + 1 > ck.MODIFIED_ITERATIONS or age >= ck.REFRESH_STEPS:
                need_factor = True
            a1 = (u1 - u_t) * c_a
            v1 = v_t + gg * h * a1
            if f0 == 3:
                v1[2], a1[2] = cmd[n + 1, 1], cmd[n + 1, 2]
            if n_toggle >= 4 or contact_mode == 0:
                break
            if active:
                if lam[0] < 0.0:
                    active = False
                    n_toggle += 1
                    continue
                break
            gap = contact_geometry(model, u1, P, None)[0]
            if gap < 0.0:
                active = True
                n_toggle += 1
                if first_contact < 0.0:
                    frac = gap_prev / (gap_prev - gap) if gap_prev > gap else 1.0
                    first_contact = n * h + h * min(max(frac, 0.0), 1.0)
                continue
            gap_prev = gap
            break
        u[:], v[:], a[:] = u1, v1, a1
        f_old = forces(u, v, cmd[n + 1])
        if active:
            in_contact += 1
            gap_prev = 0.0
            s_c = (  # active: contact_mode 1, or 2 with its sticking point
                contact_geometry(model, u, P, stick_s)[1]
                if contact_mode == 1
                else cast(float, stick_s)
            )
        countdown -= 1
        if countdown == 0:
            countdown = substeps
            sample += 1
            out[sample, 0] = model.moment(u, s1)
            out[sample, 1] = model.moment(u, s2)
            out[sample, 2] = u[2]
            out[sample, 3] = model.tip_deflection(u)
            out[sample, 4] = lam[0] if active else 0.0
            out[sample, 5] = in_contact / substeps
            out[sample, 6] = s_c if active else math.nan
            out[sample, 7] = iters_sample / substeps
            in_contact = 0
            iters_sample = 0
            if record:
                states_u[sample], states_v[sample] = u, v
    return 0, first_contact


__all__ = ["assemble_numpy", "contact_geometry", "python_original", "run_steps_numpy"]
