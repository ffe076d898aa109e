"""The real-time contact pipeline: filters, impact detector, estimator, event state machine.

State machine (one event per contact)::

    free ──|Γ1 − Γ1^p| > γ──▶ settling ──Δt1 = settle_s──▶ estimating
      ▲                                                       │ filtered F_c,e < release_force_n
      └────────────── rearm_s ──────────── released ◀─────────┘

* **free**: the free-motion model predicts Γ1^p (``beaksense.model.free_motion``); the
  impact instant t_c is the first valid sample with |Γ1^p − Γ1| > γ (paper IV-A).
* **settling**: the beam bounces on the object and rings at its contact frequencies; the
  detector is off, so the bounces of the first tens of milliseconds belong to this event.
* **estimating**: eqs. 10–12 on the low-pass-filtered Γ1, Γ2 and θu, every sample, each
  with a validity reason. The estimator is a steady-state one, so an estimate is valid
  only while the filtered force is steady (``steady_rate_per_s``): this rejects the
  filter's convergence after impact and the unloading before a release, when the
  filtered signals mix contact history with free-motion inertia. The event's settled
  estimate is the last valid one.
* **released**: the filtered force fell below ``release_force_n``; after ``rearm_s`` the
  free-motion model restarts at equilibrium and the detector re-arms.

Timing is counted in samples of ``sample_period_s`` (uniform sampling); times reported in
events come from the recording's ``t``.

Two entry points give identical results: :class:`StreamingPipeline` (one sample at a time,
plain Python floats, O(1) state, no NumPy per sample) and :func:`run_batch` (whole arrays,
``scipy.signal.lfilter`` for the filters and the free-motion model). A sample with a
non-finite reading never raises: it is flagged ``non_finite_input``, the filters and the
model are fed the last valid reading instead, and estimates resume with valid samples.
"""

from __future__ import annotations

import functools
import math
from dataclasses import asdict, dataclass, field
from enum import IntEnum
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from beaksense.config import SensorConfig
from beaksense.estimation.contact import (
    NON_FINITE_INPUT,
    NOT_ESTIMATING,
    NOT_STEADY,
    REASONS,
    VALID,
    ContactEstimator,
)
from beaksense.estimation.lowpass import lowpass_batch, lowpass_coefficients
from beaksense.model.free_motion import FreeMotionModel, transfer_functions
from beaksense.recording import Recording


class Phase(IntEnum):
    """State of the pipeline after a sample (see the module docstring)."""

    NO_DATA = 0
    FREE = 1
    SETTLING = 2
    ESTIMATING = 3
    RELEASED = 4

    @property
    def label(self) -> str:
        """Lower-case name, for tables and JSON."""
        return self.name.lower()


PHASES: tuple[str, ...] = tuple(p.label for p in Phase)
NO_DATA, FREE, SETTLING, ESTIMATING, RELEASED = Phase


@dataclass
class ContactEvent:
    """One contact, from the detected impact to its release (or the end of the recording).

    ``contact_point_m``/``force_n`` are the settled estimate: the last valid estimate before
    release or the end, taken at ``estimate_time_s``; ``None`` when there was none.
    """

    impact_time_s: float
    impact_index: int
    estimate_time_s: float | None = None
    estimate_index: int | None = None
    contact_point_m: float | None = None
    force_n: float | None = None
    valid: bool = False
    release_time_s: float | None = None
    release_index: int | None = None
    n_valid_estimates: int = 0
    reason: str = "no_estimate"

    def to_json(self) -> dict[str, Any]:
        """The DESIGN §4 JSON object of this event (SI units, ``null`` where none)."""
        return asdict(self)


@dataclass(frozen=True)
class PipelineSettings:
    """Everything the per-sample loop needs, as plain floats and ints."""

    b0: float
    a: float
    attitude_b0: float
    attitude_a: float
    threshold_nm: float
    settle_samples: int
    rearm_samples: int
    release_force_n: float
    steady_step: float
    sample_period_s: float
    gravity_m_s2: float

    @classmethod
    def from_config(cls, cfg: SensorConfig) -> PipelineSettings:
        est = cfg.estimator
        b0, a = lowpass_coefficients(est.cutoff_rad_s, est.sample_period_s)
        if est.attitude_filter_rad_s > 0:
            bl, al = lowpass_coefficients(est.attitude_filter_rad_s, est.sample_period_s)
        else:
            bl, al = 1.0, 0.0
        return cls(
            b0=b0,
            a=a,
            attitude_b0=bl,
            attitude_a=al,
            threshold_nm=est.impact_threshold_nm,
            settle_samples=max(1, round(est.settle_s / est.sample_period_s)),
            rearm_samples=max(1, round(est.rearm_s / est.sample_period_s)),
            release_force_n=est.release_force_n,
            steady_step=est.steady_rate_per_s * est.sample_period_s,
            sample_period_s=est.sample_period_s,
            gravity_m_s2=cfg.environment.gravity_m_s2,
        )


class StreamingPipeline:
    """Sample-by-sample pipeline with O(1) state and plain floats.

    After each :meth:`update`, the attributes ``phase``, ``residue_nm``,
    ``gamma1_filtered_nm``, ``gamma2_filtered_nm``, ``theta_u_filtered_rad``,
    ``contact_point_m``, ``force_n`` and ``reason`` describe that sample; finished events
    are in ``events`` (the open one, if any, is ``current_event``).

    Parameters
    ----------
    cfg : SensorConfig
    gravity_compensation : bool
        ``False`` gives the paper's K = 0 baseline estimator.
    threshold_nm : float, optional
        Impact threshold γ overriding ``cfg.estimator.impact_threshold_nm``.
    """

    def __init__(
        self,
        cfg: SensorConfig,
        gravity_compensation: bool = True,
        threshold_nm: float | None = None,
    ) -> None:
        s = PipelineSettings.from_config(cfg)
        self.settings = s
        self._b0, self._a = s.b0, s.a
        self._bl, self._al = s.attitude_b0, s.attitude_a
        self._gamma = s.threshold_nm if threshold_nm is None else float(threshold_nm)
        self._g = s.gravity_m_s2
        est = ContactEstimator.from_config(cfg, gravity_compensation)
        self._estimator = est
        self._L, self._x2 = est.length_m, est.x2_m
        self._rho_g = est.gravity_per_length_n_m
        self._inv_ei = 1.0 / est.flexural_rigidity_nm2
        self._half_l2 = 0.5 * est.length_m**2
        self._x2_arm = est.x2_m * (est.length_m - 0.5 * est.x2_m)
        self._l4_8 = est.length_m**4 / 8.0
        self._defl_max = 0.1 * est.length_m
        self._zone_low, self._zone_high = est.zone_low_m, est.zone_high_m
        model = FreeMotionModel.from_config(cfg)
        self._model = model
        Phi, Gam, C, D = model.discrete_state_space(s.sample_period_s)
        self._phi = [float(v) for v in Phi.ravel()]
        self._gam = [float(v) for v in Gam.ravel()]
        self._c = [float(v) for v in C.ravel()]
        self._d = [float(v) for v in D.ravel()]
        # discrete equilibrium for constant inputs: x = (I − Φ)⁻¹ Γ u
        eq = np.linalg.solve(np.eye(4) - Phi, Gam)
        self._eq = [[float(v) for v in row] for row in eq]
        self.reset()

    def reset(self) -> None:
        """Forget all state, as a new pipeline."""
        self.index = -1
        self.phase = NO_DATA
        self.events: list[ContactEvent] = []
        self.current_event: ContactEvent | None = None
        self._held: tuple[float, float, float, float] | None = None
        self._t_last = -math.inf
        self._y1 = self._y2 = self._yth = self._ytl = math.nan
        self._x = [0.0, 0.0, 0.0, 0.0]
        self._phase_until = 0
        self.residue_nm = math.nan
        self.gamma1_filtered_nm = self.gamma2_filtered_nm = math.nan
        self.theta_u_filtered_rad = math.nan
        self.contact_point_m = self.force_n = math.nan
        self.reason = NOT_ESTIMATING

    def _reset_model(self, theta_u: float) -> None:
        ug = self._g * math.cos(theta_u)
        self._x = [row[0] * theta_u + row[1] * ug for row in self._eq]

    def update(
        self,
        t_s: float,
        gamma1_nm: float,
        gamma2_nm: float,
        theta_m_rad: float,
        theta_l_rad: float = 0.0,
    ) -> int:
        """Process one sample; return the phase code after it (see ``PHASES``).

        Never raises on bad numbers: a non-finite reading is flagged and replaced by the
        last valid one for the filters and the free-motion model.
        """
        self.index = k = self.index + 1
        theta_u = theta_m_rad + theta_l_rad
        ok = (
            gamma1_nm - gamma1_nm == 0.0
            and gamma2_nm - gamma2_nm == 0.0
            and theta_u - theta_u == 0.0
        )  # finite check without calls: inf - inf and nan - nan are nan
        if ok:
            self._held = (gamma1_nm, gamma2_nm, theta_m_rad, theta_l_rad)
        else:
            held = self._held
            if held is None:  # nothing valid yet: no filter to feed
                self.reason = NON_FINITE_INPUT
                return NO_DATA
            gamma1_nm, gamma2_nm, theta_m_rad, theta_l_rad = held
            theta_u = theta_m_rad + theta_l_rad
        if t_s - t_s == 0.0 and t_s > self._t_last:
            self._t_last = t_s
        else:
            # no usable time: the previous one plus T (k T before any valid time)
            last = self._t_last
            t_s = (
                last + self.settings.sample_period_s
                if last > -math.inf
                else k * self.settings.sample_period_s
            )
            self._t_last = t_s
        b0, a = self._b0, self._a
        phase = self.phase
        if phase == NO_DATA:
            self._y1, self._y2, self._yth, self._ytl = gamma1_nm, gamma2_nm, theta_u, theta_l_rad
            self._reset_model(theta_u)
            phase = FREE
        # first-order low-pass filters (lowpass.py): y = a y + (1 − a) u
        y1o, y2o, ytho = self._y1, self._y2, self._yth
        y1 = b0 * gamma1_nm + a * y1o
        y2 = b0 * gamma2_nm + a * y2o
        yth = b0 * theta_u + a * ytho
        self._y1, self._y2, self._yth = y1, y2, yth
        # θl (IMU) smoothed for the free-motion model: θu,model = θm + low-passed θl
        ytl = self._bl * theta_l_rad + self._al * self._ytl
        self._ytl = ytl
        theta_model = theta_m_rad + ytl
        self.gamma1_filtered_nm, self.gamma2_filtered_nm, self.theta_u_filtered_rad = y1, y2, yth
        self.residue_nm = math.nan
        self.contact_point_m = self.force_n = math.nan
        self.reason = NOT_ESTIMATING

        if phase == RELEASED and k >= self._phase_until:
            phase = FREE
            self._reset_model(theta_model)
        if phase == FREE:
            theta_u = theta_model
            ug = self._g * math.cos(theta_u)
            x0, x1, x2, x3 = self._x
            c, d, p, g = self._c, self._d, self._phi, self._gam
            predicted = c[0] * x0 + c[1] * x1 + c[2] * x2 + c[3] * x3 + d[0] * theta_u + d[1] * ug
            self._x = [
                p[0] * x0 + p[1] * x1 + p[2] * x2 + p[3] * x3 + g[0] * theta_u + g[1] * ug,
                p[4] * x0 + p[5] * x1 + p[6] * x2 + p[7] * x3 + g[2] * theta_u + g[3] * ug,
                p[8] * x0 + p[9] * x1 + p[10] * x2 + p[11] * x3 + g[4] * theta_u + g[5] * ug,
                p[12] * x0 + p[13] * x1 + p[14] * x2 + p[15] * x3 + g[6] * theta_u + g[7] * ug,
            ]
            residue = gamma1_nm - predicted
            self.residue_nm = residue
            if ok and (residue > self._gamma or residue < -self._gamma):
                phase = SETTLING
                self._phase_until = k + self.settings.settle_samples
                self.current_event = ContactEvent(impact_time_s=t_s, impact_index=k)
        elif phase == SETTLING and k >= self._phase_until:
            phase = ESTIMATING
        if phase == ESTIMATING:
            self.phase = phase
            self._estimate(k, t_s, ok, y1, y2, yth, y1o, y2o, ytho)
            return self.phase
        if not ok:
            self.reason = NON_FINITE_INPUT
        self.phase = phase
        return phase

    def _estimate(
        self,
        k: int,
        t_s: float,
        ok: bool,
        y1: float,
        y2: float,
        yth: float,
        y1o: float,
        y2o: float,
        ytho: float,
    ) -> None:
        """Eqs. 10–12 on the filtered signals, the checks, the release test.

        ``y1o, y2o, ytho`` are the filtered values of the previous sample, for the
        steady-state check |F_k − F_{k−1}| ≤ ``steady_rate_per_s`` · T · F_k.
        """
        L, x2 = self._L, self._x2
        kei = self._rho_g * math.cos(yth)  # K·EI = ρ g cos θu
        torque = y1 + kei * self._half_l2  # (eq. 10)
        force = (y1 - y2 + kei * self._x2_arm) / x2  # (eq. 11)
        if ok and force < self.settings.release_force_n:
            event = self.current_event
            assert event is not None
            event.release_time_s, event.release_index = t_s, k
            self.events.append(event)
            self.current_event = None
            self.phase = RELEASED
            self._phase_until = k + self.settings.rearm_samples
            return
        point = torque / force if force != 0.0 else math.nan  # (eq. 12)
        self.contact_point_m, self.force_n = point, force
        if not ok:
            reason = NON_FINITE_INPUT
        elif force <= 0.0:
            reason = 3  # FORCE_NOT_POSITIVE
        elif not (self._zone_low <= point <= self._zone_high):
            reason = 4  # OUTSIDE_GRASP_ZONE
        else:
            tip = force * point * point * (3.0 * L - point) * self._inv_ei / 6.0
            tip -= kei * self._inv_ei * self._l4_8
            if tip > self._defl_max or tip < -self._defl_max:
                reason = 5  # DEFLECTION_OVER_LIMIT
            else:
                prev = (y1o - y2o + self._rho_g * math.cos(ytho) * self._x2_arm) / x2
                change = force - prev
                limit = self.settings.steady_step * force
                reason = VALID if -limit <= change <= limit else 6  # NOT_STEADY
        self.reason = reason
        if reason == VALID:
            event = self.current_event
            assert event is not None
            event.estimate_time_s, event.estimate_index = t_s, k
            event.contact_point_m, event.force_n = point, force
            event.valid = True
            event.reason = "ok"
            event.n_valid_estimates += 1

    def finish(self) -> list[ContactEvent]:
        """Close the open event (end of recording) and return all events."""
        if self.current_event is not None:
            self.events.append(self.current_event)
            self.current_event = None
        return self.events


@dataclass
class PipelineResult:
    """Per-sample outputs and events of a pipeline run (streaming or batch)."""

    t: NDArray[np.float64]
    phase: NDArray[np.int8]
    residue_nm: NDArray[np.float64]
    gamma1_filtered_nm: NDArray[np.float64]
    gamma2_filtered_nm: NDArray[np.float64]
    theta_u_filtered_rad: NDArray[np.float64]
    contact_point_m: NDArray[np.float64]
    force_n: NDArray[np.float64]
    reason: NDArray[np.int8]
    events: list[ContactEvent] = field(default_factory=list)
    threshold_nm: float = math.nan

    @property
    def valid(self) -> NDArray[np.bool_]:
        """True where the sample carries a valid estimate."""
        return self.reason == VALID

    def reason_names(self) -> list[str]:
        """Reason codes as names (``contact.REASONS``)."""
        return [REASONS[int(r)] for r in self.reason]

    def to_json(self) -> dict[str, Any]:
        """``{"events": [...]}`` as in DESIGN §4."""
        return {"events": [e.to_json() for e in self.events]}


def run_streaming(
    cfg: SensorConfig,
    recording: Recording,
    gravity_compensation: bool = True,
    threshold_nm: float | None = None,
) -> PipelineResult:
    """Feed a recording sample by sample through :class:`StreamingPipeline`."""
    p = StreamingPipeline(cfg, gravity_compensation, threshold_nm)
    n = len(recording)
    cols = {
        name: np.full(n, np.nan)
        for name in (
            "residue_nm",
            "gamma1_filtered_nm",
            "gamma2_filtered_nm",
            "theta_u_filtered_rad",
            "contact_point_m",
            "force_n",
        )
    }
    phase = np.zeros(n, dtype=np.int8)
    reason = np.zeros(n, dtype=np.int8)
    rows = zip(
        recording.t.tolist(),
        recording.gamma1.tolist(),
        recording.gamma2.tolist(),
        recording.theta_m.tolist(),
        recording.theta_l.tolist(),
        strict=True,
    )
    update = p.update
    res, f1, f2, fth = (cols[k] for k in list(cols)[:4])
    xc, fc = cols["contact_point_m"], cols["force_n"]
    for i, (t, g1, g2, tm, tl) in enumerate(rows):
        phase[i] = update(t, g1, g2, tm, tl)
        reason[i] = p.reason
        if phase[i] != NO_DATA:
            res[i] = p.residue_nm
            f1[i], f2[i], fth[i] = (
                p.gamma1_filtered_nm,
                p.gamma2_filtered_nm,
                p.theta_u_filtered_rad,
            )
            xc[i], fc[i] = p.contact_point_m, p.force_n
    events = p.finish()
    return PipelineResult(
        t=recording.t.copy(),
        phase=phase,
        reason=reason,
        events=events,
        threshold_nm=p._gamma,
        **cols,
    )


def _forward_fill(
    values: NDArray[np.float64], ok: NDArray[np.bool_], first: int
) -> NDArray[np.float64]:
    """Replace invalid entries by the last valid one (leading ones by the first valid)."""
    idx = np.where(ok, np.arange(values.size), 0)
    np.maximum.accumulate(idx, out=idx)
    idx[:first] = first
    return values[idx]


@functools.lru_cache(maxsize=16)
def _free_motion_filters(cfg: SensorConfig) -> tuple[FreeMotionModel, tuple]:
    """The free-motion model of ``cfg`` and its transfer functions (cached: setup costs ms)."""
    model = FreeMotionModel.from_config(cfg)
    return model, transfer_functions(model, cfg.estimator.sample_period_s)


class _ResidueSearch:
    """Free-motion residue over a segment, computed chunk by chunk until the threshold."""

    def __init__(self, cfg: SensorConfig) -> None:
        self.model, ((self.bt, self.at), (self.bg, self.ag)) = _free_motion_filters(cfg)

    def find(
        self,
        start: int,
        g1: NDArray[np.float64],
        theta: NDArray[np.float64],
        ug: NDArray[np.float64],
        ok: NDArray[np.bool_],
        threshold: float,
        residue_out: NDArray[np.float64],
    ) -> int:
        """Write residues from ``start`` on; return the impact index or ``len`` if none."""
        from scipy import signal

        n = g1.size
        th0, ug0 = theta[start], ug[start]
        static = self.model.static_base_moment(float(th0))
        zt = np.zeros(max(len(self.at), len(self.bt)) - 1)
        zg = np.zeros(max(len(self.ag), len(self.bg)) - 1)
        pos, chunk = start, 512
        while pos < n:
            end = min(n, pos + chunk)
            pt, zt = signal.lfilter(self.bt, self.at, theta[pos:end] - th0, zi=zt)
            pg, zg = signal.lfilter(self.bg, self.ag, ug[pos:end] - ug0, zi=zg)
            r = g1[pos:end] - (pt + pg + static)
            hits = np.flatnonzero(ok[pos:end] & (np.abs(r) > threshold))
            if hits.size:
                i = int(hits[0])
                residue_out[pos : pos + i + 1] = r[: i + 1]
                return pos + i
            residue_out[pos:end] = r
            pos = end
            chunk = min(chunk * 4, 1 << 20)
        return n


def run_batch(
    cfg: SensorConfig,
    recording: Recording,
    gravity_compensation: bool = True,
    threshold_nm: float | None = None,
) -> PipelineResult:
    """Whole-array pipeline; identical results to :func:`run_streaming`."""
    s = PipelineSettings.from_config(cfg)
    gamma = s.threshold_nm if threshold_nm is None else float(threshold_nm)
    n = len(recording)
    t = recording.t.astype(float)
    g1_raw, g2_raw = recording.gamma1, recording.gamma2
    tm_raw, tl_raw = recording.theta_m, recording.theta_l
    th_raw = tm_raw + tl_raw
    ok = np.isfinite(g1_raw) & np.isfinite(g2_raw) & np.isfinite(th_raw)
    phase = np.zeros(n, dtype=np.int8)
    reason = np.full(n, NOT_ESTIMATING, dtype=np.int8)
    nan = np.full(n, np.nan)
    residue = nan.copy()
    out = PipelineResult(
        t=t.copy(),
        phase=phase,
        residue_nm=residue,
        gamma1_filtered_nm=nan.copy(),
        gamma2_filtered_nm=nan.copy(),
        theta_u_filtered_rad=nan.copy(),
        contact_point_m=nan.copy(),
        force_n=nan.copy(),
        reason=reason,
        threshold_nm=gamma,
    )
    valid_idx = np.flatnonzero(ok)
    if valid_idx.size == 0:
        reason[:] = NON_FINITE_INPUT
        return out
    first = int(valid_idx[0])
    if valid_idx.size == n:  # the common case: nothing to fill
        g1, g2, th, tm, tl = g1_raw, g2_raw, th_raw, tm_raw, tl_raw
    else:
        g1 = _forward_fill(g1_raw, ok, first)
        g2 = _forward_fill(g2_raw, ok, first)
        tm = _forward_fill(tm_raw, ok, first)
        tl = _forward_fill(tl_raw, ok, first)
        th = tm + tl
    # times: a non-finite or non-increasing t is replaced by the previous time + T
    t_eff = t
    if not (np.isfinite(t).all() and np.all(t[1:] > t[:-1])):
        t_eff = t.copy()
        last = -np.inf
        for i in range(first, n):
            ti = t[i]
            if math.isfinite(ti) and ti > last:
                last = ti
            else:
                last = last + s.sample_period_s if last > -np.inf else i * s.sample_period_s
            t_eff[i] = last
    wc = cfg.estimator.cutoff_rad_s
    f1 = lowpass_batch(g1[first:], wc, s.sample_period_s)
    f2 = lowpass_batch(g2[first:], wc, s.sample_period_s)
    fth = lowpass_batch(th[first:], wc, s.sample_period_s)
    out.gamma1_filtered_nm[first:], out.gamma2_filtered_nm[first:] = f1, f2
    out.theta_u_filtered_rad[first:] = fth
    est = ContactEstimator.from_config(cfg, gravity_compensation)
    # the filtered force everywhere (eq. 11): the release test needs it
    x2 = est.x2_m
    force = np.full(n, np.nan)
    force[first:] = (
        f1 - f2 + est.gravity_per_length_n_m * np.cos(fth) * x2 * (est.length_m - 0.5 * x2)
    ) / x2
    with np.errstate(invalid="ignore"):
        release_candidates = np.flatnonzero(ok & (force < s.release_force_n))
    # the free-motion model sees θm + low-passed θl (IMU), as in the streaming path
    th_model = th.copy()
    if s.attitude_a > 0.0:
        tl_f, _ = signal.lfilter(
            [s.attitude_b0], [1.0, -s.attitude_a], tl[first:], zi=[s.attitude_a * tl[first]]
        )
        th_model[first:] = tm[first:] + tl_f
    ug = s.gravity_m_s2 * np.cos(th_model)
    search = _ResidueSearch(cfg)
    events: list[ContactEvent] = []
    spans: list[tuple[int, int]] = []
    k = first
    reason[:first] = NON_FINITE_INPUT
    while k < n:
        impact = search.find(k, g1, th_model, ug, ok, gamma, residue)
        phase[k : min(impact + 1, n)] = FREE
        if impact >= n:
            break
        event = ContactEvent(impact_time_s=float(t_eff[impact]), impact_index=impact)
        events.append(event)
        est_start = impact + s.settle_samples
        phase[impact : min(est_start, n)] = SETTLING
        if est_start >= n:
            spans.append((n, n))
            break
        r = int(np.searchsorted(release_candidates, est_start))
        release = int(release_candidates[r]) if r < release_candidates.size else n
        spans.append((est_start, release))
        phase[est_start:release] = ESTIMATING
        if release >= n:
            break
        event.release_index, event.release_time_s = release, float(t_eff[release])
        rearm = release + s.rearm_samples
        phase[release : min(rearm, n)] = RELEASED
        k = rearm
    # eqs. 10–12 and the checks, only where estimating
    idx = np.flatnonzero(phase == ESTIMATING)
    if idx.size:
        point, f_idx, code = est.estimate_arrays(
            out.gamma1_filtered_nm[idx], out.gamma2_filtered_nm[idx], out.theta_u_filtered_rad[idx]
        )
        with np.errstate(invalid="ignore"):
            steady = np.abs(f_idx - force[idx - 1]) <= s.steady_step * f_idx
        code = np.where((code == VALID) & ~steady, NOT_STEADY, code)
        code = np.where(ok[idx], code, NON_FINITE_INPUT)
        reason[idx] = code
        out.contact_point_m[idx], out.force_n[idx] = point, f_idx
    for event, (lo, hi) in zip(events, spans, strict=True):
        good = np.flatnonzero(reason[lo:hi] == VALID)
        if good.size:
            j = lo + int(good[-1])
            event.estimate_index, event.estimate_time_s = j, float(t_eff[j])
            event.contact_point_m = float(out.contact_point_m[j])
            event.force_n = float(out.force_n[j])
            event.valid, event.reason = True, "ok"
            event.n_valid_estimates = int(good.size)
    reason[(phase != ESTIMATING) & ~ok] = NON_FINITE_INPUT
    out.events = events
    return out
