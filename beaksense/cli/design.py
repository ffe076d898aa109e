"""Designing a sensor: ``design``, ``optimise``, ``sweep``.

Examples::

    beaksense design --noise typical --out design-out
    beaksense design --config my-rod.toml --noise typical --write
    beaksense optimise --band-mm 90,300 --max-mass-g 6 --out opt
    beaksense sweep sweep.toml --out results.parquet --workers 2
"""

from __future__ import annotations

import math
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

import click

from beaksense.cli.options import (
    POSITIVE,
    check_outputs_or_exit,
    config_option,
    echo_info,
    echo_json,
    finite,
    json_option,
    load_config_or_exit,
    refuse_stdout,
    require_extras_or_exit,
)
from beaksense.config import SensorConfig
from beaksense.errors import BeaksenseError
from beaksense.worksize import MAX_FREE_MOTION_SAMPLES, check_work_size

CONFIG_OPTION = config_option()
_load = load_config_or_exit

_NOISE_HELP = (
    "Noise model: a preset (typical, off) or key=value pairs as for `simulate --noise`, "
    "e.g. gauge_noise_std_nm=2e-4,gauge_adc_step_nm=1e-4."
)


def _noise(spec: str):
    from beaksense.design.accuracy import sensor_model_from_name

    try:
        return sensor_model_from_name(spec)
    except BeaksenseError as exc:
        raise click.BadParameter(str(exc), param_hint="--noise") from exc


def _band(text: str | None, option: str) -> tuple[float, float] | None:
    if text is None:
        return None
    try:
        lo, hi = (float(v) * 1e-3 for v in text.split(","))
    except ValueError:
        raise click.BadParameter(
            f"{text!r}: give two numbers LO,HI in mm", param_hint=option
        ) from None
    if not (0 < lo < hi):
        raise click.BadParameter(f"{text!r}: need 0 < LO < HI", param_hint=option)
    return lo, hi


def _check_free_motion(cfg: SensorConfig, free_motion_s: float) -> None:
    """Refuse a free motion of more samples than the limit: the auto-zero's weights are
    computed sample by sample over it (no --force: a longer one changes nothing the
    offsets' memory keeps)."""
    try:
        check_work_size(
            f"--free-motion-s {free_motion_s:g} at {cfg.estimator.sample_period_s:g} s",
            free_motion_s / cfg.estimator.sample_period_s,
            MAX_FREE_MOTION_SAMPLES,
            "samples",
            None,
        )
    except BeaksenseError as exc:
        raise click.BadParameter(str(exc), param_hint="--free-motion-s") from exc


@click.command("design")
@CONFIG_OPTION
@click.option("--noise", default="typical", show_default=True, help=_NOISE_HELP)
@click.option(
    "--push-deg", default=10.0, show_default=True, help="Motor push past first contact [°]."
)
@click.option(
    "--servo-stiffness",
    default=0.6,
    show_default=True,
    help="Servo output stiffness k_s [N·m/rad]; inf for a rigid servo.",
)
@click.option(
    "--nearest-contact-mm",
    type=POSITIVE,
    default=None,
    help="The nearest contact point the application expects [mm] (warns if x2 is beyond).",
)
@click.option(
    "--free-motion-s",
    type=POSITIVE,
    default=1.0,
    show_default=True,
    help="Free motion before a grasp [s], > 0: how long the beaksense auto-zero has to learn "
    "the gauge offsets (their error does not average out); at most "
    "beaksense.worksize.MAX_FREE_MOTION_SAMPLES samples.",
)
@click.option("--no-threshold", is_flag=True, help="Skip the free-motion runs of the γ rule.")
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Write design.txt and design.png into this directory.",
)
@click.option(
    "--write",
    is_flag=True,
    help="Put the recommended cut-off and threshold into the --config file (comments kept).",
)
@json_option("the assessment and its table")
def design_cmd(
    config_path: Path | None,
    noise: str,
    push_deg: float,
    servo_stiffness: float,
    nearest_contact_mm: float | None,
    free_motion_s: float,
    no_threshold: bool,
    out_dir: Path | None,
    write: bool,
    as_json: bool,
) -> None:
    """Predicted accuracy, frequencies vs sampling, cut-off, threshold and limits of a design.

    The 1σ contact-point and force errors come from first-order propagation of the noise
    model through the estimator's equations (paper eqs. 10–12) with its averaging.
    """
    if write and config_path is None:
        raise click.UsageError("--write needs --config FILE (the file to write into)")
    refuse_stdout("--out", out_dir, "a directory")
    require_extras_or_exit(None if out_dir is None else ("matplotlib", "design --out (design.png)"))
    from beaksense.design.accuracy import PushForce
    from beaksense.design.assessment import assess_design

    cfg = _load(config_path)
    _check_free_motion(cfg, free_motion_s)
    sensors = _noise(noise)
    try:
        push = PushForce(math.radians(push_deg), servo_stiffness)
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    nearest = None if nearest_contact_mm is None else nearest_contact_mm * 1e-3
    runs = 0 if no_threshold else 18
    with click.progressbar(
        length=runs,
        label="free-motion runs for the threshold",
        file=sys.stderr,
    ) as bar:
        result = assess_design(
            cfg,
            sensors,
            noise_label=noise,
            push=push,
            nearest_contact_m=nearest,
            threshold=not no_threshold,
            on_step=lambda: bar.update(1),
            free_motion_s=free_motion_s,
        )
    text = result.format()
    echo = echo_info(as_json)
    if as_json:
        echo_json(design_json(result))
    else:
        click.echo(text)
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / "design.txt").write_text(text + "\n", encoding="utf-8")
        result.figure().savefig(out_dir / "design.png", dpi=110)
        echo(f"wrote {out_dir / 'design.txt'} and {out_dir / 'design.png'}")
    if write:
        from beaksense.config_edit import set_config_values

        values = result.config_values()
        try:
            set_config_values(config_path, values)  # type: ignore[arg-type]
        except BeaksenseError as exc:
            raise click.ClickException(str(exc)) from exc
        pairs = ", ".join(f"{k} = {v:g}" for k, v in values["estimator"].items())
        echo(f"wrote {pairs} into [estimator] of {config_path}")


def design_json(result: Any) -> dict[str, Any]:
    """``design --json``: the numbers of the text (SI units), the table over every
    contact point of the grasp zone rather than nine of them."""
    import numpy as np

    cfg, est, n = result.cfg, result.cfg.estimator, result.noise
    i_lim = int(np.argmin(result.force_limit_n))
    cov = result.offset_covariance_nm2
    bias = result.point_bias_m
    return {
        "source": str(cfg.source),
        "noise": result.noise_label,
        "length_m": cfg.length_m,
        "x2_m": cfg.gauges.x2_m,
        "flexural_rigidity_nm2": cfg.flexural_rigidity_nm2,
        "mass_kg": result.mass_kg,
        "free_omega1_rad_s": result.free_omega1_rad_s,
        "gauge_noise_std_nm": [n.gauge1_std_nm, n.gauge2_std_nm],
        "attitude_noise_std_rad": n.attitude_std_rad,
        "push_rad": result.push.push_rad,
        "servo_stiffness_nm_rad": result.push.servo_stiffness_nm_rad,
        "omega1_grasp_zone_rad_s": [result.omega1_min_rad_s, result.omega1_max_rad_s],
        "nyquist_rad_s": result.nyquist_rad_s,
        "sample_period_s": est.sample_period_s,
        "recommended_cutoff_rad_s": result.recommended_cutoff_rad_s,
        "cutoff_delay_s": result.cutoff_delay_s,
        "configured_cutoff_rad_s": est.cutoff_rad_s,
        "impact_threshold_nm": result.threshold_nm,
        "configured_impact_threshold_nm": est.impact_threshold_nm,
        "smallest_force_limit_n": float(result.force_limit_n[i_lim]),
        "smallest_force_limit_at_m": float(result.points_m[i_lim]),
        "worst_point_std_m": {
            "paper": result.worst_point_std_m("paper"),
            "beaksense": result.worst_point_std_m("beaksense"),
        },
        "method": est.method,
        "free_motion_s": result.free_motion_s,
        "offset_covariance_nm2": cov,
        "residue_std_nm": result.residue_std_nm,
        "rows": [
            {
                "contact_point_m": result.points_m[i],
                "force_n": result.force_n[i],
                "force_limit_n": result.force_limit_n[i],
                "omega1_rad_s": result.omega1_rad_s[i],
                "point_std_m": {
                    "paper": result.point_std_m["paper"][i],
                    "beaksense": result.point_std_m["beaksense"][i],
                },
                "force_std_n": {
                    "paper": result.force_std_n["paper"][i],
                    "beaksense": result.force_std_n["beaksense"][i],
                },
                "point_bias_m": 0.0 if bias is None else bias[i],
            }
            for i in range(result.points_m.size)
        ],
        "config_values": result.config_values(),
        "warnings": list(result.warnings),
    }


@click.command("sweep")
@click.argument("spec_path", metavar="SPEC.toml", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "--out",
    "out_path",
    required=True,
    type=click.Path(dir_okay=False, path_type=Path),
    help="Parquet output (.parquet), one row per task (partial results in OUT.parts/ while "
    "it runs); an existing sweep output is resumed, any other file is replaced only with "
    "--force.",
)
@click.option(
    "--force",
    is_flag=True,
    help="Replace an existing --out that is not a sweep's, and run a sweep of more tasks "
    "than beaksense.worksize.MAX_SWEEP_TASKS (100000).",
)
@click.option(
    "--scheduler",
    default=None,
    help="Address of a running Dask scheduler (tcp://host:8786); default a local cluster.",
)
@click.option("--workers", type=int, default=None, help="Workers of the local cluster [1].")
@click.option("--serial", is_flag=True, help="Run in this process, without Dask.")
@click.option("--retries", default=2, show_default=True, help="Attempts after a task fails.")
@json_option("the task counts and the summary table")
def sweep_cmd(
    spec_path: Path,
    out_path: Path,
    scheduler: str | None,
    workers: int | None,
    serial: bool,
    retries: int,
    force: bool,
    as_json: bool,
) -> None:
    """FE simulator + estimator over designs × contact points × noise seeds (on Dask).

    Seeded: the rows are the same serial, on a local cluster or on a remote one. A failing
    task is retried and reported, not fatal; an interrupted sweep resumes where it stopped.
    """
    require_extras_or_exit(
        ("pyarrow", "sweep --out (Parquet)"),
        None if serial else ("distributed", "sweep on Dask (use --serial without it)"),
    )
    from beaksense.design.sweep import is_sweep_output, load_spec, run_sweep, summarise

    resumable = out_path.is_file() and out_path.suffix.lower() in (".parquet", ".pq")
    resumable = resumable and is_sweep_output(out_path)
    check_outputs_or_exit([("--out", out_path, "sweep", resumable)], [spec_path], force)
    if workers is not None and workers < 1:
        raise click.BadParameter("must be >= 1", param_hint="--workers")
    if serial and scheduler:
        raise click.UsageError("--serial and --scheduler exclude each other")
    try:
        spec = load_spec(spec_path, force=force)
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    total = spec.task_count
    with click.progressbar(length=total, label="sweep", file=sys.stderr, show_pos=True) as bar:
        state = {"done": 0}

        def progress(done: int, _total: int) -> None:
            bar.update(done - state["done"])
            state["done"] = done

        try:
            report = run_sweep(
                spec,
                out_path,
                scheduler=scheduler,
                workers=workers,
                serial=serial,
                retries=retries,
                on_result=progress,
            )
        except BeaksenseError as exc:
            raise click.ClickException(str(exc)) from exc
    summary = summarise(report.rows)
    if as_json:
        echo_json(
            {
                "out": str(out_path),
                "tasks": total,
                "ran": report.ran,
                "resumed": report.resumed,
                "retried": dict(report.retried),
                "failed": dict(report.failed),
                "rows": summary,
            }
        )
        return
    click.echo(
        f"{total} tasks: {report.ran} run, {report.resumed} resumed from an earlier run, "
        f"{len(report.retried)} retried, {len(report.failed)} failed -> {out_path}"
    )
    for key, n in report.retried.items():
        if key not in report.failed:
            click.echo(f"retried: {key} succeeded after {n} failed attempt(s)")
    for key, error in report.failed.items():
        click.echo(f"failed: {key}: {error}")
    click.echo(
        f"{'design':>12} {'x_c [mm]':>9} {'valid':>7} {'σx MC [mm]':>11} {'σx pred':>8} "
        f"{'bias x [mm]':>11} {'σF MC [mN]':>11} {'σF pred':>8}"
    )
    for s in summary:
        click.echo(
            f"{s['design']:>12} {s['contact_point_m'] * 1e3:9.1f} {s['valid']:>3}/{s['tasks']:<3} "
            f"{s['point_std_m'] * 1e3:11.4f} {s['predicted_point_std_m'] * 1e3:8.4f} "
            f"{s['point_bias_m'] * 1e3:11.4f} {s['force_std_n'] * 1e3:11.4f} "
            f"{s['predicted_force_std_n'] * 1e3:8.4f}"
        )


@click.command("optimise")
@CONFIG_OPTION
@click.option("--noise", default="typical", show_default=True, help=_NOISE_HELP)
@click.option(
    "--band-mm",
    default=None,
    help="Grasp band LO,HI [mm] the design must cover (default: the config's [x2, L] "
    "within grasp_zone_tolerance_m, the contacts it can measure).",
)
@click.option(
    "--max-mass-g",
    type=POSITIVE,
    default=None,
    help="Largest beam mass [g] (default: the config's).",
)
@click.option(
    "--min-cutoff",
    type=POSITIVE,
    default=None,
    help="Smallest acceptable cut-off ω1,min/7 [rad/s] (default: the config's cutoff_rad_s).",
)
@click.option(
    "--push-deg",
    type=finite(0.0, 90.0, min_open=True),
    default=10.0,
    show_default=True,
    help="Motor push [°], in (0, 90].",
)
@click.option(
    "--servo-stiffness", default=0.6, show_default=True, help="Servo stiffness k_s [N·m/rad]."
)
@click.option(
    "--max-force-n",
    type=POSITIVE,
    default=None,
    help="Largest expected force for the deflection limit [N] (default: the push force).",
)
@click.option(
    "--materials",
    default=None,
    help="Comma-separated material keys (peek, cfrp, gfrp, steel, niti; default all).",
)
@click.option(
    "--free-motion-s",
    type=POSITIVE,
    default=1.0,
    show_default=True,
    help="Free motion before a grasp [s], > 0, for the auto-zero's offsets (as for `design`).",
)
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Write optimise.txt, pareto.png, pareto.csv and best.toml into this directory.",
)
@json_option("the designs, the best one and the constraints")
def optimise_cmd(
    config_path: Path | None,
    noise: str,
    band_mm: str | None,
    max_mass_g: float | None,
    min_cutoff: float | None,
    push_deg: float,
    servo_stiffness: float,
    max_force_n: float | None,
    materials: str | None,
    free_motion_s: float,
    out_dir: Path | None,
    as_json: bool,
) -> None:
    """Choose x2, diameter, length and material minimising the worst predicted total error
    √(bias² + σ²) of x_c over a grasp band, under mass, frequency (Nyquist, cut-off) and
    deflection limits.

    σ is `beaksense design`'s 1σ, the bias the configured statics' systematic error. The
    gauges' strain noise is kept: the noise model (in N·m on the --config rod) is scaled by
    E·Z of each candidate section.
    """
    refuse_stdout("--out", out_dir, "a directory")
    require_extras_or_exit(
        None if out_dir is None else ("matplotlib", "optimise --out (pareto.png)")
    )
    from beaksense.design.accuracy import NoiseLevels, PushForce
    from beaksense.design.optimise import optimise_design

    cfg = _load(config_path)
    _check_free_motion(cfg, free_motion_s)
    # default: the contacts the configured rod can measure, its zone within the tolerance
    tol = cfg.estimator.grasp_zone_tolerance_m
    band = _band(band_mm, "--band-mm") or (cfg.gauges.x2_m + tol, cfg.length_m - tol)
    mass = cfg.beam.mass if max_mass_g is None else max_mass_g * 1e-3
    names = None if materials is None else tuple(m.strip().lower() for m in materials.split(","))
    try:
        result = optimise_design(
            cfg,
            NoiseLevels.from_sensor_model(_noise(noise)),
            band,
            max_mass_kg=mass * (1 + 1e-9),
            min_cutoff_rad_s=min_cutoff,
            push=PushForce(math.radians(push_deg), servo_stiffness),
            max_force_n=max_force_n,
            materials=names,
            free_motion_s=free_motion_s,
        )
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    text = result.format()
    echo = echo_info(as_json)
    if as_json:
        echo_json(optimise_json(result, cfg))
    else:
        click.echo(text)
        if result.best is not None:
            click.echo("\n" + result.best.config_toml(cfg))
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / "optimise.txt").write_text(text + "\n", encoding="utf-8")
        result.figure().savefig(out_dir / "pareto.png", dpi=110)
        rows = [
            "material,diameter_m,length_m,x2_m,mass_kg,worst_total_error_m,"
            "worst_point_std_m,worst_bias_m"
        ]
        rows += [
            f"{k.material},{k.diameter_m:.6g},{k.length_m:.6g},{k.x2_m:.6g},{k.mass_kg:.6g},"
            f"{k.worst_total_error_m:.6g},{k.worst_point_std_m:.6g},{k.worst_bias_m:.6g}"
            for k in result.pareto
        ]
        (out_dir / "pareto.csv").write_text("\n".join(rows) + "\n", encoding="utf-8")
        if result.best is not None:
            (out_dir / "best.toml").write_text(result.best.config_toml(cfg) + "\n", "utf-8")
        echo(f"wrote optimise.txt, pareto.png, pareto.csv, best.toml into {out_dir}")


def optimise_json(result: Any, cfg: SensorConfig) -> dict[str, Any]:
    """``optimise --json``: the rows of the text (every design in SI units), the Pareto
    front and the best design's configuration TOML."""

    def design(k: Any) -> dict[str, Any] | None:
        return None if k is None else asdict(k)

    return {
        "band_m": list(result.band_m),
        "tried": result.tried,
        "feasible": len(result.candidates),
        "constraints": result.constraints,
        "best_by_material": {m: design(k) for m, k in result.best_by_material.items()},
        "reference": design(result.reference),
        "best": design(result.best),
        "best_ratio_to_reference": None
        if result.best is None
        else result.best.worst_total_error_m / result.reference.worst_total_error_m,
        "best_config_toml": None if result.best is None else result.best.config_toml(cfg),
        "pareto": [design(k) for k in result.pareto],
    }
