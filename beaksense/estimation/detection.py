"""Impact detection: a CUSUM on both gauges' innovations, or the paper's fixed threshold.

Methods
-------
``"innovations"`` (the beaksense method's default)
    The free-motion observer (:mod:`beaksense.estimation.observer`) turns the two gauges
    into innovations ν = (ν1, ν2), white in free motion. A point contact at x_c adds
    F (x_c, x_c − x2) to the gauges (x_c − x2 → 0 before the second gauge), and through the
    observer a lasting one adds M F (x_c, x_c − x2) to ν (M the observer's DC gain): a
    vector in a known cone, one-signed (F > 0). Each sample gives the generalised
    likelihood ratio of "a contact somewhere in the cone" against free motion,

        z = max over x_c of vᵀ W ν / √(vᵀ W v),   v = M (x_c, max(x_c − x2, 0)),

    with W the inverse of the innovations' covariance (learned online, below), in closed
    form: v is affine in x_c beyond x2, so the maximum is at an end of [x2, L] or at the one
    stationary point between. The statistics of many samples add up in a CUSUM (Page,
    "Continuous inspection schemes", Biometrika 1954),

        S_k = max(0, S_{k−1} + z_k − κ),     impact when S_k > h,

    so that a slow contact, whose moment grows like a ramp, piles up evidence until it is
    found, where a threshold on one sample's size would be outgrown. While the gauge
    offsets are still uncertain (after a start or a re-arm) their possible error biases z,
    and the drift grows by what 2σ of it can give. When the learned covariance exceeds the
    design's, the excess is the model's error, not noise: coherent over many samples, it
    would pile up in the CUSUM like a contact, so the drift grows by
    :data:`EXCESS_FACTOR` times its share of σ, √((c − 1)/c) with c the ratio of the traces. κ
    (``impact_drift_sigmas``) and h (``impact_alarm_sigmas``) are in σ of z: for white
    Gaussian innovations the mean time between false alarms is about
    e^{2κ(h + 1.17)}/(2κ²) samples (Siegmund), 2.5·10⁹ samples for κ = 1, h = 10; the
    innovations are not exactly white (the model's errors) and the defaults keep the
    margin measured in ``benchmarks/false-alarms.md``. The change point — the last sample
    at which S was 0 — is where the contact began to show: the auto-zero rolls its offsets
    back to before it (:meth:`beaksense.estimation.tracking.GaugeZero.rollback`).

    The covariance C of ν is learned in free motion (a running mean with memory τ,
    ``detection_memory_s``, started at the observer's design S with the weight of
    :data:`PRIOR_SAMPLES` samples, and learned from the start-up on), and W = (C + f S)⁻¹ with
    the floor f = :data:`COVARIANCE_FLOOR` (raised towards S itself when less than (1 − f) S
    was learned: noise-free inputs, quieter sensors than designed for): it follows what the
    model misses (a flapping body, a servo not quite as configured) without becoming more
    trusting than the design.
    Learning stops while S_k is above :data:`FREEZE_FRACTION` h, and every sample waits
    :data:`DELAY_SAMPLES` before it is learned (the waiting ones are dropped when S_k rises
    above it), so that the start of a contact does not teach the detector that contacts are
    noise.

``"fixed"``
    The paper's rule (IV-A): impact at the first valid sample with |r| > γ
    (``impact_threshold_nm``), r the residue at the first gauge.

Invalid samples (``ok`` False, non-finite values) never trigger and change nothing.
:meth:`ImpactDetector.step` takes one sample with plain floats.

Wild samples: a free-motion sample whose innovations alone would pass the alarm level
(:meth:`ImpactDetector.jump`) is held by the pipeline for one sample, and the next one
decides (:meth:`ImpactDetector.confirms_jump`): the gauges measure the beam's strain,
which follows its modes and cannot jump and come straight back within a sample, as one
wild reading does. A load that goes on (z > :data:`JUMP_CONFIRM_SIGMAS` at the next sample)
makes the held sample the contact's first — the impact dated there, found one sample
later; a sample that came straight back is dropped, as if it never came.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from beaksense.config.estimator import IMPACT_METHODS, EstimatorConfig
from beaksense.config.sections import BeamConfig, GaugeConfig
from beaksense.errors import ModelError
from beaksense.estimation.memory import memory_factor

#: The detector's methods (``[estimator] impact_method``).
METHODS: tuple[str, ...] = IMPACT_METHODS

# The configuration's defaults, for :class:`DetectorSettings` (one place states them:
# the key specifications of ``[estimator]``, ``[beam]`` and ``[gauges]``).
_EST = EstimatorConfig()

#: Default method (``[estimator] impact_method``'s default).
DEFAULT_METHOD = _EST.impact_method
#: The learned covariance is used as C + COVARIANCE_FLOOR · S (S the observer's design).
COVARIANCE_FLOOR = 0.25
#: The covariance is not learned while the CUSUM is above this fraction of its alarm level.
FREEZE_FRACTION = 0.25
#: The drift grows by this many times the unexplained share of σ (a coherent error of
#: that σ has a half-cycle mean of about 0.9 of it: twice it leaves a margin; chosen on the
#: tuning records of the validation set).
EXCESS_FACTOR = 2.0
#: Free innovations wait this many samples before the covariance learns them.
DELAY_SAMPLES = 8
#: The design covariance counts as this many samples when the learning starts.
PRIOR_SAMPLES = 20.0
#: After a one-sample jump, a load still on the beam at the next sample has z above this
#: [σ] (a wild reading's next sample is free motion again: z ~ N(0, 1) or below).
JUMP_CONFIRM_SIGMAS = 3.0
#: A free-motion sample that alone raises the CUSUM by more than this share of h is taken
#: back when the next sample shows no load (z at most :data:`JUMP_CONFIRM_SIGMAS`).
RETRACT_FRACTION = 0.5
#: Weight, in samples, of the load's own step as the first guess of the one-sample changes'
#: covariance in a contact (:class:`ContactPlausibility`).
CONTACT_PRIOR_SAMPLES = 4.0
#: A contact sample farther than this from every load's moments [σ] is held
#: (:class:`ContactPlausibility`; a normal deviate beyond 5σ: 3e-7 of good samples).
CONSISTENCY_SIGMAS = 5.0

#: :class:`DetectorSettings`' observer design when none is given (the fixed method, and
#: tests): M = I and S = (2·10⁻⁴ N·m)² I, the order of the prototype's gauge noise;
#: :meth:`DetectorSettings.from_config` takes both from the observer's design.
UNIT_DC_GAIN: tuple[tuple[float, ...], ...] = ((1.0, 0.0), (0.0, 1.0))
PLACEHOLDER_COVARIANCE: tuple[tuple[float, ...], ...] = ((4e-8, 0.0), (0.0, 4e-8))

_INF = math.inf
_NAN = math.nan


def beyond_threshold(residue_nm: float, threshold_nm: float) -> bool:
    """The paper's impact rule (IV-A): |r| > γ, as r > γ or −r > γ (False for a NaN r).

    The one implementation of the rule: the fixed method of :class:`ImpactDetector` and
    the paper method's free phase (:mod:`beaksense.estimation.pipeline_paper`) call it;
    the batch driver's search (NumPy, ``|r| > γ``) and the compiled walk
    (:mod:`beaksense.estimation.compiled_batch`) are its twins, checked against it in
    ``tests/test_detection.py``.
    """
    return residue_nm > threshold_nm or -residue_nm > threshold_nm


@dataclass(frozen=True)
class DetectorSettings:
    """Settings of :class:`ImpactDetector` (module docstring).

    Each field's default is that of its configuration key (``[estimator]``
    ``impact_method``, ``impact_threshold_nm``, ``sample_period_s``,
    ``impact_drift_sigmas``, ``impact_alarm_sigmas``, ``detection_memory_s``; ``[beam]
    length_m``; ``[gauges] x2_m``); the observer's M and S default to
    :data:`UNIT_DC_GAIN` and :data:`PLACEHOLDER_COVARIANCE`.

    Attributes
    ----------
    method : str
        ``"innovations"`` or ``"fixed"``.
    threshold_nm : float
        γ of the fixed method [N·m] (any γ ≥ 0; ∞ never fires).
    sample_period_s : float
        T [s].
    drift_sigmas, alarm_sigmas : float
        κ and h of the CUSUM [σ of z].
    memory_s : float
        τ of the learned innovation covariance [s].
    length_m, x2_m : float
        L and the second gauge's position [m] (the contact cone).
    dc_gain : tuple of tuple of float
        The observer's M (2×2).
    innovation_covariance : tuple of tuple of float
        The observer's design S (2×2) [N·m²].
    """

    method: str = DEFAULT_METHOD
    threshold_nm: float = _EST.impact_threshold_nm
    sample_period_s: float = _EST.sample_period_s
    drift_sigmas: float = _EST.impact_drift_sigmas
    alarm_sigmas: float = _EST.impact_alarm_sigmas
    memory_s: float = _EST.detection_memory_s
    length_m: float = BeamConfig().length_m
    x2_m: float = GaugeConfig().x2_m
    dc_gain: tuple[tuple[float, ...], ...] = UNIT_DC_GAIN
    innovation_covariance: tuple[tuple[float, ...], ...] = PLACEHOLDER_COVARIANCE

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ModelError(f"impact method {self.method!r} must be one of {METHODS}")
        if not self.threshold_nm >= 0.0:
            raise ModelError(f"DetectorSettings.threshold_nm = {self.threshold_nm!r} must be >= 0")
        for name in ("sample_period_s", "drift_sigmas", "alarm_sigmas", "memory_s"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise ModelError(f"DetectorSettings.{name} = {value!r} must be finite and > 0")
        if not (0.0 < self.x2_m < self.length_m):
            raise ModelError("DetectorSettings: the second gauge must lie inside (0, L)")
        (s11, s12), (_, s22) = self.innovation_covariance
        if not (s11 > 0 and s22 > 0 and s11 * s22 > s12 * s12):
            raise ModelError("DetectorSettings.innovation_covariance must be positive definite")

    @classmethod
    def from_config(cls, cfg: Any, **overrides: Any) -> DetectorSettings:
        """Settings from ``cfg`` (``[estimator]`` keys and the observer's design);
        ``overrides`` replace fields (e.g. ``method="fixed"``)."""
        # the per-sample detector stays NumPy-free: the observer's design (NumPy) only here
        from beaksense.estimation.observer import observer_design

        est = cfg.estimator
        values: dict[str, Any] = {
            "method": est.impact_method,
            "threshold_nm": float(est.impact_threshold_nm),
            "sample_period_s": float(est.sample_period_s),
            "drift_sigmas": float(est.impact_drift_sigmas),
            "alarm_sigmas": float(est.impact_alarm_sigmas),
            "memory_s": float(est.detection_memory_s),
            "length_m": float(cfg.length_m),
            "x2_m": float(cfg.gauges.x2_m),
        }
        if values["method"] == "innovations" or overrides.get("method") == "innovations":
            design = observer_design(cfg)
            values["dc_gain"] = design.dc_gain
            values["innovation_covariance"] = design.innovation_covariance
        values.update(overrides)
        return cls(**values)


class ImpactDetector:
    """The impact detector on one sample at a time (module docstring).

    After each :meth:`step`: ``statistic`` (S, the CUSUM [σ]), ``z`` (the sample's cone
    statistic [σ]), ``change_samples`` (samples since S was last 0: the contact's onset, at
    an impact) and ``threshold_nm`` (the gauge-1 innovation that alone would raise S to its
    alarm level at the next sample [N·m]; γ for the fixed method).

    Parameters
    ----------
    settings : DetectorSettings, optional
    """

    __slots__ = (
        "_bias_gain",
        "_c11",
        "_c12",
        "_c22",
        "_excess",
        "_f11",
        "_f12",
        "_f22",
        "_h",
        "_kappa",
        "_lam",
        "_m",
        "_n",
        "_p",
        "_pending",
        "_retract",
        "_s",
        "_u_max",
        "_w",
        "_wm",
        "change_samples",
        "innovations",
        "settings",
        "statistic",
        "threshold_nm",
        "z",
    )

    def __init__(self, settings: DetectorSettings | None = None) -> None:
        self.settings = s = settings or DetectorSettings()
        self.innovations = s.method == "innovations"
        self._kappa = s.drift_sigmas
        self._h = s.alarm_sigmas
        self._lam = memory_factor(s.sample_period_s, s.memory_s)
        (m11, m12), (m21, m22) = s.dc_gain
        self._m = (m11, m12, m21, m22)
        # v(x) = M (x, x − x2) = x p − x2 s for x ≥ x2; v(x2) ∝ M e1, the ray of x ≤ x2
        self._p = (m11 + m12, m21 + m22)
        self._s = (m12, m22)
        self._u_max = s.length_m / s.x2_m
        (s11, s12), (_, s22) = s.innovation_covariance
        self._f11, self._f12, self._f22 = (COVARIANCE_FLOOR * v for v in (s11, s12, s22))
        self.reset()

    def reset(self) -> None:
        """Start of a free segment (re-arm): the CUSUM at 0, the covariance at the design."""
        s = self.settings
        (s11, s12), (_, s22) = s.innovation_covariance
        self._c11, self._c12, self._c22 = s11, s12, s22
        self._n = PRIOR_SAMPLES
        self._pending: list[tuple[float, float]] = []
        self.statistic = 0.0
        self.change_samples = 0
        self.z = _NAN
        self._retract: tuple[float, int] | None = None
        self._weights()
        if not self.innovations:
            self.threshold_nm = s.threshold_nm

    def _weights(self) -> None:
        """W = (C + f S)⁻¹ and the cone's quadratic forms, after C changed."""
        # the floor: the design S where little was learned, f S on top of a learned C
        # at least (1 − f) S (noise-free inputs, or quieter sensors than designed for)
        f11, f12, f22 = self._f11, self._f12, self._f22
        floor = 1.0 - (self._c11 + self._c22) * COVARIANCE_FLOOR / (f11 + f22)
        scale = 1.0 if floor <= COVARIANCE_FLOOR else floor / COVARIANCE_FLOOR
        a11, a12, a22 = self._c11 + scale * f11, self._c12 + scale * f12, self._c22 + scale * f22
        det = a11 * a22 - a12 * a12
        w11, w12, w22 = a22 / det, -a12 / det, a11 / det
        p1, p2 = self._p
        s1, s2 = self._s
        # W p, W s; A = pᵀWp, B = pᵀWs, D = sᵀWs (x2 folded in: u = x/x2)
        wp = (w11 * p1 + w12 * p2, w12 * p1 + w22 * p2)
        ws = (w11 * s1 + w12 * s2, w12 * s1 + w22 * s2)
        A = p1 * wp[0] + p2 * wp[1]
        B = p1 * ws[0] + p2 * ws[1]
        D = s1 * ws[0] + s2 * ws[1]
        u = self._u_max
        q0 = math.sqrt(max(A - 2.0 * B + D, 1e-300))  # u = 1: the second gauge (and before)
        qL = math.sqrt(max(u * u * A - 2.0 * u * B + D, 1e-300))  # u = L/x2: the tip
        self._w = (wp, ws, A, B, D, q0, qL)
        self._wm = (w11, w12, w22)
        # what the noise model does not explain: innovations larger than the design's are a
        # model error, coherent over many samples (a flapping body, a servo not quite as
        # configured), not noise that averages out; the drift grows by its share in σ
        ratio = (self._c11 + self._c22) * COVARIANCE_FLOOR / (f11 + f22)
        self._excess = EXCESS_FACTOR * math.sqrt((ratio - 1.0) / ratio) if ratio > 1.0 else 0.0
        # the largest z per unit gauge offset error: ‖W^½ M‖, √ of the largest eigenvalue
        # of Mᵀ W M
        m11, m12, m21, m22 = self._m
        t11 = m11 * (w11 * m11 + w12 * m21) + m21 * (w12 * m11 + w22 * m21)
        t12 = m11 * (w11 * m12 + w12 * m22) + m21 * (w12 * m12 + w22 * m22)
        t22 = m12 * (w11 * m12 + w12 * m22) + m22 * (w12 * m12 + w22 * m22)
        half = 0.5 * (t11 + t22)
        self._bias_gain = math.sqrt(
            half + math.sqrt(max(half * half - (t11 * t22 - t12 * t12), 0.0))
        )
        # the gauge-1 innovation of unit size: its best z over the two ends of the cone
        e0 = (wp[0] - ws[0]) / q0
        eL = (u * wp[0] - ws[0]) / qL
        unit = max(e0, eL)
        self.threshold_nm = (self._h - self.statistic + self._kappa) / unit if unit > 0 else _INF

    def cone_statistic(self, nu1_nm: float, nu2_nm: float) -> float:
        """z [σ]: the largest normalised projection of ν on a contact's direction."""
        wp, ws, A, B, D, q0, qL = self._w
        alpha = wp[0] * nu1_nm + wp[1] * nu2_nm  # pᵀWν
        beta = ws[0] * nu1_nm + ws[1] * nu2_nm  # sᵀWν
        u = self._u_max
        z = (alpha - beta) / q0
        zl = (u * alpha - beta) / qL
        if zl > z:
            z = zl
        den = beta * A - alpha * B
        if den != 0.0:
            us = (beta * B - alpha * D) / den
            if 1.0 < us < u:
                q = us * us * A - 2.0 * us * B + D
                if q > 0.0:
                    zs = (us * alpha - beta) / math.sqrt(q)
                    if zs > z:
                        z = zs
        return z

    def innovation_norm(self, nu1_nm: float, nu2_nm: float) -> float:
        """‖ν‖ [σ]: the innovations' size in the learned covariance, √(νᵀ W ν), whatever
        their direction (a contact's lies in the cone, where ‖ν‖ = z)."""
        w11, w12, w22 = self._wm
        q = w11 * nu1_nm * nu1_nm + 2.0 * w12 * nu1_nm * nu2_nm + w22 * nu2_nm * nu2_nm
        return math.sqrt(q) if q > 0.0 else 0.0

    def jump(self, nu1_nm: float, nu2_nm: float) -> bool:
        """True when this sample's innovations alone are as large as the alarm level from
        rest, in any direction (‖ν‖ > h + κ; |ν1| > γ for the fixed rule): an abrupt change,
        which the pipeline holds for a sample before it believes it (:meth:`confirms_jump`).
        """
        if not self.innovations:
            return beyond_threshold(nu1_nm, self.settings.threshold_nm)
        return self.innovation_norm(nu1_nm, nu2_nm) > self._h + self._kappa

    def confirms_jump(self, nu1_nm: float, nu2_nm: float) -> bool:
        """True when the sample after a :meth:`jump` still shows a load on the beam (z >
        :data:`JUMP_CONFIRM_SIGMAS`; |ν1| > γ/2 for the fixed rule). The gauges measure the
        beam's strain, which follows its modes: it cannot jump and come straight back
        within one sample, as a wild reading (a bit error, a spike on the line) does."""
        if not self.innovations:
            return beyond_threshold(nu1_nm, 0.5 * self.settings.threshold_nm)
        return self.cone_statistic(nu1_nm, nu2_nm) > JUMP_CONFIRM_SIGMAS

    def learn(self, nu1_nm: float, nu2_nm: float) -> None:
        """Take one free-motion innovation into the covariance (no detection): a running
        mean that starts with the design's weight of :data:`PRIOR_SAMPLES` samples and
        forgets with τ = ``memory_s``."""
        if not (-_INF < nu1_nm < _INF and -_INF < nu2_nm < _INF) or not self.innovations:
            return
        self._n += 1.0
        w = 1.0 / self._n
        if w < 1.0 - self._lam:
            w = 1.0 - self._lam
        self._c11 += w * (nu1_nm * nu1_nm - self._c11)
        self._c12 += w * (nu1_nm * nu2_nm - self._c12)
        self._c22 += w * (nu2_nm * nu2_nm - self._c22)
        self._weights()

    def step(
        self, nu1_nm: float, nu2_nm: float = 0.0, ok: bool = True, offset_std_nm: float = 0.0
    ) -> bool:
        """One sample: True if it is the impact. Invalid samples never are and change
        nothing.

        Parameters
        ----------
        nu1_nm, nu2_nm : float
            The innovations at the two gauges [N·m] (the fixed method uses ``nu1_nm`` as
            the residue r).
        ok : bool
            The sample is valid.
        offset_std_nm : float
            1σ of the gauge offsets subtracted before the observer [N·m]: an offset error
            biases every z alike, so the drift grows by the z that 2σ of it can give
            (large right after a start, when the offsets are still being learned).
        """
        if not ok or not (-_INF < nu1_nm < _INF and -_INF < nu2_nm < _INF):
            return False
        if not self.innovations:
            return beyond_threshold(nu1_nm, self.settings.threshold_nm)
        z = self.cone_statistic(nu1_nm, nu2_nm)
        self.z = z
        base = self.statistic
        retract = self._retract
        self._retract = None
        if retract is not None and z <= JUMP_CONFIRM_SIGMAS:
            # the last sample alone raised S by half the alarm level, and this one shows no
            # load on the beam: a load that came stays (its innovations stay above
            # JUMP_CONFIRM_SIGMAS, :meth:`confirms_jump`), a wild reading goes; its share
            # is taken back, so that it neither raises the alarm nor dates the onset
            base, self.change_samples = retract
        drift = self._kappa + self._excess + 2.0 * offset_std_nm * self._bias_gain
        S = base + z - drift
        if z - drift > RETRACT_FRACTION * self._h:
            self._retract = (base, self.change_samples)
        if S <= 0.0:
            S = 0.0
            self.change_samples = 0
        else:
            self.change_samples += 1
        self.statistic = S
        if self._h < S:
            return True
        if FREEZE_FRACTION * self._h > S:  # learn the covariance in free motion,
            # DELAY_SAMPLES late: a contact's first samples are dropped as the CUSUM rises
            pending = self._pending
            pending.append((nu1_nm, nu2_nm))
            if len(pending) > DELAY_SAMPLES:
                self.learn(*pending.pop(0))
        else:
            self._pending.clear()
            wp, ws, _, _, _, q0, qL = self._w
            u = self._u_max
            unit = max((wp[0] - ws[0]) / q0, (u * wp[0] - ws[0]) / qL)
            self.threshold_nm = (self._h - S + self._kappa) / unit if unit > 0 else _INF
        return False


class ContactPlausibility:
    """Is a sample of a held contact one the beam can produce? One sample at a time.

    While a contact is tracked the gauges read the gravity- and offset-free moments
    M = (M1, M2) of what loads the beam. Two rules (docs/theory.md §5.4):

    * **Consistent with a load.** A load at x on the beam adds F (x, max(x − x2, 0)) to M
      (x1 = 0 < x2 < x ≤ L): M1 and M2 of the same sign, M2/M1 between 0 (a load at or
      before x2) and (L − x2)/L (at the tip), and so for any one-signed distribution of
      loads. A sample whose Mahalanobis distance from that double cone (its lower edge
      widened by the grasp zone's tolerance) exceeds ``consistency_sigmas`` is
      :meth:`inconsistent`. The upper edge is |M2| = |M1|, not the tip's (L − x2)/L: the
      beam's own weight and inertia, which the tracker leaves out, add moments of
      either sign to the contact's and move a contact at the tip beyond (L − x2)/L (29 mm
      beyond the tip, noise-free, for a grasp near the tip of a pitching body in the
      validation set), never to 1.
    * **No jump that comes straight back.** The beam's strain follows its modes: a new
      load can change M within a sample, but M cannot jump and come straight back, as a
      wild reading does. A sample whose change from the last accepted one exceeds
      ``alarm_sigmas`` (:meth:`jump`) is held by the pipeline, and so is an inconsistent
      one; if the next sample is back within ``confirm_sigmas`` of the last accepted one
      (:meth:`comes_back`) it was wild, else the change goes on and both enter the fit.

    The σ of both is the covariance C of the one-sample changes ΔM of the accepted samples
    (a running mean with memory ``memory_s``, about the slowest contact mode's period, so
    that it holds the ring of the contact modes at the sampling rate), each variance floored
    at 2 σ_M² (the gauge noise, in each of the two samples of a change) + σ_b² (the offsets'
    uncertainty): a floor, not an addition, since the learned C already holds the noise's
    changes (added, the noise counted twice and the level stood √2 higher in a quiet hold).
    C starts at the load's own step: a step load S rings about its new level by at most S
    in an undamped linear beam, so the first changes of an event are judged
    against |M|² at its reference sample (the valid one before its first estimating
    sample, which is judged against it), with the weight of
    :data:`CONTACT_PRIOR_SAMPLES` samples. While C is that first guess its level is loose
    (11 ‖M_ref‖), so a change beyond what the onset can do in a sample is a jump too:
    2 ‖M_ref‖ (the step's ring, peak to trough) plus what the measured closing adds
    (:meth:`start`'s ``closing_step_nm``) plus ``alarm_sigmas`` √floor.

    Parameters
    ----------
    x2_m, length_m : float
        The second gauge's position and L [m].
    zone_tolerance_m : float
        Allowance on both ends of the grasp zone [m] (``grasp_zone_tolerance_m``).
    sample_period_s, memory_s : float
        T and the covariance's memory [s].
    alarm_sigmas, confirm_sigmas, consistency_sigmas : float
        The levels of a jump, of a change that goes on and of an inconsistent sample [σ].
    """

    __slots__ = (
        "_bound2",
        "_c11",
        "_c12",
        "_c22",
        "_confirm2",
        "_floor",
        "_h2",
        "_k2",
        "_min_weight",
        "_n",
        "_p1",
        "_p2",
        "_r_high",
        "_r_low",
        "_w11",
        "_w12",
        "_w22",
        "started",
    )

    def __init__(
        self,
        x2_m: float,
        length_m: float,
        zone_tolerance_m: float,
        sample_period_s: float,
        memory_s: float,
        alarm_sigmas: float,
        confirm_sigmas: float = JUMP_CONFIRM_SIGMAS,
        consistency_sigmas: float = CONSISTENCY_SIGMAS,
    ) -> None:
        low = x2_m - zone_tolerance_m
        # the cone's edges: M2/M1 of a load at x2 less the tolerance (0 for any load before
        # x2), and 1, |M2| = |M1| (the class docstring)
        self._r_low = (low - x2_m) / low if low > 0.0 else -_INF
        self._r_high = 1.0
        self._min_weight = 1.0 - memory_factor(sample_period_s, memory_s)
        self._h2 = alarm_sigmas * alarm_sigmas
        self._confirm2 = confirm_sigmas * confirm_sigmas
        self._k2 = consistency_sigmas * consistency_sigmas
        self.started = False

    def start(
        self, m1_nm: float, m2_nm: float, floor_nm2: float, closing_step_nm: float = _INF
    ) -> None:
        """The first estimating sample of an event: the reference, C at its step, and the
        floor [N²·m²] (2 σ_M² + σ_b²: the noise level and the offsets are frozen during a
        contact).

        ``closing_step_nm`` [N·m] is the most that the closing can add to ‖M‖ in a sample
        (the pipeline's ``_closing_step_nm``): with it, a change of M beyond
        2 ‖M_ref‖ (the step's ring, peak to trough) + ``closing_step_nm`` +
        ``alarm_sigmas`` √floor (the noise) is a jump whatever C is (∞: no such bound)."""
        s2 = m1_nm * m1_nm + m2_nm * m2_nm
        bound = 2.0 * math.sqrt(s2) + closing_step_nm + math.sqrt(self._h2 * floor_nm2)
        self._bound2 = bound * bound
        self._c11, self._c12, self._c22 = s2, 0.0, s2
        self._n = CONTACT_PRIOR_SAMPLES
        self._p1, self._p2 = m1_nm, m2_nm
        self.started = True
        self.set_floor(floor_nm2)

    def set_floor(self, floor_nm2: float) -> None:
        """The noise floor under C's variances [N²·m²] (2 σ_M² + σ_b²), and W = C_f⁻¹, C_f
        the learned C with each diagonal term at least the floor."""
        self._floor = floor_nm2
        self._weights()

    def _weights(self) -> None:
        """W for the jump tests: the inverse of C with its variances floored."""
        f = self._floor
        c11, c12, c22 = self._c11, self._c12, self._c22
        a11, a22 = (c11 if c11 > f else f), (c22 if c22 > f else f)
        det = a11 * a22 - c12 * c12
        if det > 0.0:
            self._w11, self._w12, self._w22 = a22 / det, -c12 / det, a11 / det
        else:  # nothing learned and no floor (noise-free, at rest): judge nothing
            self._w11 = self._w12 = self._w22 = 0.0

    def _norm2(self, d1: float, d2: float) -> float:
        return self._w11 * d1 * d1 + 2.0 * self._w12 * d1 * d2 + self._w22 * d2 * d2

    def cone_distance2(self, m1_nm: float, m2_nm: float) -> float:
        """Squared Mahalanobis distance [σ²] of M from the loads' double cone (0 inside), in
        σ of C + floor."""
        a = m2_nm - self._r_low * m1_nm
        b = self._r_high * m1_nm - m2_nm
        if (a >= 0.0 and b >= 0.0) or (a <= 0.0 and b <= 0.0):
            return 0.0
        # outside (rare: computed only then): V = (C + floor)⁻¹ — a level, not a change,
        # carries the tracker's model errors besides the noise, and the floor added keeps
        # this test as loose as it was; the nearest point is on one of the edges' lines
        # through the origin, at distance² pᵀVp − (eᵀVp)² / eᵀVe along e = (1, r)
        f = self._floor
        a11, a12, a22 = self._c11 + f, self._c12, self._c22 + f
        det = a11 * a22 - a12 * a12
        if not det > 0.0:
            return 0.0
        w11, w12, w22 = a22 / det, -a12 / det, a11 / det
        wp1, wp2 = w11 * m1_nm + w12 * m2_nm, w12 * m1_nm + w22 * m2_nm
        pwp = m1_nm * wp1 + m2_nm * wp2
        best = pwp
        for r in (self._r_low, self._r_high):
            ewe = w11 + 2.0 * w12 * r + w22 * r * r
            if ewe > 0.0:
                ewp = wp1 + r * wp2
                q = pwp - ewp * ewp / ewe
                if q < best:
                    best = q
        return best if best > 0.0 else 0.0

    def inconsistent(self, m1_nm: float, m2_nm: float) -> bool:
        """True when no load on the beam gives M within ``consistency_sigmas``."""
        a = m2_nm - self._r_low * m1_nm
        b = self._r_high * m1_nm - m2_nm
        if (a >= 0.0 and b >= 0.0) or (a <= 0.0 and b <= 0.0):  # inside (the usual case)
            return False
        return self.cone_distance2(m1_nm, m2_nm) > self._k2

    def jump(self, m1_nm: float, m2_nm: float) -> bool:
        """True when M changed from the last accepted sample by more than ``alarm_sigmas``."""
        d1, d2 = m1_nm - self._p1, m2_nm - self._p2
        return self._norm2(d1, d2) > self._h2 or d1 * d1 + d2 * d2 > self._bound2

    def comes_back(self, m1_nm: float, m2_nm: float) -> bool:
        """After a :meth:`jump`: True when M is back within ``confirm_sigmas`` of the last
        accepted sample (the held one was wild)."""
        return self._norm2(m1_nm - self._p1, m2_nm - self._p2) <= self._confirm2

    def accept(self, m1_nm: float, m2_nm: float) -> None:
        """An accepted sample: its change enters C, and it is the next reference."""
        d1, d2 = m1_nm - self._p1, m2_nm - self._p2
        self._n = n = self._n + 1.0
        w = 1.0 / n
        if w < self._min_weight:
            w = self._min_weight
        self._c11 = self._c11 + w * (d1 * d1 - self._c11)
        self._c12 = self._c12 + w * (d1 * d2 - self._c12)
        self._c22 = self._c22 + w * (d2 * d2 - self._c22)
        self._p1, self._p2 = m1_nm, m2_nm
        self._weights()


__all__ = [
    "CONSISTENCY_SIGMAS",
    "CONTACT_PRIOR_SAMPLES",
    "COVARIANCE_FLOOR",
    "DEFAULT_METHOD",
    "DELAY_SAMPLES",
    "EXCESS_FACTOR",
    "FREEZE_FRACTION",
    "JUMP_CONFIRM_SIGMAS",
    "METHODS",
    "PRIOR_SAMPLES",
    "RETRACT_FRACTION",
    "ContactPlausibility",
    "DetectorSettings",
    "ImpactDetector",
    "beyond_threshold",
]
