"""The first contact-mode frequency as a second witness of the contact point.

When the beak closes onto an object at x_c the beam becomes clamped–pinned on [0, x_c] with
a free overhang and rings at its contact-mode frequencies, which depend on λ = x_c / L
(Feliu-Talegón et al., "A lightweight beak-like sensing system for grasping tasks of
flapping aerial robots", III-B; the characteristic equation is the re-derived one of
:mod:`beaksense.model.modes`). Fitting the first contact-mode frequency ω1 after the impact
and inverting ω1(λ) gives candidate contact points that do not depend on the static
estimate x̂_c of eqs. 10–12 (which uses the ratio of the settled gauge moments; this uses
the beam's dynamics), so a mismatch between the two points to a second contact, a slip or a
wrong configuration. ω1(λ) rises to a maximum near λ* ≈ 0.78 and falls again, so one
frequency maps to up to two contact points: the frequency–position map of a flexible-beam
contact sensor can be multivalued (Ueno, Svinin & Kaneko, "Dynamic contact sensing by
flexible beam"). Both candidates are returned.

Signal (:meth:`FrequencyEstimator.combination`)
-----------------------------------------------
The window holds n = ``window_s`` / T samples of the raw (unfiltered) moments Γ1, Γ2 [N·m],
starting ``skip_s`` after the detected impact. While the motor pushes, the contact force
F(t) builds up in a way no low-order polynomial follows (with a stiff servo the push ends
inside the window), but quasi-statically both moments follow it in a fixed ratio: for a
point load, Γ1 = F x_c + g1 and Γ2 = F (x_c − x2) + g2 (g1, g2 the gravity terms). The
combination

    z = Γ2 − R̂ Γ1,     R̂ ≈ (x_c − x2) / x_c,

therefore holds no static part whatever F(t) does. R̂ is the least-squares ratio of the two
gauges' linear and higher trend components over the window (a damped sinusoid above
100 rad/s is nearly orthogonal to them), clipped to the static range [0, 1 − x2/L]. The
contact mode survives the combination: its moment ratio at the two gauges,
φ''(x2)/φ''(0), is negative across the grasp zone (−1.9 at λ = x2/L to +0.006 at λ = 1),
never equal to R̂. On the stiff-servo grasps, where the force has a knee inside the window,
fitting z removed the gross failures (fits locked 40–75 % low at x_c = 0.19–0.25 m) of a
joint fit of both gauges with a polynomial trend each. A heavily damped ring (ζ ≳ 0.15)
projects a little on the trend polynomials and biases R̂ slightly; on the FE grasps,
replacing R̂ by the true static ratio changed the fitted ω by at most 0.1 %.

Fit (per event, pure Python, :meth:`FrequencyEstimator.fit`)
------------------------------------------------------------
z is modelled as P(t) + e^{−σ t} (A cos ω_d t + B sin ω_d t) + noise, with P a polynomial of
degree ``trend_degree`` (gravity, inertial loads of the hub motion, what R̂ misses). The
linear parameters (P, A, B) are projected out (variable projection), leaving a problem in
(ω_d, σ):

1. grid search over ω_d in the grasp zone's ω1 range (widened by ``band_low_margin`` below
   and ``band_high_margin`` above) and a few decay rates σ (damping ratio at most
   ``max_damping_ratio``): the sinusoid bases orthogonalised against the trend, and the
   inverse of their 2 × 2 Gram matrix, are precomputed; per event a grid point costs two
   dot products of length n;
2. refinement: Gauss–Newton on (ω_d, σ) with the variable-projection (Kaufman) Jacobian
   J = P⊥ ∂m/∂(ω_d, σ), P⊥ the projector off the trend and sinusoid bases, with step
   halving and the bounds of the grid;
3. uncertainty: cov(ω_d, σ) = s² (JᵀJ)⁻¹, s² = RSS / (n − number of parameters): the
   asymptotic least-squares covariance with the linear parameters marginalised out.

The reported frequency is the pole modulus ω = √(ω_d² + σ²), the undamped natural frequency
that the characteristic equation gives. ``quality`` is the fraction of the detrended
variance of z that the damped sinusoid explains; the fit is *reliable* if ω is finite, ω_d
is not on a bound of the band, and ``quality`` ≥ ``min_quality``.

Window (measured on simulated grasps, compliant and stiff servo, ``typical`` noise, with
``tools/frequency_accuracy.py`` and a sweep of the settings on other noise seeds): the
impact and the bounce that may follow it (the beam loses contact for a few ms) leave
heavily damped transients and aliased higher modes in the first samples (the second
contact mode, 700–1200 rad/s over the zone, aliases to 60–560 rad/s at T = 5 ms, into the
band; it decays with ζ ≳ 10 %). One sample (``SKIP_S`` = 5 ms) is therefore skipped after
the detected impact, itself 1–6 samples after the first contact; skipping more helps the
stiff servo but loses the compliant servo's fast-decaying ring. With the compliant servo
the first mode decays within 16–60 ms at λ > 0.6, so a long window adds little but noise
and trend, while at λ ≈ 0.3 (ζ ≈ 3 %) it still rings at the end: 0.15 s (30 samples) was
the best compromise of 0.10, 0.15, 0.20 and 0.25 s.

Mapping (:meth:`FrequencyEstimator.candidates`)
-----------------------------------------------
ω1(λ) is tabulated once (NumPy/SciPy, at construction) over the grasp zone λ ∈ [x2/L, 1]
with the maximum λ* inserted exactly, split into the rising branch [x2/L, λ*] and the
falling branch [λ*, 1], and each branch is inverted by monotone linear interpolation. A
branch gives a candidate if ω ± k σ_ω reaches its frequency range (ω is clipped to it, so a
contact at a branch end keeps a candidate when the fit falls just outside). The
candidate's 1σ is half the width of the preimage of [ω − σ_ω, ω + σ_ω] on its branch, with
σ_ω² = σ_fit² + (``model_rel_std`` · ω)² (finite at the fold, where dx/dω is infinite).

Model error. The equation assumes a clamped base. With the simulator's stiff (rigid) servo
the noise-free fits are within 0.5 % of it at most x_c and within 3 % everywhere (the rest
is the fit's bias from the transients above). With its default compliant servo
(k_s = 0.6 N·m/rad, c_s = 0.01 N·m·s/rad) the hub is no clamp: the contact mode is lower and
more damped (ζ up to ≈ 0.2), and the noise-free fits are 3–6.5 % below the equation at most
x_c (11–15 % at x_c = 0.23 m, next to λ*). The servo's impedance is not part of the sensor
configuration and c_s is a guess, so no correction is built in: the shift is covered by
``model_rel_std`` (2 %, with k = 3) and, on a real beak, can be removed with
``model_frequency_factor`` measured at one known contact point.

Consistency (:meth:`FrequencyWitness.checked`)
----------------------------------------------
With the static estimate x̂_c and its 1σ, the witness is consistent if some candidate x_i
has |x_i − x̂_c| ≤ k √(σ_i² + σ_x̂²), k = ``k_sigma`` (3). ``consistent`` is None without a
static estimate or with an unreliable fit.

The per-event path uses only ``math``: NumPy and SciPy are imported by
:meth:`FrequencyEstimator.from_config` only, and the built estimator holds plain tuples (it
pickles, and unpickles without NumPy). :meth:`FrequencyEstimator.witness_at` is the batch
entry: it slices whole-recording arrays and calls the same :meth:`FrequencyEstimator.witness`,
so batch and streaming results are identical by construction. The frequency does not
depend on the attitude θu in this model (gravity only preloads the linear beam), so θu is
not an input.

The settings, the fit's result and the witness with its check are in
:mod:`beaksense.estimation.frequency_witness` (importable from here).
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Sequence
from dataclasses import dataclass, field
from operator import mul
from typing import Any

from beaksense.config import SensorConfig
from beaksense.errors import ModelError, UsageError
from beaksense.estimation.frequency_witness import (
    K_SIGMA,
    MODEL_REL_STD,
    SKIP_S,
    TREND_DEGREE,
    WINDOW_S,
    FrequencyFit,
    FrequencySettings,
    FrequencyWitness,
)

_NO_FIT = FrequencyFit(math.nan, math.nan, math.nan, math.nan, 0.0, 0.0, 0)


def _dot(a: Sequence[float], b: Sequence[float]) -> float:
    return sum(map(mul, a, b))


@dataclass(frozen=True)
class _Point:
    """The projected fit at one (ω_d, σ): RSS, sinusoid coefficients, residual, Jacobian."""

    omega: float
    sigma: float
    rss: float
    a: float
    b: float
    res: list[float]
    jw: list[float]
    js: list[float]


@dataclass(frozen=True)
class _Branch:
    """One monotone branch of ω1(x): frequencies increasing, points in matching order."""

    omegas: tuple[float, ...]
    points_m: tuple[float, ...]

    @property
    def low(self) -> float:
        return self.omegas[0]

    @property
    def high(self) -> float:
        return self.omegas[-1]

    def point(self, omega: float) -> float:
        """x(ω) [m] by linear interpolation, ω clipped to the branch's range."""
        ws, xs = self.omegas, self.points_m
        if omega <= ws[0]:
            return xs[0]
        if omega >= ws[-1]:
            return xs[-1]
        i = bisect_right(ws, omega) - 1
        f = (omega - ws[i]) / (ws[i + 1] - ws[i])
        return xs[i] + f * (xs[i + 1] - xs[i])


@dataclass(frozen=True)
class FrequencyEstimator:
    """Precomputed tables of the per-event fit and mapping (plain Python floats and tuples).

    Build it with :meth:`from_config`. Buffer ``buffer_samples`` raw post-impact samples of
    Γ1 and Γ2 (the detected impact sample first) and pass them to :meth:`witness`.

    Attributes
    ----------
    settings : FrequencySettings
    sample_period_s, length_m, x2_m : float
        T [s], L [m] and the second gauge position [m].
    skip_samples, window_samples : int
        Samples skipped after the impact and fitted.
    peak_ratio : float
        λ* where ω1(λ) is largest.
    rising, falling : _Branch
        The two monotone branches of the ω1(x) table.
    """

    settings: FrequencySettings
    sample_period_s: float
    length_m: float
    x2_m: float
    skip_samples: int
    window_samples: int
    peak_ratio: float
    rising: _Branch = field(repr=False)
    falling: _Branch = field(repr=False)
    _times: tuple[float, ...] = field(repr=False)
    _trend: tuple[tuple[float, ...], ...] = field(repr=False)
    _grid: tuple[tuple[Any, ...], ...] = field(repr=False)
    _omega_bounds: tuple[float, float] = field(repr=False)
    _ratio_max: float = field(repr=False)
    _decay_per_omega: float = field(repr=False)
    _n_parameters: int = field(repr=False)

    @property
    def buffer_samples(self) -> int:
        """Post-impact samples :meth:`witness` needs (the impact sample included)."""
        return self.skip_samples + self.window_samples

    @property
    def buffer_s(self) -> float:
        """Time covered by the buffer [s]."""
        return self.buffer_samples * self.sample_period_s

    @property
    def omega_range_rad_s(self) -> tuple[float, float, float]:
        """(ω1 at x2, largest ω1, ω1 at L) of the model table [rad/s]."""
        return self.rising.low, self.rising.high, self.falling.low

    @property
    def omega_bounds_rad_s(self) -> tuple[float, float]:
        """Bounds of the fitted damped frequency ω_d [rad/s]."""
        return self._omega_bounds

    @classmethod
    def from_config(
        cls, cfg: SensorConfig, settings: FrequencySettings | None = None
    ) -> FrequencyEstimator:
        """Tabulate ω1(λ) and precompute the fit's bases (NumPy/SciPy, once; ≈ 0.5 s).

        Raises
        ------
        ModelError
            A window too short for the fit's parameters, or a band above 0.95 × Nyquist.
        """
        # the per-sample estimator stays NumPy-free: the settings' tables (NumPy) only here
        import numpy as np

        from beaksense.model.modes import (
            contact_root_table,
            first_mode_range,
            frequency_scale_rad_s,
        )

        s = settings or FrequencySettings()
        T = cfg.estimator.sample_period_s
        L, x2 = cfg.length_m, cfg.gauges.x2_m
        n = round(s.window_s / T)
        n_par = (s.trend_degree + 1) + 2 + 2 + 1  # trend, A, B, ω_d, σ, R̂
        if n < n_par + 4:
            raise ModelError(
                f"frequency window {s.window_s} s = {n} samples is too short for a degree "
                f"{s.trend_degree} trend and a damped sinusoid (at least {n_par + 4} samples)"
            )
        skip = round(s.skip_s / T)

        # ω1(λ) over the grasp zone, with the maximum inserted exactly
        lam_lo = x2 / L
        _, _, lam_peak = first_mode_range(cfg, lam_lo, 1.0)
        scale = frequency_scale_rad_s(cfg) * s.model_frequency_factor
        # (np.union1d would do, but its np.unique imports numpy.ma: 60 ms of start-up)
        lams = np.linspace(lam_lo, 1.0, s.table_points)
        i = int(np.searchsorted(lams, lam_peak))
        if not (i < lams.size and lams[i] == lam_peak):
            lams = np.insert(lams, i, lam_peak)
        w1 = np.array([r**2 * scale for r in contact_root_table(lams, 1)[:, 0]])
        k = int(np.searchsorted(lams, lam_peak))
        up_w, up_x = w1[: k + 1], lams[: k + 1] * L
        down_w, down_x = w1[k:][::-1], lams[k:][::-1] * L
        if not (np.all(np.diff(up_w) > 0) and np.all(np.diff(down_w) > 0)):  # pragma: no cover
            raise ModelError("ω1(λ) is not monotone on each side of its maximum")
        rising = _Branch(tuple(up_w.tolist()), tuple(up_x.tolist()))
        falling = _Branch(tuple(down_w.tolist()), tuple(down_x.tolist()))

        # trend basis: orthonormal polynomials on the window
        t = np.arange(n) * T
        tau = np.linspace(-1.0, 1.0, n)
        q, _ = np.linalg.qr(np.vander(tau, s.trend_degree + 1, increasing=True))
        trend = q.T

        nyquist = math.pi / T
        w_lo = max(rising.low * (1.0 - s.band_low_margin), s.grid_step_rad_s)
        w_hi = min(rising.high * (1.0 + s.band_high_margin), 0.95 * nyquist)
        if not w_lo < w_hi:
            raise ModelError(
                f"the zone's contact frequencies {rising.low:.4g}–{rising.high:.4g} rad/s "
                f"lie above 0.95 × Nyquist = {0.95 * nyquist:.4g} rad/s"
            )
        zeta = s.max_damping_ratio
        decay_per_omega = zeta / math.sqrt(1.0 - zeta * zeta)  # σ / ω_d at ζ = max
        omegas = np.linspace(w_lo, w_hi, 1 + math.ceil((w_hi - w_lo) / s.grid_step_rad_s))
        grid = []
        for sigma in s.decay_grid_per_s:
            env = np.exp(-sigma * t)
            for w in omegas:
                if sigma > decay_per_omega * w:
                    continue
                u = env * np.cos(w * t)
                v = env * np.sin(w * t)
                u -= trend.T @ (trend @ u)
                v -= trend.T @ (trend @ v)
                g11, g12, g22 = u @ u, u @ v, v @ v
                det = g11 * g22 - g12 * g12
                if det <= 1e-12 * g11 * g22:  # pragma: no cover - only for tiny windows
                    continue
                grid.append(
                    (
                        float(w),
                        float(sigma),
                        tuple(u.tolist()),
                        tuple(v.tolist()),
                        float(g22 / det),
                        float(-g12 / det),
                        float(g11 / det),
                    )
                )
        if not grid:
            raise ModelError("FrequencySettings.decay_grid_per_s leaves no grid point")
        return cls(
            settings=s,
            sample_period_s=T,
            length_m=L,
            x2_m=x2,
            skip_samples=skip,
            window_samples=n,
            peak_ratio=float(lam_peak),
            rising=rising,
            falling=falling,
            _times=tuple(t.tolist()),
            _trend=tuple(tuple(row) for row in trend.tolist()),
            _grid=tuple(grid),
            _omega_bounds=(float(w_lo), float(w_hi)),
            _ratio_max=1.0 - x2 / L,
            _decay_per_omega=decay_per_omega,
            _n_parameters=n_par,
        )

    # -- per-event path: plain Python --------------------------------------------------

    def _project_out_trend(self, x: list[float]) -> list[float]:
        """x minus its projection on the (orthonormal) trend basis."""
        for qj in self._trend:
            c = _dot(qj, x)
            x = [xi - c * qk for xi, qk in zip(x, qj, strict=True)]
        return x

    def _evaluate(self, omega: float, sigma: float, z: list[float]) -> _Point:
        """Projected fit of the damped sinusoid at (ω_d, σ) to the detrended combination z."""
        t = self._times
        env = [math.exp(-sigma * tk) for tk in t]
        eu = [e * math.cos(omega * tk) for e, tk in zip(env, t, strict=True)]
        ev = [e * math.sin(omega * tk) for e, tk in zip(env, t, strict=True)]
        u = self._project_out_trend(eu)
        v = self._project_out_trend(ev)
        g11, g12, g22 = _dot(u, u), _dot(u, v), _dot(v, v)
        det = g11 * g22 - g12 * g12
        if not det > 0.0:
            return _Point(omega, sigma, math.inf, 0.0, 0.0, [], [], [])
        i11, i12, i22 = g22 / det, -g12 / det, g11 / det
        bu, bv = _dot(u, z), _dot(v, z)
        a, b = i11 * bu + i12 * bv, i12 * bu + i22 * bv
        res = [zi - a * ui - b * vi for zi, ui, vi in zip(z, u, v, strict=True)]
        # ∂(a eu + b ev)/∂ω_d and ∂/∂σ, projected off the trend and the two sinusoid bases
        cols = []
        for d in (
            [tk * (b * ui - a * vi) for tk, ui, vi in zip(t, eu, ev, strict=True)],
            [-tk * (a * ui + b * vi) for tk, ui, vi in zip(t, eu, ev, strict=True)],
        ):
            d = self._project_out_trend(d)
            du, dv = _dot(u, d), _dot(v, d)
            cu, cv = i11 * du + i12 * dv, i12 * du + i22 * dv
            cols.append([di - cu * ui - cv * vi for di, ui, vi in zip(d, u, v, strict=True)])
        return _Point(omega, sigma, _dot(res, res), a, b, res, cols[0], cols[1])

    def combination(self, gamma1_nm: Sequence[float], gamma2_nm: Sequence[float]) -> list[float]:
        """The fitted signal: z = Γ2 − R̂ Γ1 over the window, detrended (pure Python).

        R̂ is the ratio of the two gauges' non-constant trend components (least squares),
        clipped to the static range [0, 1 − x2/L]; see the module doc.

        Raises
        ------
        UsageError
            Fewer than ``buffer_samples`` samples.
        """
        n0, n = self.skip_samples, self.window_samples
        if len(gamma1_nm) < n0 + n or len(gamma2_nm) < n0 + n:
            raise UsageError(
                f"the frequency fit needs {n0 + n} post-impact samples per gauge, got "
                f"{len(gamma1_nm)} and {len(gamma2_nm)}"
            )
        y1 = [float(x) for x in gamma1_nm[n0 : n0 + n]]
        y2 = [float(x) for x in gamma2_nm[n0 : n0 + n]]
        c1 = [_dot(qj, y1) for qj in self._trend[1:]]
        c2 = [_dot(qj, y2) for qj in self._trend[1:]]
        den = _dot(c1, c1)
        ratio = _dot(c1, c2) / den if den > 0.0 else 0.0
        ratio = min(max(ratio, 0.0), self._ratio_max) if ratio == ratio else 0.0
        return self._project_out_trend([b - ratio * a for a, b in zip(y1, y2, strict=True)])

    def fit(self, gamma1_nm: Sequence[float], gamma2_nm: Sequence[float]) -> FrequencyFit:
        """Fit the damped sinusoid to the post-impact samples (pure Python).

        Parameters
        ----------
        gamma1_nm, gamma2_nm : sequence of float
            Raw (unfiltered) Γ1 and Γ2 [N·m], at least ``buffer_samples`` each, the detected
            impact sample first; the first ``skip_samples`` are skipped and the next
            ``window_samples`` fitted.

        Returns
        -------
        FrequencyFit
            All nan (quality 0) if a sample is not finite or the signal is flat.

        Raises
        ------
        UsageError
            Fewer than ``buffer_samples`` samples.
        """
        z = self.combination(gamma1_nm, gamma2_nm)
        energy = _dot(z, z)
        if not (energy > 0.0 and math.isfinite(energy)):
            return _NO_FIT

        # 1. grid search: the largest energy captured by the projected sinusoid
        best, best_gain = self._grid[0], -1.0
        for entry in self._grid:
            bu, bv = _dot(entry[2], z), _dot(entry[3], z)
            gain = entry[4] * bu * bu + 2.0 * entry[5] * bu * bv + entry[6] * bv * bv
            if gain > best_gain:
                best, best_gain = entry, gain

        # 2. Gauss–Newton on (ω_d, σ) with the variable-projection (Kaufman) Jacobian
        w_lo, w_hi = self._omega_bounds
        s_max, zeta_slope = self.settings.max_decay_per_s, self._decay_per_omega
        p = self._evaluate(best[0], best[1], z)
        iterations = 0
        while iterations < self.settings.max_iterations:
            iterations += 1
            h11, h12, h22 = _dot(p.jw, p.jw), _dot(p.jw, p.js), _dot(p.js, p.js)
            g1, g2 = _dot(p.jw, p.res), _dot(p.js, p.res)
            det = h11 * h22 - h12 * h12
            if not det > 0.0:
                break
            d_omega = (h22 * g1 - h12 * g2) / det
            d_sigma = (h11 * g2 - h12 * g1) / det
            step, trial = 1.0, None
            for _ in range(6):
                w_new = min(max(p.omega + step * d_omega, w_lo), w_hi)
                s_new = min(max(p.sigma + step * d_sigma, 0.0), s_max, zeta_slope * w_new)
                trial = self._evaluate(w_new, s_new, z)
                if trial.rss <= p.rss:
                    break
                step *= 0.5
            else:
                break  # no descent along the step: converged within round-off
            assert trial is not None
            moved = abs(trial.omega - p.omega) + abs(trial.sigma - p.sigma)
            p = trial
            if moved < 1e-6:
                break

        # 3. covariance of (ω_d, σ), then of the pole modulus
        h11, h12, h22 = _dot(p.jw, p.jw), _dot(p.jw, p.js), _dot(p.js, p.js)
        det = h11 * h22 - h12 * h12
        s2 = p.rss / (self.window_samples - self._n_parameters)
        if det > 0.0:
            var_w, cov_ws, var_s = s2 * h22 / det, -s2 * h12 / det, s2 * h11 / det
        else:
            var_w = cov_ws = var_s = math.inf
        omega, sigma = p.omega, p.sigma
        modulus = math.hypot(omega, sigma)
        var_mod = omega * omega * var_w + 2.0 * omega * sigma * cov_ws + sigma * sigma * var_s
        return FrequencyFit(
            omega_rad_s=modulus,
            omega_std_rad_s=math.sqrt(max(var_mod, 0.0)) / modulus,
            damped_omega_rad_s=omega,
            decay_per_s=sigma,
            quality=max(0.0, 1.0 - p.rss / energy),
            amplitude_nm=math.hypot(p.a, p.b),
            iterations=iterations,
            at_bound=not (w_lo * (1.0 + 1e-9) < omega < w_hi * (1.0 - 1e-9)),
        )

    @property
    def blind_span_m(self) -> tuple[float, float] | None:
        """Contact points [m] the fit cannot see at this sampling rate: their ω1, raised by
        ``k_sigma`` model σ, lies above the band's top where the top is capped at 0.95 ×
        Nyquist; None if there are none (the band then covers the whole zone's ω1)."""
        s = self.settings
        nyquist_cap = 0.95 * math.pi / self.sample_period_s
        if self.rising.high * (1.0 + s.band_high_margin) <= nyquist_cap:
            return None
        top = nyquist_cap / (1.0 + s.k_sigma * s.model_rel_std)
        if top >= self.rising.high:
            return None
        return (self.rising.point(top), self.falling.point(top))

    def candidates(
        self, omega_rad_s: float, omega_std_rad_s: float = 0.0
    ) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Contact points [m] whose first contact-mode frequency is ω, and their 1σ [m].

        Parameters
        ----------
        omega_rad_s : float
            ω [rad/s].
        omega_std_rad_s : float
            1σ of ω from the fit [rad/s]; the model error ``model_rel_std`` · ω is added.

        Returns
        -------
        (points_m, stds_m)
            Rising branch (x2 ≤ x ≤ x*) first, then the falling one (x* ≤ x ≤ L); a branch
            contributes if ω ± k σ_ω reaches its range. At (or above) the maximum the two
            coincide and one candidate is returned.
        """
        if not math.isfinite(omega_rad_s):
            return (), ()
        s = self.settings
        std = math.hypot(omega_std_rad_s, s.model_rel_std * omega_rad_s)
        reach = s.k_sigma * std
        points: list[float] = []
        stds: list[float] = []
        for branch in (self.rising, self.falling):
            if omega_rad_s + reach < branch.low or omega_rad_s - reach > branch.high:
                continue
            w = min(max(omega_rad_s, branch.low), branch.high)
            x = branch.point(w)
            if points and abs(x - points[-1]) <= 1e-12 * self.length_m:
                continue  # both branches meet at the maximum
            points.append(x)
            stds.append(0.5 * abs(branch.point(w + std) - branch.point(w - std)))
        return tuple(points), tuple(stds)

    def witness(
        self,
        gamma1_nm: Sequence[float],
        gamma2_nm: Sequence[float],
        static_point_m: float | None = None,
        static_std_m: float | None = None,
    ) -> FrequencyWitness:
        """Fit, map and (with a static estimate) check one event (pure Python).

        Parameters
        ----------
        gamma1_nm, gamma2_nm : sequence of float
            ``buffer_samples`` raw post-impact samples of Γ1 and Γ2 [N·m] (see :meth:`fit`).
        static_point_m, static_std_m : float, optional
            Static estimate x̂_c and its 1σ [m]; without them ``consistent`` is None
            (:meth:`FrequencyWitness.checked` sets it later).
        """
        f = self.fit(gamma1_nm, gamma2_nm)
        reliable = (
            math.isfinite(f.omega_rad_s)
            and not f.at_bound
            and f.quality >= self.settings.min_quality
        )
        points, stds = self.candidates(f.omega_rad_s, f.omega_std_rad_s)
        w = FrequencyWitness(
            omega_rad_s=f.omega_rad_s,
            omega_std_rad_s=f.omega_std_rad_s,
            damping_ratio=f.decay_per_s / f.omega_rad_s if f.omega_rad_s > 0 else math.nan,
            quality=f.quality,
            candidates_m=points,
            candidates_std_m=stds,
            reliable=reliable,
            blind_span_m=self.blind_span_m,
        )
        if static_point_m is not None and static_std_m is not None:
            w = w.checked(static_point_m, static_std_m, self.settings.k_sigma)
        return w

    def witness_at(
        self,
        gamma1_nm: Any,
        gamma2_nm: Any,
        impact_index: int,
        static_point_m: float | None = None,
        static_std_m: float | None = None,
    ) -> FrequencyWitness:
        """Batch entry: :meth:`witness` on ``buffer_samples`` samples from ``impact_index``.

        ``gamma1_nm``/``gamma2_nm`` are whole recordings (NumPy arrays or sequences); the
        slice is turned into Python floats and passed to the same per-event code, so the
        result equals the streaming one.
        """
        stop = impact_index + self.buffer_samples
        a, b = gamma1_nm[impact_index:stop], gamma2_nm[impact_index:stop]
        a = a.tolist() if hasattr(a, "tolist") else list(a)
        b = b.tolist() if hasattr(b, "tolist") else list(b)
        return self.witness(a, b, static_point_m, static_std_m)


__all__ = [
    "K_SIGMA",
    "MODEL_REL_STD",
    "SKIP_S",
    "TREND_DEGREE",
    "WINDOW_S",
    "FrequencyEstimator",
    "FrequencyFit",
    "FrequencySettings",
    "FrequencyWitness",
]
