"""A check of each gauge's gain against the beam's known weight moment in free motion.

At rest in free motion the beam's weight bends it: Γ1 = −ρ g cos θu L²/2 and
Γ2 = −ρ g cos θu (L − x2)²/2 (ρ the linear density, θu = θm + θl). The gauges' offsets are
unknown (an auto-zero learns them), so a gain error shows only in how the readings change
with the attitude: the slope b_i of Γi against cos θu, which the model says is
−ρ g L_i²/2 (L_1 = L, L_2 = L − x2).

While the attitude changes the beam's inertia adds a moment (ρ L³ θ̈u / 3 at the base,
about 1.3e-3 N·m for a 20° minimum-jerk move in 0.5 s) larger than the change of the weight
moment itself (about 5e-4 N·m) and correlated with it, and the first mode rings on after
each move. So Γi is compared with the free-motion model's moment Γi^p
(:class:`~beaksense.model.free_motion.FreeMotionPredictor` at x = 0 and at x = x2:
gravity, inertia and the first mode), whose quasi-static part is −ρ g cos θu L_i²/2:
Γi ≈ a_i + k_i Γi^p, k_i the gain ratio, b_i = k_i · (−ρ g L_i²/2) the slope against
cos θu. Γi^p is computed from the logged angle, whose noise reaches it amplified (θ̈u)
and would bias a least-squares k_i towards 0 (0.06 on the FE simulator's typical sensor
noise); cos θu, barely touched by that noise, is the *instrument*:
k_i = cov(Γi, cos θu) / cov(Γi^p, cos θu), consistent whatever the noise on Γi^p as long
as it is uncorrelated with the attitude itself.

A verdict needs cos θu to span at least :data:`MIN_COS_SPAN` over the fitted samples;
a gain is reported when k_i differs from 1 by more than :data:`K_SIGMA` combined standard
uncertainties (the fit's standard error and the model's, :func:`model_gain_std`). The
standard error treats the residuals as independent; the first mode's ring and the few
samples of a contact before its impact is detected make them less so, which the model's
uncertainty and the 4 σ cover on the FE simulator's free motions and grasps (gain ratios
0.28–1.01, none beyond its tolerance).

:class:`GainCheckSink` runs beside the pipeline in :func:`beaksense.runner.estimate_file`
(one verdict at the end of the file) and in :class:`beaksense.runner.LiveSession` (a
verdict every second of samples: the first gauge found off is reported at once, once), and
fits the samples the pipeline marked free motion with a valid reading. A block shorter
than :data:`STEP_BELOW_SAMPLES` is predicted by the model's scalar step, a longer one by
its array twin (``scipy.signal.lfilter``: the same numbers to round-off), so that a short
recording does not pay SciPy's import.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from beaksense.config import SensorConfig
from beaksense.estimation.contact import Reason
from beaksense.estimation.pipeline import Phase
from beaksense.model.free_motion import FreeMotionModel, FreeMotionPredictor

#: Smallest span of cos θu over the fitted samples for a verdict (max − min): 0.02, an
#: attitude change from level to 11.5° (or ±6.6° around 30°). Below it the weight moment at
#: gauge 2 changes by less than 0.02 ρ g (L − x2)²/2 ≈ 9e-5 N·m on the prototype, under the
#: gauges' typical noise (2e-4 N·m) and comparable to the slow drift of a gauge's offset
#: over a recording, which the fit cannot tell from an attitude effect.
MIN_COS_SPAN = 0.02

#: Standard uncertainties of the model's weight moment ρ g L_i²/2: the beam's mass as
#: weighed, relative (2 %: 0.1 g of the prototype's 5.5 g, and the gauges' cables), and
#: each length (L, x2) as measured [m].
MASS_REL_STD = 0.02

#: Blocks shorter than this [samples] are predicted one sample at a time
#: (:meth:`FreeMotionPredictor.step`, ≈ 1.2 µs a sample and gauge, so at most ≈ 50 ms a
#: block), longer ones with :meth:`FreeMotionPredictor.predict_arrays`, whose first call
#: imports ``scipy.signal`` (≈ 0.5 s, more than stepping such a block costs).
STEP_BELOW_SAMPLES = 20_000
LENGTH_STD_M = 0.001

#: A gain is reported beyond this many combined standard uncertainties (a normal
#: deviate beyond 4 σ: 6e-5 of good gauges flagged).
K_SIGMA = 4.0

#: Live, a verdict every this many seconds of samples [s] (the fit is cumulative: each
#: verdict uses every free-motion sample so far).
LIVE_CHECK_S = 1.0

#: Fewest fitted samples for a verdict (the fit has two parameters and estimates its own
#: noise; 50 samples is 0.25 s at 200 Hz).
MIN_SAMPLES = 50


def model_gain_std(cfg: SensorConfig, gauge: int) -> float:
    """Relative standard uncertainty of the model's slope ρ g L_i²/2 of gauge 1 or 2.

    The mass to :data:`MASS_REL_STD`, and the lever arm L_i = L (gauge 1) or L − x2
    (gauge 2) to :data:`LENGTH_STD_M` per measured length, entering squared.
    """
    L = cfg.length_m
    arm = L if gauge == 1 else L - cfg.gauges.x2_m
    lengths = 1 if gauge == 1 else 2  # L alone, or L and x2
    arm_rel = 2.0 * LENGTH_STD_M * math.sqrt(lengths) / arm
    return math.hypot(MASS_REL_STD, arm_rel)


class _Fit:
    """Running means and co-moments of (x, y, z), merged block by block (Chan et al.)."""

    __slots__ = ("mean", "n", "s")

    def __init__(self) -> None:
        self.n = 0
        self.mean = np.zeros(3)
        self.s = np.zeros((3, 3))  # Σ (u − ū)(v − v̄) over u, v in (x, y, z)

    def add(self, x: NDArray[np.float64], y: NDArray[np.float64], z: NDArray[np.float64]) -> None:
        """Fold in the triples (x, y, z)."""
        m = x.size
        if m == 0:
            return
        u = np.vstack((x, y, z))
        mean = u.mean(axis=1)
        d = u - mean[:, None]
        n = self.n
        total = n + m
        e = mean - self.mean
        self.s += d @ d.T + np.outer(e, e) * (n * m / total)
        self.mean += e * (m / total)
        self.n = total

    def instrumental(self) -> tuple[float, float]:
        """Slope k of y against x with z as instrument, and its standard error."""
        n, s = self.n, self.s.tolist()
        sxz, syz, szz = s[0][2], s[1][2], s[2][2]
        if n <= 2 or sxz == 0.0 or szz <= 0.0:
            return math.nan, math.nan
        k = syz / sxz
        resid = max(s[1][1] - 2.0 * k * s[0][1] + k * k * s[0][0], 0.0)
        return k, math.sqrt(resid / (n - 2) * szz) / abs(sxz)


@dataclass(frozen=True)
class GaugeGain:
    """One gauge's gain fit.

    Attributes
    ----------
    gauge : int
        1 or 2.
    n_samples : int
        Fitted free-motion samples.
    cos_span : float
        max − min of cos θu over them.
    ratio : float
        k_i, the measured slope over the model's (1 for a right gain; NaN: no fit).
    ratio_std : float
        Its standard error from the fit.
    tolerance : float
        :data:`K_SIGMA` × the combined standard uncertainty of ``ratio``.
    slope_nm : float
        b_i = k_i · model_slope_nm, the slope of Γi against cos θu [N·m].
    model_slope_nm : float
        −ρ g L_i²/2 [N·m].
    verdict : bool
        Enough span and samples to judge.
    """

    gauge: int
    n_samples: int
    cos_span: float
    ratio: float
    ratio_std: float
    tolerance: float
    slope_nm: float
    model_slope_nm: float
    verdict: bool

    @property
    def off(self) -> bool:
        """A verdict, and the gain differs from the configured one beyond the tolerance."""
        return self.verdict and abs(self.ratio - 1.0) > self.tolerance


class GainCheck:
    """Accumulates free-motion samples and fits each gauge's gain (module docstring).

    Parameters
    ----------
    cfg : SensorConfig
    """

    def __init__(self, cfg: SensorConfig) -> None:
        self.cfg = cfg
        T = cfg.estimator.sample_period_s
        self._predictors = (
            FreeMotionPredictor(FreeMotionModel.from_config(cfg), T),
            FreeMotionPredictor(FreeMotionModel.from_config(cfg, position_m=cfg.gauges.x2_m), T),
        )
        self._fits = (_Fit(), _Fit())
        self._theta_last = math.nan  # the last finite θu (the predictors' input when NaN)
        self.cos_min, self.cos_max = math.inf, -math.inf

    def add(
        self,
        theta_u_rad: NDArray[np.float64],
        gamma1_nm: NDArray[np.float64],
        gamma2_nm: NDArray[np.float64],
        free: NDArray[np.bool_],
    ) -> None:
        """Consecutive samples; those where ``free`` is True (free motion, valid reading)
        are fitted, all move the model's state."""
        theta = np.array(theta_u_rad, dtype=float)
        finite = np.isfinite(theta)
        if not finite.all():  # hold the last finite attitude for the model
            idx = np.where(finite, np.arange(theta.size), -1)
            np.maximum.accumulate(idx, out=idx)
            theta = np.where(idx >= 0, theta[np.maximum(idx, 0)], self._theta_last)
        if math.isnan(self._theta_last):
            start = np.flatnonzero(np.isfinite(theta))
            if start.size == 0:
                return
            theta, gamma1_nm, gamma2_nm, free = (
                np.asarray(v)[start[0] :] for v in (theta, gamma1_nm, gamma2_nm, free)
            )
            for p in self._predictors:
                p.reset(float(theta[0]))
        self._theta_last = float(theta[-1])
        g = (np.asarray(gamma1_nm, float), np.asarray(gamma2_nm, float))
        use = np.asarray(free, bool) & np.isfinite(g[0]) & np.isfinite(g[1])
        for p, fit, gi in zip(self._predictors, self._fits, g, strict=True):
            if theta.size < STEP_BELOW_SAMPLES:
                predicted = np.array([p.step(t) for t in theta.tolist()])
            else:
                predicted = p.predict_arrays(theta)
            fit.add(predicted[use], gi[use], np.cos(theta[use]))
        if use.any():
            c = np.cos(theta[use])
            self.cos_min = min(self.cos_min, float(c.min()))
            self.cos_max = max(self.cos_max, float(c.max()))

    def result(self) -> tuple[GaugeGain, GaugeGain]:
        """Both gauges' fits."""
        cfg = self.cfg
        rho_g = cfg.linear_density_kg_m * cfg.environment.gravity_m_s2
        span = self.cos_max - self.cos_min if self.cos_max >= self.cos_min else 0.0
        out = []
        for gauge, fit in ((1, self._fits[0]), (2, self._fits[1])):
            arm = cfg.length_m if gauge == 1 else cfg.length_m - cfg.gauges.x2_m
            model_slope = -0.5 * rho_g * arm * arm
            n = fit.n
            k, k_std = fit.instrumental()
            tol = K_SIGMA * math.hypot(k_std, model_gain_std(cfg, gauge))
            verdict = span >= MIN_COS_SPAN and n >= MIN_SAMPLES and math.isfinite(k)
            out.append(
                GaugeGain(gauge, n, span, k, k_std, tol, k * model_slope, model_slope, verdict)
            )
        return out[0], out[1]

    def warnings(self, source: str) -> list[str]:
        """One line per gauge whose gain looks off."""
        return [line for _, line in self.gauge_warnings(source)]

    def gauge_warnings(self, source: str) -> list[tuple[int, str]]:
        """(gauge, line) for each gauge whose gain looks off."""
        out = []
        for r in self.result():
            if r.off:
                out.append(
                    (
                        r.gauge,
                        f"{source}: gauge {r.gauge} gain looks {r.ratio:.1f}× the configured one "
                        f"(slope of Γ{r.gauge} against cos θu {r.slope_nm:.3g} N·m in "
                        f"{r.n_samples} free-motion samples, cos θu spanning {r.cos_span:.3f}; "
                        f"the beam's weight gives {r.model_slope_nm:.3g} N·m, ratio "
                        f"{r.ratio:.3f} beyond 1 ± {r.tolerance:.3f}): check "
                        f"[calibration] gauge{r.gauge}_gain_nm_per_unit",
                    )
                )
        return out


class GainCheckSink:
    """:class:`GainCheck` as a sink of :class:`beaksense.runner.Runner`: fits the samples
    the pipeline marked free motion with a valid reading.

    Parameters
    ----------
    cfg : SensorConfig
    source : str
        The file (or the port), for messages.
    echo : callable, optional
        Live: a verdict every :data:`LIVE_CHECK_S` of samples, and each gauge found off is
        sent to ``echo`` as ``warning: …`` at once, once (also kept in :attr:`reported`).
    """

    #: Samples buffered by :meth:`on_sample` before they are fitted as one block.
    BUFFER = 4096

    def __init__(
        self, cfg: SensorConfig, source: str, echo: Callable[[str], None] | None = None
    ) -> None:
        self.check = GainCheck(cfg)
        self.source = source
        self._rows: list[tuple[float, float, float, bool]] = []
        self._echo = echo
        self._buffer = (
            self.BUFFER
            if echo is None
            else max(1, round(LIVE_CHECK_S / cfg.estimator.sample_period_s))
        )
        #: The live warnings sent, one per gauge at most.
        self.reported: list[str] = []
        self._reported_gauges: set[int] = set()

    def on_sample(self, sample: Sequence[Any], out: Any) -> None:
        """One sample and the pipeline after it (``phase``, ``reason``)."""
        free = int(out.phase) == Phase.FREE and int(out.reason) != Reason.NON_FINITE_INPUT
        self._rows.append((sample[3] + sample[4], sample[1], sample[2], free))
        if len(self._rows) >= self._buffer:
            self._flush()
            if self._echo is not None:
                self._report()

    def _report(self) -> None:
        """Live: send the warning of each gauge newly found off."""
        assert self._echo is not None
        for gauge, line in self.check.gauge_warnings(self.source):
            if gauge not in self._reported_gauges:
                self._reported_gauges.add(gauge)
                self.reported.append(line)
                self._echo(f"warning: {line}")

    def _flush(self) -> None:
        if self._rows:
            theta, g1, g2, free = (np.array(c) for c in zip(*self._rows, strict=True))
            self._rows = []
            self.check.add(theta, g1, g2, free.astype(bool))

    def on_block(self, block: Any, result: Any) -> None:
        """A block and its outputs."""
        free = (result.phase == Phase.FREE) & (result.reason != Reason.NON_FINITE_INPUT)
        self.check.add(block.theta_m + block.theta_l, block.gamma1, block.gamma2, free)

    def on_event(self, event: Any) -> None:
        """Nothing per event."""

    def close(self) -> None:
        """Fit the buffered samples."""
        self._flush()

    @property
    def warnings(self) -> list[str]:
        """The gain warnings."""
        return self.check.warnings(self.source)
