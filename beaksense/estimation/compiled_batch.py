"""The batch driver's per-sample recurrences, compiled (numba): the four low-pass filters,
and the phase walk of free motion (the free-motion residue, the impact test and the
settle / re-arm counts) over a run of samples.

The vectorised batch driver (:class:`beaksense.estimation.pipeline.BatchPipeline`) runs
the filters with ``scipy.signal.lfilter`` (~4 ns per sample and channel, then a copy into
the outputs) and finds the impacts with one pass of the free-motion filters over a block
and a correction per free-motion segment; that is ~20 NumPy calls per contact, which on a
recording with one grasp every few seconds costs as much as the arithmetic. These loops do
the same per sample in machine code, with the arithmetic of the streaming path:

* :func:`filter_block`: y = a y + (1 − a) u for Γ1, Γ2 and θu = θm + θl, and the attitude
  filter of θl, written straight into the output columns
  (:class:`~beaksense.estimation.lowpass.SignalFilters`, paper IV-B);
* :func:`walk_block`: the free-motion model of
  :class:`~beaksense.model.free_motion.FreeMotionPredictor` stepped in transposed direct
  form II from static equilibrium at the start of each free segment, Γ1 − Γ1^p against
  the settle and re-arm counts, up to the first valid sample beyond the impact threshold
  γ (paper IV-A) or a contact's first estimating sample.

Those samples are the driver's, one at a time with the streaming path's own code: a
sample beyond γ is held until the next one tells an impact from a wild reading, and a
contact's samples go through eqs. 10–12, the release test and the plausibility rules of a
held contact, which decide each sample from the ones before it. The walk only fills the
phase and residue columns. The state of
both loops comes in and goes out in small arrays, so runs chain exactly as in the NumPy
path, which stays the reference (``tests/test_batch_compiled.py`` checks the two agree).
Both loops are twins of one reference function per equation, kept for speed and each
tested against it over random inputs: the filter recursion of
:func:`~beaksense.estimation.lowpass.lowpass_step` (``tests/test_lowpass.py``), the
free-motion model of :meth:`~beaksense.model.free_motion.FreeMotionPredictor.step` and the
impact rule of :func:`~beaksense.estimation.detection.beyond_threshold`
(``tests/test_batch_compiled.py``).

Importing this module imports numba (the optional ``fast`` extra); the first call
compiles the loops, and ``cache=True`` keeps the machine code on disk for later processes.
"""

from __future__ import annotations

import math

import numba

#: Phase codes (the values of :class:`beaksense.estimation.pipeline.Phase`).
FREE, SETTLING, ESTIMATING, RELEASED = 1, 2, 3, 4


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
)


@numba.njit(cache=True, nogil=True)
def walk_block(
    phase,
    residue,
    theta,
    cos_model,
    gamma1,
    ok,
    istate,
    fstate,
    coef,
):  # pragma: no cover - compiled
    """Walk the phases of a run of free, settling and released samples (all with a usable
    reading), up to the first valid free sample beyond the impact threshold or a contact's
    first estimating sample (the driver's, one at a time).

    Per sample: in the free phase the free-motion residue; the settle and re-arm counts.

    Parameters
    ----------
    phase : int8 array (out)
        Phase code of each sample walked.
    residue : float64 array (out)
        Γ1 − Γ1^p [N·m] of each free sample (the impact sample included); NaN elsewhere.
    theta, cos_model : float64 arrays
        θu of the free-motion model [rad] and its cosine.
    gamma1 : float64 array
        Γ1 [N·m] (held where the reading was invalid).
    ok : bool array
        True where the reading was valid.
    istate : int64 array (in/out)
        [phase, sample index the phase lasts until (run-relative), samples walked (out)].
    fstate : float64 array (in/out)
        [θ0, g cos θ0, static moment, z0, z1, z2, z3] of the free-motion model.
    coef : float64 array
        The free-motion filters and :data:`WALK_CONSTANTS`.
    """
    n = phase.shape[0]
    ph = istate[0]
    until = istate[1]
    stop = n
    theta0, ug0, static = fstate[0], fstate[1], fstate[2]
    z0, z1, z2, z3 = fstate[3], fstate[4], fstate[5], fstate[6]
    t0, t1, t2, t3, t4 = coef[0], coef[1], coef[2], coef[3], coef[4]
    g0, g1, g2, g3, g4 = coef[5], coef[6], coef[7], coef[8], coef[9]
    a1, a2, a3, a4 = coef[10], coef[11], coef[12], coef[13]
    gamma, gravity, arm = coef[14], coef[15], coef[16]
    for k in range(n):
        if ph == SETTLING:
            if k >= until:  # the contact's first estimating sample: the driver's
                stop = k
                break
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
            r = gamma1[k] - (y + static)
            if ok[k] and (r > gamma or r < -gamma):  # beyond γ (paper IV-A): the driver's
                stop = k  # (the model's state before the sample)
                break
            z0 = t1 * ut + g1 * uu - a1 * y + z1
            z1 = t2 * ut + g2 * uu - a2 * y + z2
            z2 = t3 * ut + g3 * uu - a3 * y + z3
            z3 = t4 * ut + g4 * uu - a4 * y
            residue[k] = r
        else:
            residue[k] = math.nan
        phase[k] = ph
    istate[0] = ph
    istate[1] = until
    istate[2] = stop
    fstate[0], fstate[1], fstate[2] = theta0, ug0, static
    fstate[3], fstate[4], fstate[5], fstate[6] = z0, z1, z2, z3
