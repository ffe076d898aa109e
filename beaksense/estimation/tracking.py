"""The tracking contact estimator: contact point and force from the impact on, with 1σ.

The paper's estimator (``contact.py``) waits Δt1 for the low-pass filters to settle and
then applies eqs. 10–12 to the filtered moments. This one uses every sample from the
impact on, unfiltered:

* **Loads.** With the clamp attitude θc = θu + c Γ1 (``servo_compliance_rad_per_nm`` c:
  the hub turns under the base moment) and ρ g cos θc the transverse gravity per length,
  the gravity-free moments are

      M1 = Γ1 + ρ g cos θc L²/2 = F x_c,        M2 = Γ2 + ρ g cos θc (L − x2)²/2 = F (x_c − x2)

  (eq. 8 at both gauges). On a pitching body (``[estimator] body_load = "rigid"``) the
  moments also get back the held beam's d'Alembert load α k θ̈l, k = (A(0) + p B(0),
  A(x2) + p B(x2)) the rigid beam's arms (:func:`body_load_arms`), θ̈l from the
  body-motion observer (:mod:`beaksense.estimation.body_motion`) and α in [0, 1] the share
  the samples show (:func:`body_load_share`: 1 for an object held by the lower mandible,
  which the beam turns with; 0 for one fixed in the world, which it is pinned on).
  Eq. 11, F = (M1 − M2)/x2, is exact in statics, but while the
  contact mode rings the inertia of the beam beyond x2 enters it (up to ±0.05 N for a
  contact near x2 on the prototype). The force is therefore F = p M1 + q M2 with the
  weights that the first contact mode at the fitted x_c does not disturb
  (:func:`beaksense.model.modes.modal_force_weights`; ``force_model = "modal"``), or
  eq. 11 (``force_model = "static"``). The modal weights pay for their immunity to the ring
  with more noise (near x2 about twice eq. 11's), so the default ``force_model = "blend"``
  moves from the modal force to the least-noise mix of the two as the ring dies out: with
  D = F_static − F_modal (ring plus noise) and P its running mean square over
  :data:`RING_MEMORY_S`, F = F_modal + β D with the least mean-square-error
  β = (σ_M² w_m·(w_m − w_s) + V) / P in [0, 1] (w_m, w_s the two weight vectors, V the
  variance that the fitted point's error gives the modal force; eq. 11's does not depend
  on the point).
* **Contact point.** While the object holds the beam at x_c, every sample (M1, M2) lies on
  the line through the origin with direction (x_c, x_c − x2), whatever the force. The
  contact point is the direction of the mean moments since the impact,
  (P1, P2) = Σ w_j (M1, M2)_(k−j): x_c = x2 P1 / (P1 − P2). While the contact mode rings,
  the beam beyond x_c adds to both moments its inertia's moment about x_c, which moves a
  sample off the line (the point read from one sample swings from 73 to 106 mm on a
  contact at 85 mm, just past x2 on the prototype) but averages to zero: the direction of
  the mean is unbiased, where the principal direction of the scatter Σ w M Mᵀ (a total
  least-squares line, the former fit) leans towards the ring's direction by its mean
  square (1.2 mm there). The kernel is w_j = λ^j (1 − c λr^(j+1)), λ = exp(−T /
  ``point_memory_s``), λr = exp(−T / :data:`RING_MEMORY_S`): the exponential memory with
  its newest samples taken in over about a ring period, through which a ring at ω leaks by
  about (τ + τr) / (ω² τ² τr) instead of the bare memory's 1/(ω τ) (0.2 of it at
  110 rad/s). The rise comes in as the memory fills, c = 1 − λ^n (n the samples in the
  fit): in the first τ after the impact the force still rises, its newest samples say the
  most, and the kernel is the plain exponential memory. The mean follows a force that
  still grows (every sample is on the line) without a low-pass filter's lag.
* **Uncertainty.** 1σ of the contact point is the line fit's sandwich over the same
  samples with the exponential memory, σ_x = s √(Σ λ^2j |M_k|² e_k²) / (x2 μ), with
  s = x_c² + (x_c − x2)², μ the principal eigenvalue of S = Σ λ^j M Mᵀ and e_k each
  sample's distance off that line: each sample's own scatter weighed by its leverage, so a
  bounce just after the impact (small force, far off the line) does not inflate it; it is
  scaled to the kernel's number of samples, by √((Σ w² / (Σ w)²) / (Σ λ^2j / (Σ λ^j)²))
  (1 while the rise is out, 0.93 once the memory is full), so that for a held force it is
  the mean direction's own σ_M s √(Σ w²) / (x2 |P|). The mean's own sandwich,
  s √(Σ w² e²) / (x2 |P|), counts the first samples' bounce at full weight and kept
  estimates invalid 20–65 ms longer on the independent validation set.
  It is never below what the gauge noise σ_M known before the impact gives,
  σ_M s √(Σ λ^2j |M_k|²) / (x2 μ) — the textbook two-gauge result
  σ_a = σ_M √(a² + (a − Δ)²)/(F Δ) for one sample. The offsets' own uncertainty σ_b adds
  σ_b² s / (F̄ x2)² (F̄ the fit's RMS force): offsets do not average out. The instantaneous
  force has σ_F² = |w|² (σ_M² + σ_b²) + (F (p + q) σ_x)² − 2 F (p + q) cov(w·ε, δx_c),
  w = (p, q) its (blended) weights (for eq. 11 |w| = √2 / x2); the last two terms are the
  fitted x_c's error δx_c, at which the weights are read (zero for eq. 11, p + q = 0), and
  its covariance with this sample's noise ε (the mean direction linearised).
* **Settled force.** The force averaged over the same memory,
  :attr:`ContactTracker.mean_force_n`, is the event's settled force (the per-sample force
  tracks the instantaneous one); its 1σ takes the fit's scatter per degree of freedom
  (the minor eigenvalue of S, shrunk to σ_M with the weight of :data:`PRIOR_SAMPLES`
  samples) as the noise level.
* **Checks**, in order: valid readings; F > 0; x_c in the grasp zone [x2, L] (± the
  tolerance; beyond the tip by at most max(tolerance, 2σ_x) the estimate is the tip itself,
  the most likely point on the beam); x_c not at x2 within max(tolerance, 2σ_x) — a
  contact at or before the second gauge leaves M2 ≈ 0 and reads as x2 exactly, so it is
  flagged, never valid; the tip deflection within 10 % of L (paper hypothesis 1; with
  ``statics = "auto"`` or ``"elastica"`` the validity map's check instead); at least
  :data:`MIN_FIT_SAMPLES` samples in the fit and σ_x ≤ ``max_point_std_m``.
* **Large deflection** (``statics``, :mod:`beaksense.estimation.large_deflection`). With
  ``"elastica"`` the fitted point and the force, read as a linear estimate, are mapped
  through the inverse of the exact large-deflection statics (contact arc length and normal
  force), the fitted point at the mean's force scale Σ w F / Σ w (the free beam's own
  moments shift it at that scale, not at the last sample's force); ``"auto"`` (the
  default) keeps the linear estimate inside its validity map (within
  1 mm and 1 % of the exact statics) and switches to the elastica beyond; ``"linear"`` is
  eqs. 10–12 with the 10 % check, as before. With ``"auto"`` and ``"elastica"`` the
  deflection check is the table's: beyond it the estimate is ``DEFLECTION_OVER_LIMIT``, and
  where two contacts explain the moments it is ``AMBIGUOUS``.

:class:`ContactTracker` holds the constants and the fit's state: :meth:`~ContactTracker.start`
at the impact, :meth:`~ContactTracker.step` per sample with plain floats.
"""

from __future__ import annotations

import math

from beaksense.estimation.contact import DEFLECTION_LIMIT_FRACTION, ZONE_TOLERANCE, Reason
from beaksense.estimation.gauge_zero import (
    CLIP_SIGMAS,
    DEFAULT_NOISE_NM,
    DELAY_SAMPLES,
    MIN_NOISE_DIFFERENCES,
    NOISE_MIN_WEIGHT,
    GaugeZero,
    running_weight,
    third_difference_noise2,
    window_noise_std,
)
from beaksense.estimation.large_deflection import AMBIGUOUS, BEYOND
from beaksense.estimation.tracking_kernels import (
    blend_weight,
    body_load_share,
    modal_weights,
    weight_grid,
    with_model_std,
)
from beaksense.estimation.tracking_settings import TrackerSettings, body_load_arms, memory_factor

__all__ = [
    "CLIP_SIGMAS",
    "DEFAULT_NOISE_NM",
    "DELAY_SAMPLES",
    "MIN_FIT_SAMPLES",
    "MIN_NOISE_DIFFERENCES",
    "NOISE_MIN_WEIGHT",
    "PRIOR_SAMPLES",
    "RING_MEMORY_S",
    "ContactTracker",
    "GaugeZero",
    "TrackerSettings",
    "blend_weight",
    "body_load_arms",
    "body_load_share",
    "memory_factor",
    "modal_weights",
    "running_weight",
    "third_difference_noise2",
    "weight_grid",
    "window_noise_std",
    "with_model_std",
]


#: Weight, in samples, of the noise level known before the impact in the fit's σ_M.
PRIOR_SAMPLES = 8.0
#: Fewest samples in the fit for a valid estimate: with fewer, the scatter off the line
#: (which σ_x is made of) says nothing yet, and the first samples after an impact hold
#: its transient (two of them can lie on a line far from the contact point by chance).
MIN_FIT_SAMPLES = 4
#: Memory of the ring's power in the blended force [s] (about the slowest contact
#: mode's period on the prototype).
RING_MEMORY_S = 0.05

_VALID = Reason.VALID
_NON_FINITE = Reason.NON_FINITE_INPUT
_NOT_POSITIVE = Reason.FORCE_NOT_POSITIVE
_OUTSIDE = Reason.OUTSIDE_GRASP_ZONE
_DEFLECTION = Reason.DEFLECTION_OVER_LIMIT
_AT_X2 = Reason.AT_OR_BEFORE_X2
_UNCERTAIN = Reason.UNCERTAIN
_AMBIGUOUS = Reason.AMBIGUOUS
_NAN = math.nan


class ContactTracker:
    """Contact point, force and their 1σ from the impact on, one sample at a time.

    Parameters
    ----------
    settings : TrackerSettings
    """

    __slots__ = (
        "_a",
        "_b",
        "_blend",
        "_count",
        "_d",
        "_deflection_limit_m",
        "_fill",
        "_force_std_per_noise",
        "_fsum",
        "_g1",
        "_g2",
        "_grid",
        "_gsum",
        "_h",
        "_half_l2",
        "_half_r2",
        "_hh",
        "_high",
        "_kr",
        "_low",
        "_n",
        "_n2",
        "_p1",
        "_p1r",
        "_p2",
        "_p2r",
        "_pacc",
        "_paccr",
        "_pd",
        "_point_std",
        "_pw",
        "_pwr",
        "_q",
        "_ring_memory",
        "_statics",
        "_table",
        "_tip_force",
        "_tip_gravity",
        "_wa",
        "_wb",
        "_wc",
        "body_load_share",
        "lam",
        "lam2",
        "mean_force_n",
        "mean_force_std_n",
        "settings",
    )

    def __init__(self, settings: TrackerSettings) -> None:
        s = self.settings = settings
        L, x2 = s.length_m, s.x2_m
        self._half_l2 = 0.5 * L * L
        self._half_r2 = 0.5 * (L - x2) ** 2
        self._tip_force = 1.0 / (6.0 * s.flexural_rigidity_nm2)
        self._tip_gravity = L**4 / (8.0 * s.flexural_rigidity_nm2)
        self._deflection_limit_m = DEFLECTION_LIMIT_FRACTION * L
        self._low = x2 - s.zone_tolerance_m - ZONE_TOLERANCE * L
        self._high = L * (1.0 + ZONE_TOLERANCE) + s.zone_tolerance_m
        self._force_std_per_noise = math.sqrt(2.0) / x2
        w = s.force_weights
        self._grid = None if w is None else weight_grid(w)
        self._blend = s.force_blend
        self._ring_memory = memory_factor(s.sample_period_s, RING_MEMORY_S)
        self._table = s.large_deflection
        # 0: eqs. 10–12 and the 10 % check ("linear", or no table); 2 auto, 3 elastica
        modes = {"linear": 0, "auto": 2, "elastica": 3}
        self._statics = 0 if s.large_deflection is None else modes[s.statics]
        self.lam = s.memory_factor
        self.lam2 = s.memory_factor * s.memory_factor
        # the contact point's kernel w_j = λ^j (1 − λr^(j+1)), λr = exp(−T / RING_MEMORY_S)
        # (module docstring, "Contact point")
        self._kr = memory_factor(s.sample_period_s, RING_MEMORY_S)
        self.start()

    def start(self) -> None:
        """Forget the fit: a new contact starts (at the impact)."""
        self._a = self._b = self._d = self._n = self._n2 = self._fsum = 0.0
        self._gsum = 0.0
        # the contact point's sums through the kernel's two memories (λ; λ λr): M1, M2, θ̈l
        # and the weight; the line fit's sandwich Σ λ^2j |M|² e² and Σ λ^2j |M|²
        self._p1 = self._p1r = self._p2 = self._p2r = 0.0
        self._pacc = self._paccr = self._pw = self._pwr = 0.0
        self._h = self._q = 0.0
        self._fill = 1.0  # λ^n, n the samples in the fit
        self._wa = self._wb = self._wc = 0.0
        self._g1 = self._g2 = self._hh = 0.0
        self.body_load_share = 1.0
        self._count = 0
        self._pd = self._point_std = _NAN
        self.mean_force_n = self.mean_force_std_n = _NAN

    def _blended_force(
        self,
        modal_n: float,
        static_n: float,
        wp: float,
        wq: float,
        noise2: float,
        input_ok: bool,
    ) -> tuple[float, float, float]:
        """The blend of the modal and the eq.-11 force: (F [N], its weights p, q [1/m]).

        D = F_static − F_modal holds the ring (which the modal weights leave out), the
        noise, and the modal force's share of the fitted point's error, −F (p + q) δx_c;
        P = E[D²], a running mean over :data:`RING_MEMORY_S`, is all three. With the
        weights w_m = (p, q) and w_s = (1, −1)/x2, σ_M² the gauge noise and
        V = (F (p + q) σ_x)², the blend F = F_modal + β D of least mean-square error is
        β = (σ_M² w_m·(w_m − w_s) + V) / P, clipped to [0, 1]: 0 (the modal force) while
        the ring is strong, the least-error mix of the two once it has died out.
        """
        d = static_n - modal_n
        if input_ok:
            pd = self._pd
            self._pd = d * d if pd != pd else pd + (1.0 - self._ring_memory) * (d * d - pd)
        pd = self._pd
        x2 = self.settings.x2_m
        # the modal force also moves by −F (p + q) δx_c with the fitted point (eq. 11 does
        # not): its variance, at the last sample's σ_x, favours eq. 11 as much
        via = self._point_std
        via = modal_n * (wp + wq) * via if via == via else 0.0
        beta = blend_weight(wp, wq, x2, noise2, via * via, pd)
        inv_x2 = 1.0 / x2
        ep, eq = wp - inv_x2, wq + inv_x2  # w_m − w_s
        return modal_n + beta * d, wp - beta * ep, wq - beta * eq  # (1 − β) w_m + β w_s

    def moments(
        self,
        gamma1_nm: float,
        gamma2_nm: float,
        theta_u_rad: float,
        body_acceleration_rad_s2: float = 0.0,
    ) -> tuple[float, float, float]:
        """The gravity-free moments (M1, M2) [N·m] of Γ1, Γ2 (offsets removed) at θu, with
        the held beam's d'Alembert load of the body's acceleration θ̈l [rad/s²] removed
        (at the fit's current share ``body_load_share``), and ρ g cos θc [N/m] (module
        docstring, "Loads")."""
        s = self.settings
        kei = s.gravity_per_length_n_m * math.cos(
            theta_u_rad + s.servo_compliance_rad_per_nm * gamma1_nm
        )
        acc = body_acceleration_rad_s2 * self.body_load_share
        return (
            gamma1_nm + kei * self._half_l2 + s.body_arm1_kg_m2 * acc,
            gamma2_nm + kei * self._half_r2 + s.body_arm2_kg_m2 * acc,
            kei,
        )

    def step(
        self,
        gamma1_nm: float,
        gamma2_nm: float,
        theta_u_rad: float,
        noise_std_nm: float,
        input_ok: bool = True,
        offset_std_nm: float = 0.0,
        body_acceleration_rad_s2: float = 0.0,
    ) -> tuple[float, float, float, float, Reason]:
        """One sample: (x_c [m], F [N], 1σ x_c [m], 1σ F [N], reason).

        Parameters
        ----------
        gamma1_nm, gamma2_nm : float
            Γ1, Γ2 [N·m], offsets removed (unfiltered).
        theta_u_rad : float
            θu = θm + θl [rad].
        noise_std_nm : float
            Gauge noise level known before the impact [N·m] (the fit's prior).
        input_ok : bool
            False for a held (invalid) reading: it does not enter the fit and its reason is
            ``NON_FINITE_INPUT``.
        offset_std_nm : float
            1σ of the offsets removed from Γ1, Γ2 [N·m]; unlike noise it does not average
            out, and adds σ_b² s / (F̄ x2)² to σ_x² (F̄ the fit's RMS force) and
            σ_b² (p² + q²) to σ_F².
        body_acceleration_rad_s2 : float
            θ̈l [rad/s²], the body's pitch acceleration
            (:class:`~beaksense.estimation.body_motion.BodyMotionObserver`): its d'Alembert
            load on the held beam is removed from the moments.
        """
        s = self.settings
        m1, m2, kei = self.moments(gamma1_nm, gamma2_nm, theta_u_rad)
        x2 = s.x2_m
        acc = body_acceleration_rad_s2
        k1, k2 = s.body_arm1_kg_m2, s.body_arm2_kg_m2
        if input_ok:
            lam = self.lam
            self._a = a = lam * self._a + m1 * m1
            self._b = b = lam * self._b + m1 * m2
            self._d = d = lam * self._d + m2 * m2
            self._n = n = lam * self._n + 1.0
            self._n2 = self.lam2 * self._n2 + 1.0
            self._count += 1
            self._fill *= lam
            l2 = self.lam2
            self._wa = l2 * self._wa + 1.0  # Σ w² = Σ λ^2j (1 − kr λr^j)², three memories
            self._wb = l2 * self._kr * self._wb + 1.0
            self._wc = l2 * self._kr * self._kr * self._wc + 1.0
            lr = lam * self._kr
            self._p1 = lam * self._p1 + m1
            self._p1r = lr * self._p1r + m1
            self._p2 = lam * self._p2 + m2
            self._p2r = lr * self._p2r + m2
            self._pw = lam * self._pw + 1.0
            self._pwr = lr * self._pwr + 1.0
            if k1 != 0.0 or k2 != 0.0:
                self._pacc = lam * self._pacc + acc
                self._paccr = lr * self._paccr + acc
            if k1 != 0.0 or k2 != 0.0:  # Σ w θ̈ M and Σ w θ̈², for the body load's share
                self._g1 = lam * self._g1 + acc * m1
                self._g2 = lam * self._g2 + acc * m2
                self._hh = lam * self._hh + acc * acc
        else:
            a, b, d, n = self._a, self._b, self._d, self._n
        kr = self._kr * (1.0 - self._fill)  # the kernel's rise, as the memory fills
        p1 = self._p1 - kr * self._p1r  # Σ w M: the kernel's two memories
        p2 = self._p2 - kr * self._p2r
        pw = self._pw - kr * self._pwr
        if k1 != 0.0 or k2 != 0.0:
            # the body's d'Alembert load, at the share α of the rigid beam's that leaves the
            # samples closest to one line (:func:`body_load_share`)
            g1, g2, hh = self._g1, self._g2, self._hh
            share = body_load_share(
                (a, b, d, g1, g2, hh),
                (k1, k2),
                x2,
                s.length_m,
                PRIOR_SAMPLES * noise_std_nm * noise_std_nm,
            )
            self.body_load_share = share
            c1, c2 = share * k1, share * k2
            a += 2.0 * c1 * g1 + c1 * c1 * hh
            b += c1 * g2 + c2 * g1 + c1 * c2 * hh
            d += 2.0 * c2 * g2 + c2 * c2 * hh
            m1 += c1 * acc
            m2 += c2 * acc
            pacc = self._pacc - kr * self._paccr
            p1 += c1 * pacc
            p2 += c2 * pacc
        force = (m1 - m2) / x2  # (eq. 11)
        if input_ok:
            self._q = q = self.lam2 * self._q + m1 * m1 + m2 * m2
        else:
            q = self._q
        # the scatter's principal direction (t1, t2), eigenvalue μ and half-gap r
        h = 0.5 * (a - d)
        r = math.sqrt(h * h + b * b)
        mean = 0.5 * (a + d)
        mu = mean + r
        if a >= d:
            t1, t2 = mu - d, b
        else:
            t1, t2 = b, mu - a
        if input_ok:  # this sample's distance off that line, weighted by its leverage
            tt = t1 * t1 + t2 * t2
            e = m1 * t2 - m2 * t1
            e2 = e * e / tt if tt > 0.0 else 0.0
            self._h = self.lam2 * self._h + (m1 * m1 + m2 * m2) * e2
        # the contact point: the direction of the mean moments (module docstring)
        u1, u2 = p1, p2
        uu = u1 * u1 + u2 * u2
        den = u1 - u2
        point = x2 * u1 / den if den != 0.0 else _NAN
        tden = t1 - t2
        if self._fill > 0.0 and tden != 0.0:
            # while the memory fills, blended from the scatter's principal direction (at
            # the impact: it weighs the first samples' bounce by |M|², the mean by |M|)
            point = self._fill * (x2 * t1 / tden) + (1.0 - self._fill) * point
        force_gain = self._force_std_per_noise
        weight_sum = gp = gq = 0.0  # p + q: F moves by −F (p + q) δx_c with the point
        grid = self._grid
        if grid is not None and point - point == 0.0:  # modal weights at the fitted x_c
            wp, wq = modal_weights(grid, point, x2)
            if wp == wp:
                modal = wp * m1 + wq * m2
                if self._blend:
                    force, gp, gq = self._blended_force(
                        modal, force, wp, wq, noise_std_nm * noise_std_nm, input_ok
                    )
                else:
                    force, gp, gq = modal, wp, wq
                force_gain = math.sqrt(gp * gp + gq * gq)
                weight_sum = gp + gq
        large = _NAN  # (code of the large-deflection map; nan when not used)
        mode = self._statics
        if mode and force > 0.0 and point - point == 0.0:  # (force > 0: also not nan)
            table = self._table
            assert table is not None  # statics mode set: the map is built
            theta_c = theta_u_rad + s.servo_compliance_rad_per_nm * gamma1_nm
            if mode == 2 and table.linear_valid(point, force, theta_c):
                large = 0  # auto: the linear estimate where it is valid
            else:
                ratio = force
                # the weight's free moments shift the fitted point at the force scale of the
                # mean moments, F̄ = Σ w F / Σ w = |(p1, p2)| / (|c| Σ w) (c the line's
                # moments per unit force), not at this sample's force
                c2 = point * point + (point - x2) * (point - x2)
                fit_force = math.sqrt(uu / c2) / pw if pw > 0.0 and c2 > 0.0 else 0.0
                fill = self._fill
                if fill > 0.0 and fit_force > 0.0 and tden != 0.0:
                    # blended with the line fit's point (above), whose shift is at the line's
                    # force scale F̃ = Σ w F² / Σ w F (eigenvalue gap 2r = Σ w F² |c|²): the
                    # blend's shift is at 1/F = λⁿ/F̃ + (1 − λⁿ)/F̄
                    wsum = self.lam * self._fsum + force if input_ok else self._fsum
                    line_force = 2.0 * r / (c2 * wsum) if wsum > 0.0 else 0.0
                    if line_force > 0.0:
                        fit_force = 1.0 / (fill / line_force + (1.0 - fill) / fit_force)
                point, force, large = table.correct(point, force, theta_c, fit_force)
                force_gain *= force / ratio if ratio != 0.0 else 1.0
        # σ_M²: the scatter off the line per degree of freedom, shrunk to the prior
        dof = n - self._n2 / n if n > 0.0 else 0.0
        prior = noise_std_nm * noise_std_nm
        noise2 = (mean - r + PRIOR_SAMPLES * prior) / (dof + PRIOR_SAMPLES)
        if not noise2 > 0.0:  # (a rounding below zero, or nan)
            noise2 = 0.0 if noise2 <= 0.0 else _NAN
        spread = point * point + (point - x2) * (point - x2)
        if mu > 0.0:
            # the line fit's sandwich: Σ w² |M|² e² (each sample's own scatter, by its
            # leverage), at least the noise known before the impact would give
            h2 = self._h
            floor = prior * q
            point_std = spread * math.sqrt(h2 if h2 > floor else floor) / (x2 * mu)
            # at the kernel's number of samples, not the exponential memory's:
            # (Σ w² / (Σ w)²) / (Σ λ^2j / (Σ λ^j)²), 1 while the rise is out
            w2 = self._wa + kr * (kr * self._wc - 2.0 * self._wb)
            if kr > 0.0 and w2 > 0.0 and pw > 0.0:
                point_std *= math.sqrt(w2 * n * n / (pw * pw * self._n2))
            # never below the mean direction's own noise, σ_M s √(Σ w²) / (x2 |P|): equal to
            # the above for a held force, far above it for moments that swing about zero
            # (a ring with no load: the line is well defined, its mean is not)
            if uu > 0.0 and w2 > 0.0:
                mean_floor = spread * math.sqrt(prior * w2 / uu) / x2
                if mean_floor > point_std:
                    point_std = mean_floor
            if offset_std_nm > 0.0:  # + σ_b² s / (F̄ x2)², F̄² = μ / (s n)
                ob = offset_std_nm * spread / x2
                point_std = math.sqrt(point_std * point_std + ob * ob * n / mu)
        else:
            point_std = _NAN
        # the instantaneous force: gauge noise only (the modal weights take out the ring
        # that the fit's scatter holds while it lasts); offsets as for the contact point
        # the weights are read at the fitted x_c: its error enters with F (p + q)
        # the weights are read at the fitted x_c: its error δx enters with −F (p + q) δx;
        # δx holds this sample's noise too, at the kernel's weight w_0 = 1 − λr, with the
        # covariance cov(w·ε, δx) = x2 w_0 (w·n) σ_M² / (p1 − p2)², n = (−p2, p1)
        # (the mean direction linearised)
        via_point = force * weight_sum * point_std if point_std == point_std else 0.0
        force_var = (
            force_gain * force_gain * (prior + offset_std_nm * offset_std_nm)
            + via_point * via_point
        )
        if weight_sum != 0.0 and input_ok and den != 0.0:
            cov = x2 * (1.0 - kr) * (gq * u1 - gp * u2) * prior / (den * den)
            force_var -= 2.0 * force * weight_sum * cov
        force_std = math.sqrt(force_var) if force_var > 0.0 else 0.0
        if input_ok and force - force == 0.0:  # the force averaged over the fit's memory
            self._fsum = self.lam * self._fsum + force
            # Σ w² |w_k|²: each sample's weights, blended or not
            self._gsum = self.lam2 * self._gsum + force_gain * force_gain
            self.mean_force_n = self._fsum / n
            via_mean = self.mean_force_n * weight_sum * point_std if point_std == point_std else 0.0
            self.mean_force_std_n = math.sqrt(
                noise2 * self._gsum / (n * n)
                + force_gain * force_gain * offset_std_nm * offset_std_nm
                + via_mean * via_mean
            )
        if input_ok:
            self._point_std = point_std
        # the model's own accuracy, which no averaging removes (the statics' and the
        # beam parameters' error): added in quadrature to what the noise gives
        ex, ef = s.model_point_std_m, s.model_force_std_fraction
        if ex > 0.0 or ef > 0.0:
            point_std, force_std = with_model_std(point_std, force_std, force, ex, ef)
            mf = self.mean_force_n
            if mf == mf:
                self.mean_force_std_n = math.sqrt(self.mean_force_std_n**2 + (ef * mf) ** 2)
        if not (point - point == 0.0 and force - force == 0.0):
            return _NAN, _NAN, _NAN, _NAN, _NON_FINITE
        if not input_ok:
            return point, force, point_std, force_std, _NON_FINITE
        if force <= 0.0:
            return point, force, point_std, force_std, _NOT_POSITIVE
        tol = s.zone_tolerance_m
        if point > s.length_m:  # beyond the tip: noise, within 2σ, reads as the tip
            over = point - s.length_m
            if over > self._high - s.length_m and over > 2.0 * point_std:
                return point, force, point_std, force_std, _OUTSIDE
            point = s.length_m
        elif point < self._low:
            return point, force, point_std, force_std, _OUTSIDE
        if point - x2 < (tol if tol > 2.0 * point_std else 2.0 * point_std):
            return point, force, point_std, force_std, _AT_X2
        if not mode:
            tip = force * point * point * (3.0 * s.length_m - point) * self._tip_force
            tip -= kei * self._tip_gravity
            if tip > self._deflection_limit_m or tip < -self._deflection_limit_m:
                return point, force, point_std, force_std, _DEFLECTION
        elif large == BEYOND:
            return point, force, point_std, force_std, _DEFLECTION
        elif large == AMBIGUOUS:
            return point, force, point_std, force_std, _AMBIGUOUS
        if self._count < MIN_FIT_SAMPLES or not point_std <= s.max_point_std_m:
            return point, force, point_std, force_std, _UNCERTAIN
        return point, force, point_std, force_std, _VALID
