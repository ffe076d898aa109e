"""Validation on a set of simulated grasps the estimator was not tuned on.

A *validation set* is a directory (``validation/cosserat`` in the repository, made by
``validation/generate.py`` with PyElastica's Cosserat rod) holding sensor families
(configuration files), a manifest of records (their scenario, split and ground truth) and
the records' noise-free samples (NumPy ``.npz``). :func:`run_validation` reads each record
with sensor noise (the ``typical`` preset plus random residual offsets, fixed seeds) and
noise-free, runs both estimators on it and measures, against the simulator's truth:

* **detectable** — the first sample at which the contact's moment at the base (the
  contact force times its lever about the hub, averaged over each sample interval by the
  simulator), averaged over :data:`DETECTABLE_WINDOW_S`, reaches
  :data:`DETECTABLE_SIGMAS` times the gauge noise σ of the noise preset (for noise-free
  runs too, so that both share one reference);
* **detected**, **delay** (detected − detectable), **missed** (no event in a contact whose
  held force is at least :data:`MIN_FORCE_N`), **false alarms** (events before the first
  contact, and every event of an object-free record);
* **point zone** and **force zone** — from detectable to the earliest sample after which
  every sample has a valid estimate within ±:data:`POINT_BAND_M` of the contact's arc
  length, or within max(:data:`FORCE_BAND_N`, :data:`FORCE_BAND_FRACTION` of it) of the
  instantaneous force, both averaged over :data:`DETECTABLE_WINDOW_S` (for an intermittent
  contact, from the time the episode that holds to the end became detectable);
* **settled errors** of the last contact event (the one that holds at the end: an
  intermittent contact makes several), point and force against the truth through the
  estimator's own average before the event's settled estimate (an exponential memory of
  ``point_memory_s`` for the beaksense method, of 1/ωc for the paper's: a force that
  oscillates with a flapping body is compared with its own mean), its 1σ and whether the
  error lies within 2σ.

The results are records of plain numbers (:class:`GraspOutcome`, :class:`FreeOutcome`),
summarised per split and method and written as a Markdown table and a figure by
:mod:`beaksense.report.validation_report` (``beaksense validate``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from beaksense.config import SensorConfig, load_config, parse_toml
from beaksense.errors import UsageError
from beaksense.estimation.lowpass import lowpass_coefficients
from beaksense.estimation.memory import memory_factor
from beaksense.estimation.pipeline import run_batch
from beaksense.recording import Recording
from beaksense.sim.sensors import NOISE_PRESETS, SensorModel, sensor_model_from_options
from beaksense.sim.servo import ServoParams

#: Averaging window of the contact's base moment for detectability [s].
DETECTABLE_WINDOW_S = 0.010
#: A contact is detectable once that average reaches this many gauge-noise σ.
DETECTABLE_SIGMAS = 5.0
#: Contacts with a smaller held force need not be detected [N].
MIN_FORCE_N = 0.03
#: Half-width of the contact point's band [m].
POINT_BAND_M = 0.010
#: The force's band: the larger of this [N] and :data:`FORCE_BAND_FRACTION` of the truth.
FORCE_BAND_N = 0.03
FORCE_BAND_FRACTION = 0.05
#: Residual gauge offsets drawn per seed [N·m] (after a zeroing at start-up).
RESIDUAL_OFFSET_NM = 1e-4
#: The noise presets a set can be read with.
NOISES = ("typical", "off")
#: Both estimators, the beaksense method first.
METHODS = ("beaksense", "paper")


@dataclass
class ValidationRecord:
    """One record of a set: its manifest entry, sensor configuration and true samples."""

    name: str
    family: str
    kind: str
    split: str
    spec: dict[str, Any]
    cfg: SensorConfig
    arrays: dict[str, NDArray[np.float64]]

    @property
    def truth(self) -> dict[str, float]:
        """The manifest's ground truth (first contact, held force, …)."""
        return dict(self.spec.get("truth", {}))

    def recording(self, noise: str, seed: int) -> Recording:
        """The record as the sensors would log it: ``noise`` ("typical" or "off") with the
        seed ``seed`` (typical: the preset plus residual offsets of σ
        :data:`RESIDUAL_OFFSET_NM` drawn from the seed)."""

        a = self.arrays
        if noise == "off":
            model = SensorModel()
        elif noise == "typical":
            rng = np.random.default_rng(10_000 + seed)
            options = dict(NOISE_PRESETS["typical"], seed=seed)
            # the gauges saturate at the sensor's own full scale
            options["gauge_full_scale_nm"] = self.cfg.gauges.range_nm
            options["gauge1_offset_nm"] = float(rng.normal(0.0, RESIDUAL_OFFSET_NM))
            options["gauge2_offset_nm"] = float(rng.normal(0.0, RESIDUAL_OFFSET_NM))
            model = sensor_model_from_options(options)
        else:
            raise UsageError(f"noise {noise!r} is not one of {', '.join(NOISES)}")
        g1, g2, tm, tl = model.read(self.cfg, a["gamma1"], a["gamma2"], a["theta_m"], a["theta_l"])
        return Recording.from_arrays(a["t"], g1, g2, tm, tl, source=f"{self.name} ({noise})")


@dataclass
class ValidationSet:
    """A directory's families and records (:func:`load_set`)."""

    root: Path
    records: list[ValidationRecord]

    @property
    def splits(self) -> list[str]:
        """The splits present, in the order tuning, held-out, then any other."""
        present = list(dict.fromkeys(r.split for r in self.records))
        order = {"tuning": 0, "held-out": 1}
        return sorted(present, key=lambda s: order.get(s, 2))

    def select(self, split: str | None = None, kind: str | None = None) -> list[ValidationRecord]:
        """The records of a split ("tuning", "held-out") and kind ("grasp", "free")."""
        return [
            r
            for r in self.records
            if (split is None or r.split == split) and (kind is None or r.kind == kind)
        ]


def record_config(family: SensorConfig, spec: dict[str, Any]) -> SensorConfig:
    """The sensor configuration of one record: its family's, with the servo it was
    simulated with (a compliant servo's k_s, c_s and hub inertia: what a user of that
    sensor configures; the simulator's :class:`~beaksense.sim.servo.ServoParams`) and, for a
    pitching body, the distance of its pitch axis behind the joint (the robot's geometry)."""

    pivot = float(spec.get("pivot_m", 0.0)) if spec.get("pitch_deg", 0.0) > 0 else 0.0
    if spec.get("servo", "compliant") == "rigid":
        return family.with_values(
            estimator__servo_compliance_rad_per_nm=0.0, estimator__body_pivot_m=pivot
        )
    servo = ServoParams()
    return family.with_values(
        estimator__servo_compliance_rad_per_nm=1.0 / servo.stiffness_nm_rad,
        estimator__servo_damping_nms_per_rad=servo.damping_nms_rad,
        estimator__hub_inertia_kg_m2=servo.hub_inertia_kg_m2,
        estimator__body_pivot_m=pivot,
    )


def load_set(root: str | Path, names: Iterable[str] | None = None) -> ValidationSet:
    """Read a validation set (module docstring); ``names`` restricts it to those records.

    Raises
    ------
    UsageError
        No manifest, a record without its samples, or a family without its configuration.
    """
    root = Path(root)
    manifest = root / "manifest.toml"
    if not manifest.is_file():
        raise UsageError(f"{root}: not a validation set (no manifest.toml)")
    try:
        data = parse_toml(manifest.read_text(encoding="utf-8"), str(manifest), UsageError)
    except UnicodeDecodeError as exc:
        raise UsageError(f"{manifest}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    wanted = None if names is None else set(names)
    configs: dict[str, SensorConfig] = {}
    records = []
    for row in data.get("record", []):
        name = row["name"]
        if wanted is not None and name not in wanted:
            continue
        family = row["family"]
        if family not in configs:
            path = root / "families" / f"{family}.toml"
            if not path.is_file():
                raise UsageError(f"{manifest}: record {name}: no family file {path}")
            configs[family] = load_config(path)
        samples = root / "records" / f"{name}.npz"
        if not samples.is_file():
            raise UsageError(f"{manifest}: record {name}: no samples {samples}")
        with np.load(samples) as npz:
            arrays = {k: np.asarray(npz[k], dtype=float) for k in npz.files}
        records.append(
            ValidationRecord(
                name,
                family,
                row["kind"],
                row["split"],
                row,
                record_config(configs[family], row),
                arrays,
            )
        )
    if wanted is not None and len(records) < len(wanted):
        missing = sorted(wanted - {r.name for r in records})
        raise UsageError(f"{manifest}: no record(s) named {', '.join(missing)}")
    return ValidationSet(root, records)


# --- measuring one run ----------------------------------------------------------------------


@dataclass
class GraspOutcome:
    """What one estimator did on one grasp read with one noise seed (SI units; nan: none).

    ``detected_s`` and the delays are nan for a missed contact; ``settled_*`` describe the
    last event after the first contact."""

    record: str
    family: str
    split: str
    method: str
    noise: str
    seed: int
    first_contact_s: float
    detectable_s: float
    detected_s: float
    delay_s: float
    seen_s: float
    seen_delay_s: float
    missed: bool
    must_detect: bool
    false_alarms: int
    events_in_contact: int
    point_zone_s: float
    force_zone_s: float
    settled_point_error_m: float
    settled_force_error_n: float
    settled_force_relative_error: float
    point_std_m: float
    force_std_n: float
    point_covered: bool | None
    force_covered: bool | None
    true_point_m: float
    true_force_n: float


@dataclass
class FreeOutcome:
    """What one estimator did on an object-free record: its events are false alarms."""

    record: str
    family: str
    split: str
    method: str
    noise: str
    seed: int
    duration_s: float
    false_alarms: int
    alarm_times_s: list[float] = field(default_factory=list)


def _rolling_mean(x: NDArray[np.float64], n: int) -> NDArray[np.float64]:
    """Mean over the last ``n`` samples (fewer at the start)."""
    c = np.cumsum(np.concatenate(([0.0], x)))
    k = np.arange(1, x.size + 1)
    lo = np.maximum(k - n, 0)
    return (c[k] - c[lo]) / (k - lo)


def detectable_time_s(
    t: NDArray[np.float64], contact_moment_nm: NDArray[np.float64], sigma_nm: float, T: float
) -> float:
    """The first time the contact's base moment, averaged over :data:`DETECTABLE_WINDOW_S`,
    reaches :data:`DETECTABLE_SIGMAS` σ (nan if never)."""
    n = max(1, round(DETECTABLE_WINDOW_S / T))
    avg = _rolling_mean(np.asarray(contact_moment_nm, dtype=float), n)
    over = np.flatnonzero(avg >= DETECTABLE_SIGMAS * sigma_nm)
    return float(t[over[0]]) if over.size else math.nan


def gauge_seen_time_s(
    t: NDArray[np.float64],
    contact_share_nm: Sequence[NDArray[np.float64]],
    sigma_nm: float,
    T: float,
) -> float:
    """The first time the contact's share of a gauge — the grasp's reading less its
    object-free twin's (the same motor manoeuvre, attitude and body motion, the object
    taken away) — averaged over :data:`DETECTABLE_WINDOW_S`, reaches
    :data:`DETECTABLE_SIGMAS` σ in size at either gauge (nan if never).

    Where the contact's base moment F x_c (:func:`detectable_time_s`) is what the object
    pushes on the beam, this is what reaches the gauges: a light touch first sets the beam
    ringing, and the base strain follows its modes, not the contact force."""
    n = max(1, round(DETECTABLE_WINDOW_S / T))
    seen = np.zeros(t.size, dtype=bool)
    for share in contact_share_nm:
        seen |= np.abs(_rolling_mean(np.asarray(share, dtype=float), n)) >= (
            DETECTABLE_SIGMAS * sigma_nm
        )
    over = np.flatnonzero(seen)
    return float(t[over[0]]) if over.size else math.nan


def zone_entry_s(t: NDArray[np.float64], inside: NDArray[np.bool_], start_s: float) -> float:
    """The earliest time ≥ ``start_s`` after which every sample is ``inside`` (nan if the
    last sample is not)."""
    idx = np.flatnonzero(t >= start_s - 1e-12)
    if idx.size == 0 or not inside[-1]:
        return math.nan
    outside = np.flatnonzero(~inside[idx])
    k = idx[0] if outside.size == 0 else idx[outside[-1]] + 1
    return float(t[k]) if k < t.size else math.nan


def gauge_noise_nm(noise: str) -> float:
    """σ of the typical preset's gauge noise [N·m] (the detectability reference)."""

    return float(NOISE_PRESETS["typical"]["gauge_noise_std_nm"])


def measure_grasp(
    record: ValidationRecord, method: str, noise: str, seed: int, result: Any
) -> GraspOutcome:
    """The :class:`GraspOutcome` of a pipeline ``result`` on ``record``."""
    a = record.arrays
    t = a["t"]
    T = record.cfg.estimator.sample_period_s
    force = a["force"]
    truth = record.truth
    first = float(truth.get("first_contact_s", math.nan))
    detectable = detectable_time_s(t, a["contact_moment"], gauge_noise_nm(noise), T)
    if "gamma1_free" in a and "gamma2_free" in a:
        shares = (a["gamma1"] - a["gamma1_free"], a["gamma2"] - a["gamma2_free"])
        seen = gauge_seen_time_s(t, shares, gauge_noise_nm(noise), T)
    else:
        seen = math.nan
    held = float(truth.get("final_force_n", force[-1]))
    events = list(result.events)
    alarms = sum(e.impact_time_s < first - 1e-9 for e in events)
    in_contact = [e for e in events if e.impact_time_s >= first - 1e-9]
    detected = in_contact[0].impact_time_s if in_contact else math.nan
    arc = a["contact_arc"]
    valid = np.asarray(result.valid, dtype=bool)
    x_est = np.asarray(result.contact_point_m, dtype=float)
    f_est = np.asarray(result.force_n, dtype=float)
    # estimates and truth averaged over DETECTABLE_WINDOW_S (an isolated sample of noise is
    # not a departure), a sample counting only where every estimate of the window is valid
    n_avg = max(1, round(DETECTABLE_WINDOW_S / T))
    valid_all = _rolling_mean(valid.astype(float), n_avg) > 1.0 - 1e-9
    with np.errstate(invalid="ignore"):
        x_avg = _rolling_mean(np.where(valid, x_est, 0.0), n_avg)
        f_avg = _rolling_mean(np.where(valid, f_est, 0.0), n_avg)
        arc_avg = _rolling_mean(np.nan_to_num(arc), n_avg)
        f_true = _rolling_mean(force, n_avg)
        point_in = valid_all & (np.abs(x_avg - arc_avg) <= POINT_BAND_M)
        band = np.maximum(FORCE_BAND_N, FORCE_BAND_FRACTION * np.abs(f_true))
        force_in = valid_all & (np.abs(f_avg - f_true) <= band)
    ref = detectable if math.isfinite(detectable) else first
    # an intermittent contact (a world-fixed object under a pitching body, a bounce) is
    # tracked from its last onset: the zones are measured from the time the contact that
    # holds to the end became detectable
    lost = np.flatnonzero(a["force_mean"] <= 0.0)
    lost = lost[t[lost] > ref]
    zone_ref = ref
    if lost.size:
        last = int(lost[-1]) + 1
        if last < t.size:
            again = detectable_time_s(
                t[last:], a["contact_moment"][last:], gauge_noise_nm(noise), T
            )
            zone_ref = again if math.isfinite(again) else float(t[last])
    pz = zone_entry_s(t, point_in, zone_ref)
    fz = zone_entry_s(t, force_in, zone_ref)
    ref_zone = zone_ref
    nan = math.nan
    out = GraspOutcome(
        record=record.name,
        family=record.family,
        split=record.split,
        method=method,
        noise=noise,
        seed=seed,
        first_contact_s=first,
        detectable_s=detectable,
        detected_s=detected,
        delay_s=detected - detectable if math.isfinite(detectable) else nan,
        seen_s=seen,
        seen_delay_s=detected - seen if math.isfinite(seen) else nan,
        missed=not in_contact,
        must_detect=held >= MIN_FORCE_N,
        false_alarms=alarms,
        events_in_contact=len(in_contact),
        point_zone_s=pz - ref_zone,
        force_zone_s=fz - ref_zone,
        settled_point_error_m=nan,
        settled_force_error_n=nan,
        settled_force_relative_error=nan,
        point_std_m=nan,
        force_std_n=nan,
        point_covered=None,
        force_covered=None,
        true_point_m=nan,
        true_force_n=nan,
    )
    # the settled estimate is the last event's (a contact that chatters, or an object fixed
    # in the world under a pitching body, makes several events; the last one holds)
    event = in_contact[-1] if in_contact else None
    if event is not None and event.valid and event.estimate_time_s is not None:
        k = int(np.searchsorted(t, event.estimate_time_s - 1e-12))
        # the truth through the estimator's own average: an exponential memory of τ
        # (the tracker's point_memory_s, the paper's filter 1/ωc) over the samples before;
        # the tracker's starts at the sample after the impact (it forgets the free beam),
        # the paper's filters run through it
        est = record.cfg.estimator
        if method == "beaksense":
            tau = est.point_memory_s
            lam = memory_factor(T, tau)
        else:
            tau = 1.0 / est.cutoff_rad_s
            lam = lowpass_coefficients(est.cutoff_rad_s, T)[1]
        n = max(1, round(5 * tau / T))
        first_k = event.impact_index + 1 if method == "beaksense" else 0
        window = slice(max(0, k - n + 1, min(first_k, k)), k + 1)
        weights = lam ** (k - np.arange(window.start, k + 1)).astype(float)
        window_force = force[window]
        touching = np.isfinite(arc[window]) & (window_force > 0)
        if not touching[-1]:  # the settled estimate is of no contact
            return out
        true_f = float(np.sum(weights * window_force) / np.sum(weights))
        true_x = float(np.sum((weights * arc[window])[touching]) / np.sum(weights[touching]))
        out.true_point_m, out.true_force_n = true_x, true_f
        out.settled_point_error_m = float(event.contact_point_m) - true_x
        out.settled_force_error_n = float(event.force_n) - true_f
        out.settled_force_relative_error = out.settled_force_error_n / true_f
        if event.contact_point_std_m is not None and event.force_std_n is not None:
            out.point_std_m = float(event.contact_point_std_m)
            out.force_std_n = float(event.force_std_n)
            out.point_covered = abs(out.settled_point_error_m) <= 2 * out.point_std_m
            out.force_covered = abs(out.settled_force_error_n) <= 2 * out.force_std_n
    return out


def measure_free(
    record: ValidationRecord, method: str, noise: str, seed: int, result: Any
) -> FreeOutcome:
    """The :class:`FreeOutcome` of a pipeline ``result`` on an object-free ``record``."""
    t = record.arrays["t"]
    times = [float(e.impact_time_s) for e in result.events]
    return FreeOutcome(
        record.name,
        record.family,
        record.split,
        method,
        noise,
        seed,
        float(t[-1] - t[0]),
        len(times),
        times,
    )


# --- running a set ----------------------------------------------------------------------------


def method_config(cfg: SensorConfig, method: str, **overrides: Any) -> SensorConfig:
    """``cfg`` with the estimator ``method`` (and ``[estimator]`` overrides)."""
    values = {f"estimator__{k}": v for k, v in overrides.items()}
    return cfg.with_values(estimator__method=method, **values)


def run_validation(
    vset: ValidationSet,
    seeds: Sequence[int] = (0, 1, 2),
    methods: Sequence[str] = METHODS,
    noises: Sequence[str] = NOISES,
    overrides: dict[str, Any] | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> tuple[list[GraspOutcome], list[FreeOutcome]]:
    """Run every record × method × (noise, seed) and measure it.

    Noise-free runs use one seed (nothing is drawn). ``overrides`` are ``[estimator]`` keys
    for both methods (e.g. ``{"offset_memory_s": 0.0}``). ``progress(done, total, record)``
    is called after each run.
    """

    grasps: list[GraspOutcome] = []
    free: list[FreeOutcome] = []
    runs = [
        (r, m, n, s)
        for r in vset.records
        for m in methods
        for n in noises
        for s in (seeds if n != "off" else seeds[:1])
    ]
    for i, (record, method, noise, seed) in enumerate(runs):
        cfg = method_config(record.cfg, method, **(overrides or {}))
        result = run_batch(cfg, record.recording(noise, seed))
        if record.kind == "grasp":
            grasps.append(measure_grasp(record, method, noise, seed, result))
        else:
            free.append(measure_free(record, method, noise, seed, result))
        if progress is not None:
            progress(i + 1, len(runs), record.name)
    return grasps, free


@dataclass
class StaticsComparison:
    """One grasp's settled estimate with the elastica and with the linear statics
    (noise-free, the beaksense method), against the truth."""

    record: str
    split: str
    attitude_deg: float
    tip_deflection_fraction: float
    elastica_point_error_m: float
    linear_point_error_m: float
    elastica_force_error: float
    linear_force_error: float

    @property
    def difference_m(self) -> float:
        """|x_elastica − x_linear| [m]."""
        return abs(self.elastica_point_error_m - self.linear_point_error_m)


def statics_comparison(vset: ValidationSet) -> list[StaticsComparison]:
    """Every grasp read noise-free with ``statics = "elastica"`` and ``"linear"``."""
    out: list[StaticsComparison] = []
    grasps = ValidationSet(vset.root, vset.select(kind="grasp"))
    runs = {
        st: {
            o.record: o
            for o in run_validation(
                grasps, (0,), ("beaksense",), ("off",), overrides={"statics": st}
            )[0]
        }
        for st in ("elastica", "linear")
    }
    for r in grasps.records:
        e, lin = runs["elastica"][r.name], runs["linear"][r.name]
        tip = float(r.truth.get("final_tip_deflection_m", math.nan)) / r.cfg.length_m
        out.append(
            StaticsComparison(
                r.name,
                r.split,
                float(r.spec.get("attitude_deg", 0.0)),
                abs(tip),
                e.settled_point_error_m,
                lin.settled_point_error_m,
                e.settled_force_relative_error,
                lin.settled_force_relative_error,
            )
        )
    return out


__all__ = [
    "DETECTABLE_SIGMAS",
    "DETECTABLE_WINDOW_S",
    "FORCE_BAND_FRACTION",
    "FORCE_BAND_N",
    "METHODS",
    "MIN_FORCE_N",
    "NOISES",
    "POINT_BAND_M",
    "FreeOutcome",
    "GraspOutcome",
    "StaticsComparison",
    "ValidationRecord",
    "ValidationSet",
    "detectable_time_s",
    "load_set",
    "measure_free",
    "measure_grasp",
    "run_validation",
    "statics_comparison",
    "zone_entry_s",
]
