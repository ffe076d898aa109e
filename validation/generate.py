"""Regenerate the independent validation set: grasps and free motions on PyElastica's rod.

The set validates the estimator on physics it was not tuned on (``beaksense validate``).
Every record is simulated by :class:`beaksense.sim.cosserat.CosseratBeak` (a Cosserat rod,
explicit steps, penalty contact, Rayleigh damping: none of it shared with the project's
own simulators) and stored noise-free: the sensors' noise, offsets and quantisation are
added when the set is run, with fixed seeds, so that one record serves every noise level.

Layout (``validation/cosserat/``)::

    families/NAME.toml     the three sensor families (beaksense configuration files)
    manifest.toml          one table per record: its scenario, split and ground truth
    records/NAME.npz       the samples (NumPy, compressed): t, gamma1, gamma2, theta_m,
                           theta_l, theta_hub, force, force_mean, contact_moment,
                           contact_arc, tip_deflection (grasps) [SI units];
                           gamma1_free, gamma2_free (grasps): the gauges of the
                           grasp's object-free twin (``--free-twins``)
    crosscheck.toml        per family: held moments and force against the co-rotational
                           statics (how far the scaled rod is from the project's beam)

Splits: a third of the records (every third grasp of each family and every third
object-free record, in the plan's order) is ``held-out``: never used to tune the
estimator, reported separately.

Usage::

    python validation/generate.py                 # everything missing (hours of CPU)
    python validation/generate.py --jobs 2        # in two processes
    python validation/generate.py --only proto-g03 --force
    python validation/generate.py --plan          # print the plan, simulate nothing
    python validation/generate.py --free-twins    # add the grasps' object-free twins

The plan is deterministic (a seeded generator plus explicit cases); changing it changes
the set, so it is versioned with the data.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE / "cosserat"
FAMILY_DIR = ROOT / "families"
RECORD_DIR = ROOT / "records"
MANIFEST = ROOT / "manifest.toml"
CROSSCHECK = ROOT / "crosscheck.toml"

#: The second, fresh held-out set (``--fresh``): drawn with another seed after the
#: estimator's development, every record held out.
FRESH = HERE / "cosserat-fresh"
FRESH_SEED = 20261225
FRESH_GRASPS = {"prototype": 12, "aluminium-rod": 4, "carbon-tube": 4}
FRESH_FREE = {"prototype": (1, 60.0), "carbon-tube": (1, 30.0)}


def use_root(root: Path) -> None:
    """Write to another set directory (its families are the main set's)."""
    global ROOT, RECORD_DIR, MANIFEST, CROSSCHECK
    ROOT = root
    RECORD_DIR = root / "records"
    MANIFEST = root / "manifest.toml"
    CROSSCHECK = root / "crosscheck.toml"


#: Numerics of the rod per family (steps a few µs; module docs of beaksense.sim.cosserat).
FAMILY_NUMERICS: dict[str, dict[str, float | int]] = {
    "prototype": {"n_elements": 40, "rotary_inertia_scale": 10.0, "shear_scale": 0.1},
    "aluminium-rod": {"n_elements": 30, "rotary_inertia_scale": 20.0, "shear_scale": 0.05},
    "carbon-tube": {"n_elements": 30, "rotary_inertia_scale": 20.0, "shear_scale": 0.05},
}
#: Grasps per family, and object-free records (count, seconds each).
GRASPS = {"prototype": 30, "aluminium-rod": 10, "carbon-tube": 10}
FREE = {"prototype": (4, 130.0), "aluminium-rod": (1, 40.0), "carbon-tube": (1, 40.0)}
#: The contact angle θ_c of every grasp [deg] (the manoeuvre's default).
CONTACT_ANGLE_DEG = 10.0


@dataclass
class Spec:
    """One record of the set: its scenario (all angles in degrees, lengths in metres)."""

    name: str
    family: str
    kind: str  # "grasp" or "free"
    split: str = "tuning"
    contact_point_m: float = math.nan
    push_deg: float = math.nan
    speed_rad_s: float = 1.0
    attitude_deg: float = 0.0
    servo: str = "compliant"
    object_stiffness_n_per_m: float = 1e5
    object_frame: str = "world"
    pitch_deg: float = 0.0
    pitch_hz: float = 0.0
    pivot_m: float = 0.0
    hold_s: float = 1.0
    duration_s: float = 0.0  # free records
    seed: int = 0  # free records: the random moves
    note: str = ""
    truth: dict[str, float] = field(default_factory=dict)


def _grasp_zone(family: str) -> tuple[float, float]:
    from beaksense.config import load_config

    cfg = load_config(FAMILY_DIR / f"{family}.toml")
    L, x2 = cfg.length_m, cfg.gauges.x2_m
    return x2 + 0.02 * L, 0.983 * L


def plan(
    seed: int = 20261224,
    grasps: dict[str, int] | None = None,
    free: dict[str, tuple[int, float]] | None = None,
    explicit_cases: bool = True,
    prefix: str = "",
) -> list[Spec]:
    """The set: explicit cases first (the hard ones seen in trials), then seeded draws."""
    rng = np.random.default_rng(seed)
    grasps = GRASPS if grasps is None else grasps
    free = FREE if free is None else free
    specs: list[Spec] = []
    # --- explicit prototype cases -----------------------------------------------------------
    explicit = [
        Spec(
            "proto-slow-250",
            "prototype",
            "grasp",
            contact_point_m=0.25,
            push_deg=3.0,
            speed_rad_s=0.05,
            note="slow closing: the s-curve over 2 s",
        ),
        Spec(
            "proto-slow-285",
            "prototype",
            "grasp",
            contact_point_m=0.285,
            push_deg=3.0,
            speed_rad_s=0.05,
            note="slow closing near the tip",
        ),
        Spec(
            "proto-flap-body",
            "prototype",
            "grasp",
            contact_point_m=0.2,
            push_deg=10.0,
            pitch_deg=2.0,
            pitch_hz=4.5,
            object_frame="body",
            note="flapping body, object held by the lower mandible",
        ),
        Spec(
            "proto-push3-285",
            "prototype",
            "grasp",
            contact_point_m=0.285,
            push_deg=3.0,
            speed_rad_s=0.3,
            note="a 3° push near the tip",
        ),
        Spec(
            "proto-fast-85",
            "prototype",
            "grasp",
            contact_point_m=0.085,
            push_deg=2.0,
            speed_rad_s=2.0,
            servo="rigid",
            note="fast rigid closing next to the second gauge",
        ),
        Spec(
            "proto-soft-200",
            "prototype",
            "grasp",
            contact_point_m=0.15,
            push_deg=8.0,
            object_stiffness_n_per_m=200.0,
            note="soft object",
        ),
        Spec(
            "proto-tilt-45",
            "prototype",
            "grasp",
            contact_point_m=0.22,
            push_deg=6.0,
            attitude_deg=45.0,
            note="nose up 45°",
        ),
        Spec(
            "proto-tilt-m45",
            "prototype",
            "grasp",
            contact_point_m=0.12,
            push_deg=15.0,
            attitude_deg=-45.0,
            note="nose down 45°, large push",
        ),
        Spec(
            "proto-flap-world",
            "prototype",
            "grasp",
            contact_point_m=0.18,
            push_deg=10.0,
            pitch_deg=1.0,
            pitch_hz=6.0,
            pivot_m=0.05,
            object_frame="world",
            object_stiffness_n_per_m=2000.0,
            note="flapping body, object fixed in the world",
        ),
    ]
    if explicit_cases:
        specs += explicit
    # --- seeded draws ------------------------------------------------------------------------
    for family, n in grasps.items():
        lo, hi = _grasp_zone(family)
        have = sum(s.family == family for s in specs)
        for i in range(n - have):
            speed = float(np.exp(rng.uniform(math.log(0.05), math.log(2.0))))
            # slow closings push less, so that the push (slowing over its angle) stays short
            push_hi = min(15.0, math.degrees(1.5 * speed / 2.0) + 2.0)
            push = float(rng.uniform(2.0, max(2.5, push_hi)))
            s = Spec(
                f"{prefix}{'proto' if family == 'prototype' else family}-g{i:02d}",
                family,
                "grasp",
                contact_point_m=float(rng.uniform(lo, hi)),
                push_deg=push,
                speed_rad_s=speed,
                attitude_deg=float(rng.uniform(-45.0, 45.0)),
                servo="rigid" if rng.random() < 0.2 else "compliant",
            )
            if s.servo == "rigid":
                s.push_deg = min(s.push_deg, 4.0)
            u = rng.random()
            if u < 0.3:  # a pitching body
                s.pitch_deg = float(rng.uniform(1.0, 4.0))
                s.pitch_hz = float(rng.uniform(3.0, 6.0))
                s.pivot_m = float(rng.choice([0.0, 0.03, 0.06]))
                if rng.random() < 0.5:
                    s.object_frame = "body"
                else:  # fixed in the world: a soft perch, a small pitch, a firm push
                    s.object_frame = "world"
                    s.pitch_deg = min(s.pitch_deg, 1.5)
                    s.object_stiffness_n_per_m = float(rng.uniform(500.0, 3000.0))
                    s.servo = "compliant"
                    s.push_deg = max(s.push_deg, 6.0)
            elif u < 0.5:  # a soft object
                s.object_stiffness_n_per_m = float(
                    np.exp(rng.uniform(math.log(200.0), math.log(5000.0)))
                )
            specs.append(s)
    # --- object-free records -------------------------------------------------------------------
    for family, (count, seconds) in free.items():
        for i in range(count):
            s = Spec(
                f"{prefix}{'proto' if family == 'prototype' else family}-free{i}",
                family,
                "free",
                duration_s=seconds,
                seed=int(rng.integers(1 << 30)),
                attitude_deg=float(rng.uniform(-45.0, 45.0)),
                servo="compliant",
            )
            if i % 2 == 0 or family != "prototype":  # flapping
                s.pitch_deg = float(rng.uniform(1.0, 4.0))
                s.pitch_hz = float(rng.uniform(3.0, 6.0))
                s.pivot_m = float(rng.choice([0.0, 0.03, 0.06]))
            specs.append(s)
    # --- splits: every third grasp of each family, every third free record, held out -------
    seen: dict[tuple[str, str], int] = {}
    for s in specs:
        key = (s.family, s.kind) if s.kind == "grasp" else ("", s.kind)
        k = seen.get(key, 0)
        seen[key] = k + 1
        s.split = "held-out" if k % 3 == 2 else "tuning"
    return specs


def fresh_plan() -> list[Spec]:
    """The fresh held-out set: drawn with :data:`FRESH_SEED`, every record ``fresh``."""
    specs = plan(FRESH_SEED, FRESH_GRASPS, FRESH_FREE, explicit_cases=False, prefix="fresh-")
    for s in specs:
        s.split = "fresh"
    return specs


def _free_trajectory(spec: Spec, cfg_open_deg: float = 30.0):
    """Random motor moves: holds and smooth moves between 2° and 40° at 0.1–3 rad/s."""
    from beaksense.sim.servo import QuinticSegment, Trajectory

    rng = np.random.default_rng(spec.seed)
    t, angle = 0.5, math.radians(cfg_open_deg)
    segments = []
    while t < spec.duration_s - 1.0:
        target = math.radians(float(rng.uniform(2.0, 40.0)))
        rate = float(np.exp(rng.uniform(math.log(0.1), math.log(3.0))))
        duration = max(0.05, 1.875 * abs(target - angle) / rate)
        if t + duration > spec.duration_s - 0.5:
            break
        segments.append(QuinticSegment(t, duration, angle, target))
        angle = target
        t += duration + float(rng.uniform(0.2, 2.5))
    return Trajectory(math.radians(cfg_open_deg), segments)


def _scene(spec: Spec):
    """The record's configuration, simulation parameters and Cosserat model."""
    from beaksense.config import load_config
    from beaksense.sim.cosserat import BodyMotion, CosseratBeak, CosseratParams, ObjectModel
    from beaksense.sim.servo import ServoParams
    from beaksense.sim.simulator import SimulationParams

    cfg = load_config(FAMILY_DIR / f"{spec.family}.toml")
    params = SimulationParams(servo=ServoParams(rigid=spec.servo == "rigid"))
    body = BodyMotion(
        math.radians(spec.pitch_deg),
        spec.pitch_hz if spec.pitch_deg > 0 else 0.0,
        0.0,
        spec.pivot_m,
        0.1,
    )
    obj = ObjectModel(stiffness_n_per_m=spec.object_stiffness_n_per_m, frame=spec.object_frame)
    model = CosseratBeak(
        cfg, params, CosseratParams(**FAMILY_NUMERICS[spec.family]), body=body, obj=obj
    )
    return cfg, params, model


def _manoeuvre(spec: Spec):
    """A grasp's motor manoeuvre: an approach of about 0.6 s at the closing rate (at least
    3° and at most 20°) onto the contact angle."""
    from beaksense.sim.scenarios import GraspManoeuvre

    theta_c = math.radians(CONTACT_ANGLE_DEG)
    approach = min(math.radians(20.0), max(math.radians(3.0), 0.6 * spec.speed_rad_s))
    return GraspManoeuvre(
        open_angle_rad=theta_c + approach,
        contact_angle_rad=theta_c,
        closing_rate_rad_s=spec.speed_rad_s,
        ramp_rad=min(math.radians(10.0), 0.5 * approach),
        hold_s=spec.hold_s,
    )


def free_twin(spec: Spec, record_dir: Path) -> str:
    """Add the grasp's object-free twin to its NPZ: the same motor manoeuvre, attitude and
    body motion with the object taken away (``gamma1_free``, ``gamma2_free``). The grasp's
    gauges less its twin's are what the contact puts into them, the reference of the
    gauge-seen detectable time (:mod:`beaksense.report.validation`)."""
    _, _, model = _scene(spec)
    man = _manoeuvre(spec)
    trajectory = man.trajectory(math.radians(spec.push_deg))
    path = record_dir / f"{spec.name}.npz"
    with np.load(path) as f:
        arrays = {k: f[k] for k in f.files}
    duration = trajectory.end_time_s + man.hold_s
    raw = model.run(
        trajectory, math.radians(spec.attitude_deg) - man.contact_angle_rad, duration, None
    )
    if raw.t_s.size != arrays["t"].size or not np.allclose(raw.t_s, arrays["t"]):
        raise RuntimeError(f"{spec.name}: the twin's samples differ from the grasp's")
    arrays.update(gamma1_free=raw.gamma1_nm, gamma2_free=raw.gamma2_nm)
    np.savez_compressed(path, **arrays)
    return spec.name


def _free_twin_job(job: tuple[Spec, str]) -> str:
    spec, record_dir = job
    return free_twin(spec, Path(record_dir))


def simulate(spec: Spec) -> Spec:
    """Simulate one record, write its NPZ, return the spec with its ground truth."""
    from beaksense.sim.scenarios import simulate_grasp, simulate_trajectory

    record_dir = Path(spec.truth.pop("_records", RECORD_DIR))
    cfg, params, model = _scene(spec)
    started = time.process_time()
    if spec.kind == "grasp":
        man = _manoeuvre(spec)
        sim = simulate_grasp(
            cfg,
            spec.contact_point_m,
            math.radians(spec.push_deg),
            attitude_rad=math.radians(spec.attitude_deg),
            params=params,
            manoeuvre=man,
            model=model,
        )
    else:
        sim = simulate_trajectory(
            cfg,
            _free_trajectory(spec),
            spec.duration_s,
            theta_l_rad=math.radians(spec.attitude_deg),
            params=params,
            model=model,
        )
    raw = sim.raw
    arrays = {
        "t": raw.t_s,
        "gamma1": raw.gamma1_nm,
        "gamma2": raw.gamma2_nm,
        "theta_m": raw.theta_motor_rad,
        "theta_l": np.asarray(raw.theta_l_rad, dtype=float),
        "theta_hub": raw.theta_hub_rad,
    }
    if spec.kind == "grasp":
        arrays.update(
            force=raw.contact_force_n,
            force_mean=raw.contact_force_mean_n,
            contact_moment=raw.contact_moment_mean_nm,
            contact_arc=raw.contact_arc_length_m,
            tip_deflection=raw.tip_deflection_m,
        )
    record_dir.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(record_dir / f"{spec.name}.npz", **arrays)
    truth: dict[str, float] = {
        "samples": float(raw.t_s.size),
        "cpu_s": round(time.process_time() - started, 1),
        "step_us": round(raw.step_s * 1e6, 4),
    }
    if spec.kind == "grasp":
        held = raw.contact_force_n[-max(2, int(0.1 / cfg.estimator.sample_period_s)) :]
        truth.update(
            first_contact_s=float(sim.first_contact_time_s),
            final_force_n=float(held.mean()),
            final_arc_m=float(np.nanmean(raw.contact_arc_length_m[-len(held) :])),
            final_tip_deflection_m=float(raw.tip_deflection_m[-1]),
            in_contact_at_end=float(np.all(raw.contact_fraction[-len(held) :] == 1.0)),
        )
    spec.truth = truth
    return spec


def crosscheck(family: str) -> dict[str, float]:
    """Held moments and force of the family's scaled rod against the co-rotational statics
    (3° rigid push and 10° compliant push, mid grasp zone)."""
    from beaksense.config import load_config
    from beaksense.sim.corotational import static_equilibrium
    from beaksense.sim.cosserat import CosseratBeak, CosseratParams
    from beaksense.sim.servo import ServoParams
    from beaksense.sim.simulator import SimulationParams

    cfg = load_config(FAMILY_DIR / f"{family}.toml")
    lo, hi = _grasp_zone(family)
    out: dict[str, float] = {}
    for label, rigid, push in (("rigid_3deg", True, 3.0), ("compliant_10deg", False, 10.0)):
        params = SimulationParams(servo=ServoParams(rigid=rigid))
        xc = 0.5 * (lo + hi)
        rod = CosseratBeak(cfg, params, CosseratParams(**FAMILY_NUMERICS[family]))
        a = rod.static_grasp(xc, math.radians(push))
        b = static_equilibrium(cfg, xc, math.radians(push), params=params)
        for key, ref in (
            ("gamma1_nm", b.gamma1_nm),
            ("gamma2_nm", b.gamma2_nm),
            ("contact_force_n", b.contact_force_n),
        ):
            out[f"{label}_{key}_rel_error"] = round(float(a[key] / ref - 1.0), 6)
    return out


def _write_manifest(specs: list[Spec]) -> None:
    import tomlkit

    doc = tomlkit.document()
    doc.add(tomlkit.comment("Generated by validation/generate.py; one table per record."))
    doc.add(tomlkit.comment("Angles in degrees, lengths in metres, forces in N."))
    records = tomlkit.aot()
    for s in specs:
        t = tomlkit.table()
        for key, value in asdict(s).items():
            if key == "truth":
                continue
            if isinstance(value, float) and not math.isfinite(value):
                continue
            t.add(key, value)
        truth = tomlkit.inline_table()
        truth.update(s.truth)
        t.add("truth", truth)
        records.append(t)
    doc.add("record", records)
    MANIFEST.write_text(tomlkit.dumps(doc), encoding="utf-8")


def load_manifest() -> dict[str, Spec]:
    """The records written so far, by name."""
    from beaksense.compat import tomllib

    if not MANIFEST.exists():
        return {}
    data = tomllib.loads(MANIFEST.read_text(encoding="utf-8"))
    out = {}
    for row in data.get("record", []):
        truth = row.pop("truth", {})
        out[row["name"]] = Spec(**row, truth=dict(truth))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--jobs", type=int, default=1, help="processes (default 1)")
    ap.add_argument("--only", nargs="*", default=None, help="record names to (re)make")
    ap.add_argument("--force", action="store_true", help="remake records that exist")
    ap.add_argument("--plan", action="store_true", help="print the plan and stop")
    ap.add_argument("--crosscheck", action="store_true", help="(re)write crosscheck.toml")
    ap.add_argument(
        "--free-twins",
        action="store_true",
        help="add each grasp's object-free twin (gamma1_free, gamma2_free) where it is missing",
    )
    ap.add_argument(
        "--fresh", action="store_true", help="the fresh held-out set (validation/cosserat-fresh)"
    )
    args = ap.parse_args(argv)
    specs = plan()
    if args.fresh:
        use_root(FRESH)
        specs = fresh_plan()
        FRESH.mkdir(parents=True, exist_ok=True)
        families = FRESH / "families"
        if not families.exists():  # the same sensors as the main set
            families.symlink_to(Path("..") / "cosserat" / "families")
    if args.plan:
        for s in specs:
            print(json.dumps({k: v for k, v in asdict(s).items() if k != "truth"}))
        print(f"{len(specs)} records", file=sys.stderr)
        return 0
    if args.crosscheck:
        import tomlkit

        doc = {family: crosscheck(family) for family in FAMILY_NUMERICS}
        CROSSCHECK.write_text(tomlkit.dumps(doc), encoding="utf-8")
        print(CROSSCHECK.read_text())
        return 0
    if args.free_twins:
        done = load_manifest()
        jobs = []
        for s in specs:
            path = RECORD_DIR / f"{s.name}.npz"
            if s.kind != "grasp" or s.name not in done or not path.exists():
                continue
            if args.only is not None and s.name not in args.only:
                continue
            with np.load(path) as f:
                if "gamma1_free" in f.files and not args.force:
                    continue
            jobs.append((done[s.name], str(RECORD_DIR)))
        print(f"{len(jobs)} object-free twins to simulate", file=sys.stderr)
        with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
            for name in pool.map(_free_twin_job, jobs):
                print(f"{name}: twin added", file=sys.stderr, flush=True)
        return 0
    done = load_manifest()
    todo = [
        s
        for s in specs
        if (args.only is None or s.name in args.only)
        and (args.force or s.name not in done or not (RECORD_DIR / f"{s.name}.npz").exists())
    ]
    print(f"{len(todo)} of {len(specs)} records to simulate", file=sys.stderr)
    for s in todo:  # where the worker processes write (they do not see use_root)
        s.truth["_records"] = str(RECORD_DIR)
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        for spec in pool.map(simulate, todo):
            done[spec.name] = spec
            # the manifest in plan order, after every record (a long run can be resumed)
            _write_manifest([done[s.name] for s in specs if s.name in done])
            print(f"{spec.name}: {spec.truth}", file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
