"""The batch driver's per-sample recurrences, compiled (numba): the four low-pass filters,
and the phase walk (the free-motion residue, the impact test and the settle / release /
re-arm logic) over a block's samples.

The vectorised batch driver (:class:`beaksense.estimation.pipeline.BatchPipeline`) runs
the filters with ``scipy.signal.lfilter`` (~4 ns per sample and channel, then a copy into
the outputs), finds the impacts with one pass of the free-motion filters over a block and
a correction per free-motion segment, and the releases with a search over the release
candidates; that is ~20 NumPy calls per contact, which on a recording with one grasp
every few seconds costs as much as the arithmetic. These loops do the same per sample in
machine code, with the arithmetic of the streaming path:

* :func:`filter_block`: y = a y + (1 − a) u for Γ1, Γ2 and θu = θm + θl, and the attitude
  filter of θl, written straight into the output columns
  (:class:`~beaksense.estimation.lowpass.SignalFilters`, paper IV-B);
* :func:`walk_phases`: the free-motion model of
  :class:`~beaksense.model.free_motion.FreeMotionPredictor` stepped in transposed direct
  form II from static equilibrium at the start of each free segment, Γ1 − Γ1^p against
  the impact threshold γ on valid samples (paper IV-A), the settle and re-arm counts, and
  the release test on the filtered force (computed beforehand, vectorised).

The walk only fills the phase and residue columns and lists the instants at which an
event opens, starts estimating and closes (``marks``: ``4·index + kind``, kinds
:data:`IMPACT`, :data:`ESTIMATING_START`, :data:`RELEASE`); the driver makes the events
from them. The state of both loops comes in and goes out in small arrays, so blocks chain
exactly as in the NumPy path, which stays the reference (``tests/test_batch_compiled.py``
checks the two agree).

Importing this module imports numba (the optional ``fast`` extra); the first call
compiles the loops, and ``cache=True`` keeps the machine code on disk for later processes.
"""

from __future__ import annotations

import math

import numba

#: Phase codes (the values of :class:`beaksense.estimation.pipeline.Phase`).
FREE, SETTLING, ESTIMATING, RELEASED = 1, 2, 3, 4
#: Kinds of the marks the kernel lists (``mark = 4·index + kind``).
IMPACT, ESTIMATING_START, RELEASE = 0, 1, 2
#: Reason codes (the values of :class:`beaksense.estimation.contact.Reason`).
VALID, NON_FINITE_INPUT, FORCE_NOT_POSITIVE = 0, 2, 3
OUTSIDE_GRASP_ZONE, DEFLECTION_OVER_LIMIT, NOT_STEADY = 4, 5, 6


@numba.njit(cache=True, nogil=True)
def filter_block(
    gamma1, gamma2, theta_m, theta_l, f1, f2, fth, theta_model, state, coef
):  # pragma: no cover - compiled
    """The four low-pass filters over one block, from the state ``state``.

    Parameters
    ----------
    gamma1, gamma2, theta_m, theta_l : float64 arrays
        Γ1, Γ2 [N·m], θm, θl [rad] of the block (held where invalid).
    f1, f2, fth : float64 arrays (out)
        Filtered Γ1, Γ2 [N·m] and θu = θm + θl [rad].
    theta_model : float64 array (out)
        θm + filtered θl [rad], the attitude of the free-motion model.
    state : float64 array (in/out)
        [y1, y2, yθu, yθl], the filters' outputs at the previous sample.
    coef : float64 array
        [1 − a, a, 1 − a_l, a_l] (a = exp(−ωc T); a_l = 0, 1 − a_l = 1 with the attitude
        filter off).
    """
    b0, a, bl, al = coef[0], coef[1], coef[2], coef[3]
    y1, y2, yth, yl = state[0], state[1], state[2], state[3]
    for k in range(gamma1.shape[0]):
        tl = theta_l[k]
        y1 = b0 * gamma1[k] + a * y1
        y2 = b0 * gamma2[k] + a * y2
        yth = b0 * (theta_m[k] + tl) + a * yth
        yl = bl * tl + al * yl
        f1[k] = y1
        f2[k] = y2
        fth[k] = yth
        theta_model[k] = theta_m[k] + yl
    state[0], state[1], state[2], state[3] = y1, y2, yth, yl


#: Layout of :func:`walk_block`'s ``coef``: the free-motion filters (b_θ0..4, b_g0..4,
#: a1..4), then these constants by name.
WALK_CONSTANTS = (
    "threshold_nm",  # γ
    "gravity_m_s2",  # g
    "gravity_arm_kg",  # B(0) = ρL²/2 of the free-motion model
    "gravity_per_length_n_m",  # ρ g (0 for the K = 0 baseline)
    "half_l2",  # L²/2                                          (eq. 10)
    "x2_arm",  # x2 (L − x2/2)                                  (eq. 11)
    "x2_m",
    "three_l",  # 3 L
    "tip_force",  # 1 / (6 EI)
    "tip_gravity",  # L⁴ / (8 EI)
    "deflection_limit_m",
    "zone_low_m",
    "zone_high_m",
    "steady_fraction",
    "release_force_n",
)
#: Columns of :func:`walk_block`'s ``stats`` rows (then one count per reason code).
STAT_VALID, STAT_LAST_VALID, STAT_COUNTS = 0, 1, 2
N_REASONS = 10


@numba.njit(cache=True, nogil=True)
def walk_block(
    phase,
    residue,
    point,
    force_out,
    reason,
    theta,
    cos_model,
    gamma1,
    f1,
    f2,
    cos_fth,
    ok,
    marks,
    stats,
    istate,
    fstate,
    coef,
):  # pragma: no cover - compiled
    """Walk the phases of one block of samples (all with a usable reading) and estimate.

    Per sample: the loads of eqs. 10–11 on the filtered moments; in the free phase the
    free-motion residue and the impact test; while estimating the release test, eq. 12
    and the checks of :meth:`~beaksense.estimation.contact.ContactEstimator.evaluate`
    in its order, and the tally of the event's estimates.

    Parameters
    ----------
    phase : int8 array (out)
        Phase code of each sample.
    residue : float64 array (out)
        Γ1 − Γ1^p [N·m] of each free sample (the impact sample included); NaN elsewhere.
    point, force_out : float64 arrays (out)
        x_c,e [m] and F_c,e [N] of each estimating sample; NaN elsewhere.
    reason : int8 array (out)
        Reason code of each estimating sample; others untouched.
    theta, cos_model : float64 arrays
        θu of the free-motion model [rad] and its cosine.
    gamma1 : float64 array
        Γ1 [N·m] (held where the reading was invalid).
    f1, f2, cos_fth : float64 arrays
        Filtered Γ1, Γ2 [N·m] and the cosine of the filtered θu.
    ok : bool array
        True where the reading was valid.
    marks : int64 array (out)
        Room for the marks, at least 3·len + 3.
    stats : int64 array (out), shape (len + 1, 2 + N_REASONS)
        Per estimating span, in order: valid estimates, block index of the last valid one,
        estimates per reason code.
    istate : int64 array (in/out)
        [phase, sample index the phase lasts until (block-relative), settle samples,
        re-arm samples, marks written (out), spans written (out)].
    fstate : float64 array (in/out)
        [θ0, g cos θ0, static moment, z0, z1, z2, z3] of the free-motion model, then
        F_c,e of the sample before the block.
    coef : float64 array
        The free-motion filters and :data:`WALK_CONSTANTS`.
    """
    n = phase.shape[0]
    ph = istate[0]
    until = istate[1]
    settle = istate[2]
    rearm = istate[3]
    nm = 0
    ns = 0
    theta0, ug0, static = fstate[0], fstate[1], fstate[2]
    z0, z1, z2, z3 = fstate[3], fstate[4], fstate[5], fstate[6]
    previous = fstate[7]
    t0, t1, t2, t3, t4 = coef[0], coef[1], coef[2], coef[3], coef[4]
    g0, g1, g2, g3, g4 = coef[5], coef[6], coef[7], coef[8], coef[9]
    a1, a2, a3, a4 = coef[10], coef[11], coef[12], coef[13]
    gamma, gravity, arm, rho_g = coef[14], coef[15], coef[16], coef[17]
    half_l2, x2_arm, x2, three_l = coef[18], coef[19], coef[20], coef[21]
    tip_force, tip_gravity, limit = coef[22], coef[23], coef[24]
    low, high, steady, release_force = coef[25], coef[26], coef[27], coef[28]
    if ph == ESTIMATING:  # a span open from the previous block
        ns = 1
        for c in range(stats.shape[1]):
            stats[0, c] = 0
    for k in range(n):
        kei = cos_fth[k] * rho_g  # K·EI = ρ g cos θu
        torque = kei * half_l2 + f1[k]  # (eq. 10)
        force = (f1[k] - f2[k] + kei * x2_arm) / x2  # (eq. 11)
        if ph == SETTLING:
            if k >= until:
                ph = ESTIMATING
                marks[nm] = 4 * k + ESTIMATING_START
                nm += 1
                for c in range(stats.shape[1]):
                    stats[ns, c] = 0
                ns += 1
        elif ph == RELEASED and k >= until:  # re-arm: a free segment at static equilibrium
            ph = FREE
            theta0 = theta[k]
            ug0 = gravity * math.cos(theta0)
            static = -arm * ug0
            z0 = z1 = z2 = z3 = 0.0
        if ph == FREE:
            ut = theta[k] - theta0
            uu = gravity * cos_model[k] - ug0
            y = t0 * ut + g0 * uu + z0
            z0 = t1 * ut + g1 * uu - a1 * y + z1
            z1 = t2 * ut + g2 * uu - a2 * y + z2
            z2 = t3 * ut + g3 * uu - a3 * y + z3
            z3 = t4 * ut + g4 * uu - a4 * y
            r = gamma1[k] - (y + static)
            residue[k] = r
            point[k] = math.nan
            force_out[k] = math.nan
            if ok[k] and (r > gamma or r < -gamma):  # impact (paper IV-A)
                ph = SETTLING
                until = k + settle
                marks[nm] = 4 * k + IMPACT
                nm += 1
        else:
            residue[k] = math.nan
        if ph == ESTIMATING:
            if ok[k] and force < release_force:
                ph = RELEASED
                until = k + rearm
                marks[nm] = 4 * k + RELEASE
                nm += 1
                point[k] = math.nan
                force_out[k] = math.nan
            else:  # eq. 12 and the checks, the first failing one wins
                code = VALID
                f = force
                if not (torque - torque == 0.0 and force - force == 0.0):  # not finite
                    x = math.nan
                    f = math.nan
                    code = NON_FINITE_INPUT
                else:
                    x = torque / force if force != 0.0 else math.nan  # (eq. 12)
                    if not ok[k]:
                        code = NON_FINITE_INPUT
                    elif force <= 0.0:
                        code = FORCE_NOT_POSITIVE
                    elif not (low <= x <= high):
                        code = OUTSIDE_GRASP_ZONE
                    else:
                        tip = force * x * x * (three_l - x) * tip_force
                        tip -= kei * tip_gravity
                        if tip > limit or tip < -limit:
                            code = DEFLECTION_OVER_LIMIT
                        elif not (abs(force - previous) <= steady * force):
                            code = NOT_STEADY
                point[k] = x
                force_out[k] = f
                reason[k] = code
                row = ns - 1
                stats[row, STAT_COUNTS + code] += 1
                if code == VALID:
                    stats[row, STAT_VALID] += 1
                    stats[row, STAT_LAST_VALID] = k
        elif ph != FREE:
            point[k] = math.nan
            force_out[k] = math.nan
        phase[k] = ph
        previous = force
    istate[0] = ph
    istate[1] = until
    istate[4] = nm
    istate[5] = ns
    fstate[0], fstate[1], fstate[2] = theta0, ug0, static
    fstate[3], fstate[4], fstate[5], fstate[6] = z0, z1, z2, z3
    fstate[7] = previous
