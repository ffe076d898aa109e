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
summarised per split and method (:func:`summarise`) and written as a Markdown table and a
figure (``beaksense validate``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from beaksense.config import SensorConfig, load_config, parse_toml
from beaksense.errors import UsageError
from beaksense.recording import Recording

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
        from beaksense.sim.sensors import NOISE_PRESETS, SensorModel, sensor_model_from_options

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
    from beaksense.sim.servo import ServoParams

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
    from beaksense.sim.sensors import NOISE_PRESETS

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
        # (the tracker's point_memory_s, the paper's filter 1/ωc) over the samples before
        est = record.cfg.estimator
        tau = est.point_memory_s if method == "beaksense" else 1.0 / est.cutoff_rad_s
        n = max(1, round(5 * tau / T))
        window = slice(max(0, k - n + 1), k + 1)
        weights = np.exp(-(k - np.arange(window.start, k + 1)) * T / tau)
        held = force[window]
        in_contact = np.isfinite(arc[window]) & (held > 0)
        if not in_contact[-1]:  # the settled estimate is of no contact
            return out
        true_f = float(np.sum(weights * held) / np.sum(weights))
        true_x = float(np.sum((weights * arc[window])[in_contact]) / np.sum(weights[in_contact]))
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
    from beaksense.estimation.pipeline import run_batch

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


def statics_table(rows: Sequence[StaticsComparison], small: float = 0.05) -> str:
    """Markdown: the grasps whose tip deflects at most ``small`` of L."""
    lines = [
        f"Grasps with a tip deflection ≤ {100 * small:g} % of L, noise-free: the settled "
        "point's error with each statics and their difference.",
        "",
        "| record | attitude [°] | tip [% of L] | elastica \\|x err\\| [mm] | linear \\|x err\\| "
        "[mm] | \\|elastica − linear\\| [mm] | elastica / linear \\|F err\\| [%] |",
        "|" + "---|" * 7,
    ]
    for c in rows:
        if not (c.tip_deflection_fraction <= small) or not math.isfinite(c.difference_m):
            continue
        lines.append(
            f"| {c.record} | {c.attitude_deg:.0f} | {100 * c.tip_deflection_fraction:.2f} "
            f"| {_mm(abs(c.elastica_point_error_m))} | {_mm(abs(c.linear_point_error_m))} "
            f"| {_mm(c.difference_m)} | {_pct(abs(c.elastica_force_error))} / "
            f"{_pct(abs(c.linear_force_error))} |"
        )
    return "\n".join(lines) + "\n"


# --- summaries, tables, figure ------------------------------------------------------------------


def _finite(values: Iterable[float]) -> NDArray[np.float64]:
    x = np.asarray(list(values), dtype=float)
    return x[np.isfinite(x)]


def summarise(
    grasps: Sequence[GraspOutcome], free: Sequence[FreeOutcome], split: str, method: str, noise: str
) -> dict[str, Any]:
    """The figures of one split, method and noise (plain numbers; nan where none)."""
    g = [o for o in grasps if o.split == split and o.method == method and o.noise == noise]
    f = [o for o in free if o.split == split and o.method == method and o.noise == noise]
    must = [o for o in g if o.must_detect]
    delays = _finite(o.delay_s for o in must if not o.missed)
    pz = [o.point_zone_s for o in must]
    fz = [o.force_zone_s for o in must]
    xe = _finite(abs(o.settled_point_error_m) for o in g)
    fe = _finite(abs(o.settled_force_relative_error) for o in g)
    pc = [o.point_covered for o in g if o.point_covered is not None]
    fc = [o.force_covered for o in g if o.force_covered is not None]

    def stat(x: NDArray[np.float64], fn: Callable[..., Any]) -> float:
        return float(fn(x)) if x.size else math.nan

    def worst(values: list[float]) -> float:
        x = np.asarray(values, dtype=float)
        return math.inf if np.any(np.isnan(x)) else (float(x.max()) if x.size else math.nan)

    return {
        "split": split,
        "method": method,
        "noise": noise,
        "grasp_runs": len(g),
        "must_detect": len(must),
        "missed": sum(o.missed for o in must),
        "delay_median_s": stat(delays, np.median),
        "delay_max_s": stat(delays, np.max),
        "false_alarms_grasps": sum(o.false_alarms for o in g),
        "free_runs": len(f),
        "free_hours": sum(o.duration_s for o in f) / 3600.0,
        "false_alarms_free": sum(o.false_alarms for o in f),
        "point_zone_max_s": worst(pz),
        "force_zone_max_s": worst(fz),
        "point_zone_missing": int(np.sum(~np.isfinite(np.asarray(pz, dtype=float)))),
        "force_zone_missing": int(np.sum(~np.isfinite(np.asarray(fz, dtype=float)))),
        "settled_point_error_max_m": stat(xe, np.max),
        "settled_force_error_max": stat(fe, np.max),
        "point_coverage": float(np.mean(pc)) if pc else math.nan,
        "force_coverage": float(np.mean(fc)) if fc else math.nan,
        "extra_events": sum(max(0, o.events_in_contact - 1) for o in g),
    }


def _ms(x: float) -> str:
    return "–" if not math.isfinite(x) else f"{1e3 * x:.0f}"


def _mm(x: float) -> str:
    return "–" if not math.isfinite(x) else f"{1e3 * x:.2f}"


def _pct(x: float) -> str:
    return "–" if not math.isfinite(x) else f"{100 * x:.1f}"


def summary_table(rows: Sequence[dict[str, Any]]) -> str:
    """The summaries as a Markdown table."""
    head = (
        "| split | method | noise | missed / must | delay median / max [ms] | false alarms "
        "grasps / free (h) | point zone max [ms] | force zone max [ms] | settled max "
        "\\|x\\| [mm] / \\|F\\| [%] | 2σ coverage x / F [%] | extra events |"
    )
    lines = [head, "|" + "---|" * 11]
    for r in rows:
        fz = (
            _ms(r["force_zone_max_s"])
            if math.isfinite(r["force_zone_max_s"])
            else (f"never in {r['force_zone_missing']}" if r["force_zone_missing"] else "–")
        )
        pz = (
            _ms(r["point_zone_max_s"])
            if math.isfinite(r["point_zone_max_s"])
            else (f"never in {r['point_zone_missing']}" if r["point_zone_missing"] else "–")
        )
        lines.append(
            f"| {r['split']} | {r['method']} | {r['noise']} | {r['missed']} / {r['must_detect']} "
            f"| {_ms(r['delay_median_s'])} / {_ms(r['delay_max_s'])} "
            f"| {r['false_alarms_grasps']} / {r['false_alarms_free']} ({r['free_hours']:.2f} h) "
            f"| {pz} | {fz} | {_mm(r['settled_point_error_max_m'])} / "
            f"{_pct(r['settled_force_error_max'])} | {_pct(r['point_coverage'])} / "
            f"{_pct(r['force_coverage'])} | {r['extra_events']} |"
        )
    return "\n".join(lines) + "\n"


def record_table(grasps: Sequence[GraspOutcome], noise: str) -> str:
    """Per grasp (seeds pooled: worst over seeds), both methods side by side."""
    by: dict[tuple[str, str], list[GraspOutcome]] = {}
    order: list[str] = []
    for o in grasps:
        if o.noise != noise:
            continue
        by.setdefault((o.record, o.method), []).append(o)
        if o.record not in order:
            order.append(o.record)
    lines = [
        "| record | split | detectable [s] | delay b / p [ms] | point zone b / p [ms] | "
        "force zone b / p [ms] | settled \\|x\\| b / p [mm] | settled \\|F\\| b / p [%] "
        "| σx / σF b | covered x / F b |",
        "|" + "---|" * 10,
    ]

    def worst(xs: list[float]) -> float:
        x = np.asarray(xs, dtype=float)
        if x.size == 0:
            return math.nan
        return math.inf if np.any(np.isnan(x)) else float(np.max(np.abs(x)))

    for name in order:
        b = by.get((name, "beaksense"), [])
        p = by.get((name, "paper"), [])
        ref = (b or p)[0]
        cov_x = sum(bool(o.point_covered) for o in b)
        cov_f = sum(bool(o.force_covered) for o in b)

        def cell(xs: list[GraspOutcome], attr: str, fmt: Callable[[float], str]) -> str:
            v = worst([getattr(o, attr) for o in xs])
            return (
                "missed"
                if math.isinf(v) and attr == "delay_s"
                else ("never" if math.isinf(v) else fmt(v))
            )

        lines.append(
            f"| {name} | {ref.split} | {ref.detectable_s:.3f} "
            f"| {cell(b, 'delay_s', _ms)} / {cell(p, 'delay_s', _ms)} "
            f"| {cell(b, 'point_zone_s', _ms)} / {cell(p, 'point_zone_s', _ms)} "
            f"| {cell(b, 'force_zone_s', _ms)} / {cell(p, 'force_zone_s', _ms)} "
            f"| {cell(b, 'settled_point_error_m', _mm)} / {cell(p, 'settled_point_error_m', _mm)} "
            f"| {cell(b, 'settled_force_relative_error', _pct)} / "
            f"{cell(p, 'settled_force_relative_error', _pct)} "
            f"| {_mm(np.nanmax([o.point_std_m for o in b]) if b else math.nan)} / "
            f"{np.nanmax([o.force_std_n for o in b]) if b else math.nan:.4f} "
            f"| {cov_x}/{len(b)} · {cov_f}/{len(b)} |"
        )
    return "\n".join(lines) + "\n"


def _shown(path: Path) -> str:
    """``path`` relative to the working directory where it lies below it."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def report_markdown(
    vset: ValidationSet,
    grasps: Sequence[GraspOutcome],
    free: Sequence[FreeOutcome],
    command: str,
    statics: Sequence[StaticsComparison] | None = None,
) -> str:
    """The whole report: definitions, the summary per split and the per-record tables."""
    rows = [
        summarise(grasps, free, split, method, noise)
        for split in vset.splits
        for noise in ("typical", "off")
        for method in METHODS
        if any(o.method == method and o.noise == noise for o in grasps)
    ]
    n_grasps = len(vset.select(kind="grasp"))
    n_free = len(vset.select(kind="free"))
    families = sorted({r.family for r in vset.records})
    text = [
        "# Validation on the independent set",
        "",
        f"`{command}` on `{_shown(vset.root)}`: {n_grasps} grasps and {n_free} object-free "
        "records "
        f"of {len(families)} sensor families ({', '.join(families)}), simulated by "
        "PyElastica's Cosserat rod; `typical` sensor noise (plus residual gauge offsets of "
        f"σ {RESIDUAL_OFFSET_NM * 1e3:g} mN·m), seeds as listed, and noise-free. b: the "
        "beaksense method (the default), p: the paper's.",
        "",
        f"Definitions: *detectable* — the contact's base moment averaged over "
        f"{DETECTABLE_WINDOW_S * 1e3:g} ms reaches {DETECTABLE_SIGMAS:g}σ of the gauge "
        f"noise (σ = {gauge_noise_nm('typical') * 1e3:g} mN·m); *delay* — detected − "
        f"detectable; a contact holding ≥ {MIN_FORCE_N:g} N must be detected; *point / force "
        f"zone* — from detectable until every later sample has a valid estimate within "
        f"±{POINT_BAND_M * 1e3:g} mm / max({FORCE_BAND_N:g} N, "
        f"{FORCE_BAND_FRACTION * 100:g} %) of the instantaneous truth, both averaged over "
        f"{DETECTABLE_WINDOW_S * 1e3:g} ms (an intermittent contact from its last episode); "
        "*settled* — the last event's settled estimate against the truth through the "
        "estimator's own average "
        "(the tracker's memory, the paper's filter); *extra events* — further events "
        "during a contact (an intermittent one, or a split).",
        "",
        "## Summary",
        "",
        summary_table(rows),
    ]
    for split in vset.splits:
        for noise in ("typical", "off"):
            sel = [o for o in grasps if o.split == split]
            if not any(o.noise == noise for o in sel):
                continue
            text += [f"## Grasps, {split}, noise {noise} (worst over seeds)", ""]
            text.append(record_table(sel, noise))
    if statics:
        text += ["## Elastica and linear statics", "", statics_table(statics)]
    alarms = [o for o in free if o.false_alarms]
    text += ["## Object-free records", ""]
    for o in sorted({(o.record, o.split) for o in free}):
        runs = [f for f in free if f.record == o[0]]
        counts = ", ".join(
            f"{m}: {sum(f.false_alarms for f in runs if f.method == m)}" for m in METHODS
        )
        text.append(
            f"- {o[0]} ({o[1]}, {runs[0].duration_s:.0f} s × {len(runs) // len(METHODS)} "
            f"runs): false alarms {counts}"
        )
    if alarms:
        text += [
            "",
            "False-alarm times [s]: "
            + "; ".join(
                f"{o.record}/{o.method}/{o.noise}/{o.seed}: "
                + ", ".join(f"{t:.2f}" for t in o.alarm_times_s[:5])
                for o in alarms
            ),
        ]
    return "\n".join(text) + "\n"


def write_results(
    out_dir: str | Path,
    vset: ValidationSet,
    grasps: Sequence[GraspOutcome],
    free: Sequence[FreeOutcome],
    command: str,
    figure: bool = True,
    statics: Sequence[StaticsComparison] | None = None,
) -> list[Path]:
    """``validation.md``, ``validation.json`` (every outcome) and ``fig_validation.png``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "validation.md", out / "validation.json"]
    paths[0].write_text(report_markdown(vset, grasps, free, command, statics), encoding="utf-8")

    def clean(d: dict[str, Any]) -> dict[str, Any]:
        return {
            k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()
        }

    doc = {
        "grasps": [clean(asdict(o)) for o in grasps],
        "free": [clean(asdict(o)) for o in free],
        "statics": [clean(asdict(c)) for c in statics or ()],
    }
    paths[1].write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    if figure:
        paths.append(plot_validation(grasps, out / "fig_validation.png"))
    return paths


def plot_validation(grasps: Sequence[GraspOutcome], path: str | Path) -> Path:
    """Delays and zone times per record, both methods, typical noise; settled errors
    against 2σ."""
    from beaksense.extras import figures

    plt = figures()
    fig, axes = plt.subplots(3, 1, figsize=(11, 9.5))
    sel = [o for o in grasps if o.noise == "typical"]
    names = list(dict.fromkeys(o.record for o in sel))
    x = np.arange(len(names))
    for ax, attr, label in (
        (axes[0], "delay_s", "detection delay after detectable [ms]"),
        (axes[1], "point_zone_s", "point within ±10 mm, after detectable [ms]"),
    ):
        for k, (method, marker) in enumerate((("beaksense", "o"), ("paper", "s"))):
            for j, name in enumerate(names):
                vals = [
                    1e3 * getattr(o, attr) for o in sel if o.record == name and o.method == method
                ]
                vals = [v if math.isfinite(v) else 1e3 for v in vals]
                ax.scatter(
                    np.full(len(vals), j + (k - 0.5) * 0.25),
                    vals,
                    marker=marker,
                    s=14,
                    color="C0" if method == "beaksense" else "C1",
                    label=method if j == 0 else None,
                )
        ax.set_ylabel(label)
        ax.set_yscale("symlog", linthresh=10)
        ax.set_xticks(x, [])
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize=8)
    b = [o for o in sel if o.method == "beaksense" and math.isfinite(o.point_std_m)]
    axes[2].scatter(
        [names.index(o.record) for o in b],
        [o.settled_point_error_m / o.point_std_m for o in b],
        s=12,
        label="x error / σx",
    )
    axes[2].scatter(
        [names.index(o.record) + 0.2 for o in b],
        [o.settled_force_error_n / o.force_std_n for o in b],
        s=12,
        label="F error / σF",
    )
    for v in (-2, 2):
        axes[2].axhline(v, color="k", lw=0.8, ls="--")
    axes[2].set_ylabel("settled error / 1σ (beaksense)")
    axes[2].set_xticks(x, names, rotation=90, fontsize=6)
    axes[2].grid(alpha=0.3)
    axes[2].legend(fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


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
    "report_markdown",
    "run_validation",
    "statics_comparison",
    "summarise",
    "write_results",
    "zone_entry_s",
]
