"""The generalised-α step loop of :func:`beaksense.sim.integrator.run_kernel`, compiled.

The same arithmetic as the pure path (the module docstring of
:mod:`beaksense.sim.integrator` gives the scheme and the contact constraint), written as
explicit loops over the banded matrices so that numba compiles the whole march into one
machine-code function: the banded products K·x and M·x (half-bandwidth 3), the two
triangular solves with the banded Cholesky factor of the iteration matrix (the factor of
LAPACK ``dpbtrf``, upper storage, S = Uᵀ U), the scalar fixed point of the gravity load on
a free hub and the one-constraint complementarity step. The per-step cost falls from
~9 NumPy/LAPACK calls (a few µs of call overhead each) to the arithmetic itself.

Only the order of the floating-point sums differs from the pure path (BLAS/LAPACK): the
outputs agree to round-off, which ``tests/test_sim_kernel_compiled.py`` checks.

Importing this module imports numba (an optional dependency, the ``fast`` extra), and the
first call compiles the kernel once; ``cache=True`` keeps the machine code on disk, so
later processes load it instead of compiling.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

#: Half-bandwidth of the Hermite beam matrices (the kernel is written for it).
KD = 3


@numba.njit(cache=True, nogil=True)
def _diagonals(ab, scale):  # pragma: no cover - compiled
    """D[k, j] = scale · A[j, j + k − 3] (0 outside A) of a symmetric upper-banded ab."""
    n = ab.shape[1]
    D = np.zeros((2 * KD + 1, n))
    for j in range(n):
        for k in range(-KD, KD + 1):
            i = j + k
            if 0 <= i < n:
                D[k + KD, j] = scale * (ab[KD + j - i, i] if i > j else ab[KD + i - j, j])
    return D


@numba.njit(cache=True, nogil=True)
def _band_apply(D, xp, y):  # pragma: no cover - compiled
    """y += A x, with D from :func:`_diagonals` and x zero-padded by KD on both sides."""
    for j in range(y.shape[0]):
        y[j] += (
            D[0, j] * xp[j]
            + D[1, j] * xp[j + 1]
            + D[2, j] * xp[j + 2]
            + D[3, j] * xp[j + 3]
            + D[4, j] * xp[j + 4]
            + D[5, j] * xp[j + 5]
            + D[6, j] * xp[j + 6]
        )


@numba.njit(cache=True, nogil=True)
def _factor_coefficients(U):  # pragma: no cover - compiled
    """Scaled triangular coefficients of S = Uᵀ U (U upper banded, LAPACK dpbtrf):
    row 0 = 1/U[j, j]; rows 1–3 = U[j−k, j]/U[j, j] (forward); rows 4–6 = U[i, i+k]/U[i, i]
    (backward)."""
    n = U.shape[1]
    T = np.zeros((2 * KD + 1, n))
    for j in range(n):
        T[0, j] = 1.0 / U[KD, j]
    for j in range(n):
        for k in range(1, KD + 1):
            if j - k >= 0:
                T[k, j] = U[KD - k, j] * T[0, j]
            if j + k < n:
                T[KD + k, j] = U[KD - k, j + k] * T[0, j]
    return T


@numba.njit(cache=True, nogil=True)
def _cholesky_solve(T, wp):  # pragma: no cover - compiled
    """Overwrite the padded vector wp (data in wp[KD:KD+n], zeros around) with S⁻¹ wp."""
    n = T.shape[1]
    # Uᵀ y = r (forward); the term in y[j−1] last (the dependency chain)
    for j in range(n):
        p = j + KD
        t = wp[p] * T[0, j] - T[3, j] * wp[p - 3] - T[2, j] * wp[p - 2]
        wp[p] = t - T[1, j] * wp[p - 1]
    # U x = y (backward)
    for i in range(n - 1, -1, -1):
        p = i + KD
        t = wp[p] * T[0, i] - T[6, i] * wp[p + 3] - T[5, i] * wp[p + 2]
        wp[p] = t - T[4, i] * wp[p + 1]


@numba.njit(cache=True, nogil=True)
def _dot(x, yp):  # pragma: no cover - compiled
    """x · y for x of length n and y padded by KD (data in yp[KD:KD+n])."""
    s = 0.0
    for i in range(x.shape[0]):
        s += x[i] * yp[i + KD]
    return s


@numba.njit(cache=True, nogil=True)
def _march(
    scheme,
    Kb,
    Mb,
    U,
    load_vec,
    load_scale,
    head0,
    head1,
    q0,
    v0,
    a0,
    n_steps,
    substeps,
    probe_matrix,
    c_start,
    c_w,
    surf,
    gap0,
    hub,
    obj,
    probes,
    force,
    frac,
    states_q,
    states_v,
):  # pragma: no cover - compiled
    """March ``n_steps`` steps from (q0, v0, a0); fill the sample arrays.

    ``scheme`` = (h, αm, αf, β, γ, β_R, c_0 − β_R k_0); ``load_scale`` is empty on a free
    hub; ``c_w`` is empty without a constraint; ``hub`` = (θl, g, ∫ρx dx) or empty;
    ``states_q`` has zero rows unless the states are recorded. Returns the first contact
    instant [s] (NaN if none). ``obj`` = (C, τ, surface at t = 0) of a compliant object
    (C = 0: rigid). Vectors are held zero-padded by KD on both sides (entry i
    at index i + KD) so that the banded loops need no bounds tests.
    """
    h, am, af, b, g, br, corr0 = (
        scheme[0],
        scheme[1],
        scheme[2],
        scheme[3],
        scheme[4],
        scheme[5],
        scheme[6],
    )
    n = q0.shape[0]
    n_probes = probe_matrix.shape[0]
    c_q_v = h
    c_q_a = h * h * (0.5 - b)
    c_v_a = h * (1.0 - g)
    d_v = (1 - af) * h + br
    d_a = (1 - af) * c_q_a + br * (1 - af) * c_v_a
    e_a = (1 - af) * c_v_a
    c_new_q = b * h * h
    c_new_v = g * h
    has_hub = hub.shape[0] > 0
    has_constraint = c_w.shape[0] > 0
    record = states_q.shape[0] > 0
    c_stop = c_start + c_w.shape[0]

    DK = _diagonals(Kb, -1.0)
    DM = _diagonals(Mb, -am)
    T = _factor_coefficients(U)
    size = n + 2 * KD
    q = np.zeros(size)
    v = np.zeros(size)
    a = np.zeros(size)
    y_q = np.zeros(size)
    y_v = np.zeros(size)
    y_k = np.zeros(size)
    r = np.zeros(size)
    for i in range(n):
        q[i + KD], v[i + KD], a[i + KD] = q0[i], v0[i], a0[i]

    # contact: z = S⁻¹ gᵀ
    z = np.zeros(size)
    lam_scale = 0.0
    lam_scale_spring = 0.0
    if has_constraint:
        for i in range(c_start, c_stop):
            z[i + KD] = c_w[i - c_start]
        _cholesky_solve(T, z)
        gz = 0.0
        for i in range(c_start, c_stop):
            gz += z[i + KD] * c_w[i - c_start]
        lam_scale = -1.0 / (c_new_q * gz + obj[0] + obj[1] * c_new_v * gz)
        lam_scale_spring = -1.0 / (c_new_q * gz + obj[0])
    gap_prev = gap0
    compliant = obj[0] > 0.0
    obj_tau = obj[1]
    surf_prev = obj[2]

    # free hub: two back-solves and the tracked projections m·q, m·v, m·a
    theta_l = 0.0
    grav = 0.0
    first_moment = 0.0
    y_m = np.zeros(size)
    y_e = np.zeros(size)
    ym0 = y00 = mym = my0 = mq = mv = ma = w_prev = c_g = d_g = 0.0
    if has_hub:
        theta_l, grav, first_moment = hub[0], hub[1], hub[2]
        for i in range(n):
            y_m[i + KD] = load_vec[i]
        _cholesky_solve(T, y_m)
        y_e[KD] = 1.0
        _cholesky_solve(T, y_e)
        ym0, y00 = y_m[KD], y_e[KD]
        mym, my0 = _dot(load_vec, y_m), _dot(load_vec, y_e)
        mq, mv, ma = _dot(load_vec, q), _dot(load_vec, v), _dot(load_vec, a)
        w_prev = mq - first_moment * q[KD]
        th0 = theta_l + q[KD]
        c_g, d_g = -grav * math.cos(th0), grav * math.sin(th0) * w_prev

    for p in range(n_probes):
        probes[0, p] = _dot(probe_matrix[p], q)
    if record:
        for i in range(n):
            states_q[0, i] = q[i + KD]
            states_v[0, i] = v[i + KD]

    first_contact = math.nan
    lam = 0.0
    in_contact_steps = 0
    sample = 0
    countdown = substeps
    for step in range(n_steps):
        for i in range(KD, n + KD):
            qi, vi, ai = q[i], v[i], a[i]
            y_q[i] = qi + c_q_v * vi + c_q_a * ai
            y_v[i] = vi + c_v_a * ai
            y_k[i] = qi + d_v * vi + d_a * ai
        if has_hub:
            for i in range(KD, n + KD):
                r[i] = 0.0
        else:
            s = load_scale[step]
            for i in range(n):
                r[i + KD] = s * load_vec[i]
        _band_apply(DK, y_k, r[KD : n + KD])  # r −= K y_k
        r[KD] += head0[step] - corr0 * (v[KD] + e_a * a[KD])
        r[KD + 1] += head1[step]
        if am != 0.0:
            _band_apply(DM, a, r[KD : n + KD])  # r −= αm M a
        _cholesky_solve(T, r)  # r is now the free acceleration
        if has_hub:
            phi_n = q[KD]
            y_phi = y_q[KD]
            base0 = r[KD]
            m_base = _dot(load_vec, r)
            mq_pred = mq + c_q_v * mv + c_q_a * ma + c_new_q * m_base
            for _ in range(2):
                phi1 = y_phi + c_new_q * (base0 + c_g * ym0 + d_g * y00)
                w1 = mq_pred + c_new_q * (c_g * mym + d_g * my0) - first_moment * phi1
                th = theta_l + (1 - af) * phi1 + af * phi_n
                c_g = -grav * math.cos(th)
                d_g = grav * math.sin(th) * ((1 - af) * w1 + af * w_prev)
            for i in range(KD, n + KD):
                r[i] += c_g * y_m[i] + d_g * y_e[i]
            ma_new = m_base + c_g * mym + d_g * my0
            mq = mq + c_q_v * mv + c_q_a * ma + c_new_q * ma_new
            mv = mv + c_v_a * ma + c_new_v * ma_new
            ma = ma_new
            w_prev = mq - first_moment * (y_phi + c_new_q * (base0 + c_g * ym0 + d_g * y00))
        for i in range(KD, n + KD):
            ai = r[i]
            q[i] = y_q[i] + c_new_q * ai
            v[i] = y_v[i] + c_new_v * ai
            a[i] = ai
        lam = 0.0
        if has_constraint:
            gap = -surf[step]
            for i in range(c_start, c_stop):
                gap += q[i + KD] * c_w[i - c_start]
            push = gap
            scale = lam_scale
            if compliant:  # the object's damper, while it is being compressed
                rate = -(surf[step] - surf_prev) / h
                for i in range(c_start, c_stop):
                    rate += v[i + KD] * c_w[i - c_start]
                if rate < 0.0:
                    push += obj_tau * rate
                else:
                    scale = lam_scale_spring
            surf_prev = surf[step]
            if push < 0.0:
                lam = push * scale
                for i in range(KD, n + KD):
                    zi = lam * z[i]
                    q[i] += c_new_q * zi
                    v[i] += c_new_v * zi
                    a[i] += zi
                if has_hub:
                    mq, mv, ma = _dot(load_vec, q), _dot(load_vec, v), _dot(load_vec, a)
                    w_prev = mq - first_moment * q[KD]
                in_contact_steps += 1
                if math.isnan(first_contact):
                    frac_step = gap_prev / (gap_prev - gap) if gap_prev > gap else 1.0
                    first_contact = step * h + h * min(max(frac_step, 0.0), 1.0)
                gap_prev = 0.0
            else:
                gap_prev = gap
        countdown -= 1
        if countdown == 0:
            countdown = substeps
            sample += 1
            for p in range(n_probes):
                probes[sample, p] = _dot(probe_matrix[p], q)
            force[sample] = lam
            frac[sample] = in_contact_steps / substeps
            in_contact_steps = 0
            if record:
                for i in range(n):
                    states_q[sample, i] = q[i + KD]
                    states_v[sample, i] = v[i + KD]
    return first_contact


def _f64(x: object) -> NDArray[np.float64]:
    return np.ascontiguousarray(x, dtype=np.float64)


def march(
    scheme: tuple[float, ...],
    stiffness_ab: NDArray[np.float64],
    mass_ab: NDArray[np.float64],
    factor_ab: NDArray[np.float64],
    load_vector: NDArray[np.float64],
    load_scale: NDArray[np.float64] | None,
    head_force: NDArray[np.float64],
    q0: NDArray[np.float64],
    v0: NDArray[np.float64],
    a0: NDArray[np.float64],
    n_steps: int,
    substeps: int,
    probe_matrix: NDArray[np.float64],
    constraint: tuple[int, NDArray[np.float64], NDArray[np.float64], float] | None,
    gap0: float,
    hub: tuple[float, float, float] | None,
    record_states: bool,
    obj: tuple[float, float] = (0.0, 0.0),
) -> tuple[
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    float | None,
    tuple[NDArray[np.float64], NDArray[np.float64]] | None,
]:
    """Run the compiled march; (probes, contact force [N], contact fraction, first contact
    time [s] or None, states or None), as the fields of ``KernelOutputs``.

    The arguments are those of ``run_kernel`` taken apart (``scheme`` = (h, αm, αf, β, γ,
    β_R, c_0 − β_R k_0)); ``gap0`` is the initial gap (checked ≥ 0 by the caller);
    ``obj`` = (C, τ) of a compliant object.
    """
    if stiffness_ab.shape[0] != KD + 1 or mass_ab.shape[0] != KD + 1:
        raise ValueError(f"the compiled kernel needs banded matrices of half-bandwidth {KD}")
    n = q0.size
    n_samples = n_steps // substeps
    probe_matrix = _f64(probe_matrix)
    probes = np.empty((n_samples + 1, probe_matrix.shape[0]))
    force = np.zeros(n_samples + 1)
    frac = np.zeros(n_samples + 1)
    rows = n_samples + 1 if record_states else 0
    states_q = np.empty((rows, n))
    states_v = np.empty((rows, n))
    empty = np.empty(0)
    if constraint is None:
        c_start, c_w, surf, surf0 = 0, empty, empty, 0.0
    else:
        c_start, c_w, surf = int(constraint[0]), _f64(constraint[1]), _f64(constraint[2])
        surf0 = float(constraint[3])
    head = np.asarray(head_force, dtype=np.float64)
    first = _march(
        _f64(scheme),
        _f64(stiffness_ab),
        _f64(mass_ab),
        _f64(factor_ab),
        _f64(load_vector),
        empty if load_scale is None else _f64(load_scale),
        _f64(head[:, 0]),
        _f64(head[:, 1]),
        _f64(q0),
        _f64(v0),
        _f64(a0),
        int(n_steps),
        int(substeps),
        probe_matrix,
        c_start,
        c_w,
        surf,
        float(gap0),
        empty if hub is None else _f64(hub),
        np.array([float(obj[0]), float(obj[1]), surf0]),
        probes,
        force,
        frac,
        states_q,
        states_v,
    )
    states = (states_q, states_v) if record_states else None
    return probes, force, frac, (None if math.isnan(first) else float(first)), states


__all__ = ["march"]
