"""Synthetic recordings: ``simulate`` (the FE simulator), ``synthesize`` (the model).

The ``control-report`` command is in :mod:`beaksense.cli.control_report` (importable from
here too).

Examples::

    beaksense simulate --contact-mm 240 --push-deg 3 --out grasp.csv
    beaksense simulate --contact-mm 150 --push-deg 10 --noise typical --out noisy.csv
    beaksense simulate --free --speed 2 --out free.csv      # for calibrate-threshold
    beaksense simulate --contact-mm 150 --push-deg 20 --beam nonlinear --out large.csv
    beaksense simulate --contact-mm 250 --push-deg 3 --engine pyelastica --out rod.csv
    beaksense estimate grasp.csv
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import click

from beaksense.cli.control_report import control_report, control_report_json
from beaksense.cli.options import (
    POSITIVE,
    SEED,
    check_outputs_or_exit,
    config_option,
    finite,
    force_option,
    format_needs,
    is_stdout,
    load_config_or_exit,
    require_extras_or_exit,
    shown,
    write_recording_or_stdout,
)
from beaksense.config import load_config
from beaksense.errors import BeaksenseError
from beaksense.worksize import MAX_SIMULATION_WORK, check_work_size

CONFIG_OPTION = config_option()
_load = load_config_or_exit


def _parse_noise(values: tuple[str, ...]) -> dict[str, Any]:
    from beaksense.sim.sensors import NOISE_PRESETS

    options: dict[str, Any] = {}
    for item in values:
        for part in item.split(","):
            part = part.strip()
            if not part:
                continue
            if "=" not in part:
                if part not in NOISE_PRESETS:
                    raise click.BadParameter(
                        f"{part!r} is neither a preset ({', '.join(NOISE_PRESETS)}) nor key=value",
                        param_hint="--noise",
                    )
                options.update(NOISE_PRESETS[part])
                continue
            key, _, raw = part.partition("=")
            raw = raw.strip()
            if raw.lower() in ("on", "true", "yes"):
                value: Any = True
            elif raw.lower() in ("off", "false", "no"):
                value = False
            else:
                try:
                    value = float(raw)
                except ValueError:
                    raise click.BadParameter(
                        f"{key.strip()}={raw!r}: not a number or on/off", param_hint="--noise"
                    ) from None
                if not math.isfinite(value):
                    raise click.BadParameter(
                        f"{key.strip()}={raw!r}: not a finite number", param_hint="--noise"
                    )
            options[key.strip()] = value
    return options


@click.command("simulate")
@click.option(
    "--contact-mm",
    type=POSITIVE,
    default=None,
    help="Contact point x_c [mm] along the beam, in the grasp zone.",
)
@click.option(
    "--push-deg",
    type=finite(0.0, 45.0),
    default=3.0,
    show_default=True,
    help="Motor push past the contact angle [deg], in [0, 45] (3: Table I with --servo rigid; "
    "10: Table II).",
)
@config_option()
@click.option(
    "--noise",
    multiple=True,
    help="Sensor imperfections: a preset (off, typical) and/or key=value pairs, e.g. "
    "gauge_noise_std_nm=2e-4,encoder=on,imu_noise_std_rad=0.003,seed=1. Default: off.",
)
@click.option(
    "--out",
    "out_path",
    required=True,
    type=click.Path(dir_okay=False, path_type=Path),
    help="Output recording (.csv log, .parquet or .mcap) with ground-truth extra columns; "
    "- writes the log CSV to standard output.",
)
@click.option(
    "--attitude-deg",
    type=finite(-90.0, 90.0),
    default=0.0,
    show_default=True,
    help="Upper-mandible attitude θu at first contact [deg], in [-90, 90] (free motion: θl).",
)
@click.option(
    "--servo",
    type=click.Choice(["compliant", "rigid", "config"]),
    default=None,
    help="Servo model (compliant: k_s = --stiffness; config: the servo the configuration "
    "describes, rigid for [estimator] servo_compliance_rad_per_nm = 0, else k_s = 1/c). "
    "Default: compliant; with --control force, config (the simulated beak is the "
    "configured one, as the controller assumes).",
)
@click.option(
    "--stiffness",
    type=POSITIVE,
    default=None,
    help="Servo output stiffness k_s [N·m/rad], > 0 (default 0.6, the prototype's).",
)
@click.option(
    "--elements",
    type=click.IntRange(4, 2000),
    default=None,
    help="Finite elements, in [4, 2000] (default 120; 40 with --engine pyelastica).",
)
@click.option(
    "--step-ms",
    type=finite(1e-3, 100.0),
    default=None,
    help="Largest internal step [ms], in [0.001, 100] (default: chosen for a 0.5 % period error).",
)
@click.option(
    "--speed",
    type=finite(0.01, 100.0),
    default=1.0,
    show_default=True,
    help="Closing rate at impact / cruise rate of a free move [rad/s], in [0.01, 100].",
)
@click.option(
    "--open-deg",
    type=finite(0.0, 90.0),
    default=30.0,
    show_default=True,
    help="Initial opening angle [deg], in [0, 90].",
)
@click.option(
    "--contact-angle-deg",
    type=finite(0.0, 90.0),
    default=10.0,
    show_default=True,
    help="Opening angle at which the beam touches the object [deg], in [0, 90].",
)
@click.option(
    "--hold-s",
    type=finite(0.0, 3600.0),
    default=2.0,
    show_default=True,
    help="Hold after the push (grasp) or the move (free) [s], in [0, 3600].",
)
@click.option(
    "--kernel",
    type=click.Choice(["auto", "python", "compiled"]),
    default="auto",
    show_default=True,
    help="Step kernel: compiled (numba, the [fast] extra), python, or auto: compiled when "
    "numba is installed and the run is long enough to repay numba's start-up (~0.5 s).",
)
@click.option(
    "--beam",
    type=click.Choice(["linear", "nonlinear"]),
    default="linear",
    show_default=True,
    help="Beam model: linear FE (small deflection) or nonlinear (geometrically exact, "
    "finite rotations; the contact slides along the beam).",
)
@click.option(
    "--contact",
    "contact_mode",
    type=click.Choice(["slide", "stick"]),
    default="slide",
    show_default=True,
    help="Nonlinear beam: frictionless sliding contact or a sticking material point.",
)
@click.option(
    "--engine",
    type=click.Choice(["beaksense", "pyelastica"]),
    default="beaksense",
    show_default=True,
    help="Simulator: the project's FE beams (--beam) or PyElastica's Cosserat rod, an "
    "independent simulator (the [elastica] extra; a few s of CPU per simulated second).",
)
@click.option(
    "--object-stiffness",
    type=finite(1.0, 1e9),
    default=None,
    help="--engine pyelastica: the object's contact stiffness [N/m], in [1, 1e9] (default "
    "1e5: rigid; hundreds of N/m: a soft object).",
)
@click.option(
    "--object-frame",
    type=click.Choice(["world", "body"]),
    default="world",
    show_default=True,
    help="--engine pyelastica: the object is fixed in the world or held by the lower "
    "mandible (it moves with a pitching body).",
)
@click.option(
    "--pitch-deg",
    type=finite(0.0, 30.0),
    default=0.0,
    show_default=True,
    help="--engine pyelastica: the body pitches sinusoidally with this amplitude [deg], in "
    "[0, 30] (a flapping robot).",
)
@click.option(
    "--pitch-hz",
    type=finite(0.0, 100.0),
    default=4.5,
    show_default=True,
    help="--engine pyelastica: frequency of the body's pitching [Hz], in [0, 100].",
)
@click.option(
    "--pivot-mm",
    type=finite(0.0, 1000.0),
    default=0.0,
    show_default=True,
    help="--engine pyelastica: the body pitches about a point this far behind the hub "
    "axis [mm], in [0, 1000] (so the hub also moves).",
)
@click.option("--free", is_flag=True, help="Free motion (no object), for calibrate-threshold.")
@click.option(
    "--to-deg",
    type=finite(0.0, 90.0),
    default=0.0,
    show_default=True,
    help="Free motion: final opening angle [deg], in [0, 90].",
)
@force_option
@click.option(
    "--control",
    type=click.Choice(["force"]),
    default=None,
    help="Closed loop: the grasp controller approaches, regulates the estimated contact "
    "force to --force-n and holds (docs/control.md); --hold-s is the time after the approach.",
)
@click.option(
    "--force-n",
    type=POSITIVE,
    default=None,
    help="--control force: setpoint F_ref [N], > 0 (default [control] force_n).",
)
def simulate_cmd(
    contact_mm: float | None,
    push_deg: float,
    config_path: Path | None,
    noise: tuple[str, ...],
    out_path: Path,
    attitude_deg: float,
    servo: str | None,
    stiffness: float | None,
    elements: int,
    step_ms: float | None,
    speed: float,
    open_deg: float,
    contact_angle_deg: float,
    hold_s: float,
    kernel: str,
    beam: str,
    contact_mode: str,
    engine: str,
    object_stiffness: float | None,
    object_frame: str,
    pitch_deg: float,
    pitch_hz: float,
    pivot_mm: float,
    free: bool,
    to_deg: float,
    force: bool,
    control: str | None,
    force_n: float | None,
) -> None:
    """Simulate a grasp (or a free motion) of the beak and write the log.

    The log has the columns of docs/log-format.md, as the sensors see them, and the ground
    truth as extra columns (true_force_n, true_contact, theta_hub, …) that
    `beaksense estimate` ignores. `--engine pyelastica` runs PyElastica's Cosserat rod
    instead of the project's FE beams (docs/simulator.md), with soft objects and a
    pitching body.
    """
    check_outputs_or_exit([("--out", out_path, "recording")], [config_path], force)
    require_extras_or_exit(*format_needs(out_path, "recording", "--out"))
    pyelastica = engine == "pyelastica"
    if not pyelastica and (object_stiffness is not None or pitch_deg > 0 or pivot_mm > 0):
        raise click.UsageError(
            "--object-stiffness, --pitch-deg and --pivot-mm need --engine pyelastica"
        )
    if pyelastica and (control is not None or beam != "linear" or contact_mode != "slide"):
        raise click.UsageError(
            "--engine pyelastica runs open-loop grasps and free motions of its own rod "
            "(no --control, --beam or --contact)"
        )
    if pyelastica:  # the extra, before any work
        require_extras_or_exit(("elastica", "--engine pyelastica"))
    from beaksense.sim.integrator import IntegratorParams, kernel_for_one_run
    from beaksense.sim.scenarios import GraspManoeuvre, simulate_free_motion, simulate_grasp
    from beaksense.sim.sensors import sensor_model_from_options
    from beaksense.sim.simulator import SimulationParams

    if elements is None:
        elements = 40 if pyelastica else 120
    # the simulator's work, nodes × internal steps, counted before anything is built
    travel_rad = abs(math.radians(open_deg - (to_deg if free else contact_angle_deg)))
    duration_s = 0.1 + (travel_rad + math.radians(10.0 + push_deg)) / speed + hold_s
    step_s = min(5e-4, 1e9 if step_ms is None else step_ms * 1e-3)
    work = 2 * (elements + 1) * duration_s / step_s
    try:
        check_work_size(
            f"simulate: {elements} elements × {duration_s:.4g} s in steps of at most "
            f"{step_s * 1e3:.4g} ms",
            work,
            MAX_SIMULATION_WORK,
            "node-steps",
            force,
        )
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    try:
        cfg = load_config(config_path)
        sensors = sensor_model_from_options(_parse_noise(noise))
        if kernel == "auto":
            # one run per process: the compiled kernel only where it repays numba's start-up
            kernel = kernel_for_one_run(work)
        servo_params = _servo(cfg, servo, stiffness, control is not None)
        params = SimulationParams(
            n_elements=elements,
            servo=servo_params,
            integrator=IntegratorParams(
                max_step_s=None if step_ms is None else step_ms * 1e-3, kernel=kernel
            ),
            sensors=sensors,
        )
        if control is not None:
            _closed_loop(cfg, params, contact_mm, force_n, hold_s, out_path, beam)
            return
        model = None
        if pyelastica:
            from beaksense.sim.cosserat import (
                BodyMotion,
                CosseratBeak,
                CosseratParams,
                ObjectModel,
            )

            obj = ObjectModel(frame=object_frame)
            if object_stiffness is not None:
                obj = ObjectModel(stiffness_n_per_m=object_stiffness, frame=object_frame)
            body = BodyMotion(
                pitch_amplitude_rad=math.radians(pitch_deg),
                pitch_frequency_hz=pitch_hz if pitch_deg > 0 else 0.0,
                pivot_distance_m=pivot_mm * 1e-3,
            )
            model = CosseratBeak(
                cfg, params, CosseratParams(n_elements=max(8, elements)), body=body, obj=obj
            )
        if free:
            result = simulate_free_motion(
                cfg,
                math.radians(open_deg),
                math.radians(to_deg),
                peak_rate_rad_s=speed,
                theta_l_rad=math.radians(attitude_deg),
                hold_s=hold_s,
                params=params,
                beam=beam,
                model=model,
            )
        else:
            if contact_mm is None:
                raise click.UsageError("give --contact-mm (or --free for a free motion)")
            man = GraspManoeuvre(
                open_angle_rad=math.radians(open_deg),
                contact_angle_rad=math.radians(contact_angle_deg),
                closing_rate_rad_s=speed,
                hold_s=hold_s,
            )
            result = simulate_grasp(
                cfg,
                contact_mm * 1e-3,
                math.radians(push_deg),
                attitude_rad=math.radians(attitude_deg),
                params=params,
                manoeuvre=man,
                beam=beam,
                contact=contact_mode,
                model=model,
            )
        write_recording_or_stdout(result.recording, out_path, cfg, comments=result.comments())
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    n = len(result.recording)
    piped = is_stdout(out_path)
    if free:
        click.echo(f"wrote {n} samples of free motion to {shown(out_path)}", err=piped)
    else:
        click.echo(
            f"wrote {n} samples to {shown(out_path)}: x_c = {contact_mm:.1f} mm, first contact "
            f"at {result.first_contact_time_s:.4f} s, held force {result.final_force_n:.4f} N",
            err=piped,
        )


def _servo(cfg: Any, servo: str | None, stiffness: float | None, closed_loop: bool) -> Any:
    """The simulated servo of ``--servo``/``--stiffness`` (default: compliant, 0.6 N·m/rad;
    in closed loop the configured one)."""
    from beaksense.sim.closed_loop import servo_from_config
    from beaksense.sim.servo import ServoParams

    if servo is None:
        servo = "config" if closed_loop and stiffness is None else "compliant"
    if servo == "config":
        if stiffness is not None:
            raise click.UsageError("--stiffness and --servo config: give one")
        return servo_from_config(cfg)
    k = 0.6 if stiffness is None else stiffness
    return ServoParams(rigid=servo == "rigid", stiffness_nm_rad=k)


def _closed_loop(
    cfg: Any,
    params: Any,
    contact_mm: float | None,
    force_n: float | None,
    hold_s: float,
    out_path: Path,
    beam: str = "linear",
) -> None:
    """``simulate --control force``: the FE beak (``--beam nonlinear``: the geometrically
    exact one) under the grasp force controller."""
    import numpy as np

    from beaksense.sim.closed_loop import servo_mismatch, simulate_force_control

    if contact_mm is None:
        raise click.UsageError("give --contact-mm with --control force")
    note = servo_mismatch(cfg, params.servo)
    if note is not None:
        click.echo(f"warning: {note}", err=True)
    f_ref = cfg.control.force_n if force_n is None else force_n
    if not (math.isfinite(f_ref) and 0 < f_ref < cfg.control.force_limit_n):
        raise click.BadParameter(
            f"{f_ref} N must lie in (0, [control] force_limit_n = {cfg.control.force_limit_n}) N",
            param_hint="--force-n",
        )
    from beaksense.report.control import grasp_duration_s

    # the approach (5° at the controller's approach rate for this setpoint) plus the hold
    r = simulate_force_control(
        cfg,
        contact_mm * 1e-3,
        f_ref,
        params=params,
        duration_s=grasp_duration_s(cfg, f_ref, 0.2 + hold_s),
        beam="exact" if beam == "nonlinear" else "linear",
    )
    rec = r.recording()
    end = r.t_s >= r.t_s[-1] - 0.2
    held = float(np.mean(r.force_true_n[end]))
    est = (
        float(np.nanmean(r.force_est_n[end])) if np.isfinite(r.force_est_n[end]).any() else math.nan
    )
    write_recording_or_stdout(
        rec,
        out_path,
        cfg,
        comments=[
            f"beaksense closed-loop force-control simulation ({beam} FE beak); extra columns: "
            "truth and the loop's signals",
            f"contact_point_m = {contact_mm * 1e-3!r}, force_setpoint_n = {f_ref!r}, "
            f"first_contact_time_s = {r.impact_time_s!r}",
        ],
    )
    impact = "none" if r.impact_time_s is None else f"{r.impact_time_s:.3f} s"
    if r.cap_reason:
        from beaksense.control.host import CAP_CAUSES

        click.echo(
            f"warning: setpoint {f_ref:g} N is out of reach at x_c = {contact_mm:g} mm: "
            f"regulated to {r.setpoint_cap_n:.3f} N (capped by {CAP_CAUSES[r.cap_reason]})",
            err=True,
        )
    setpoint = f"setpoint {f_ref:.3f} N" + (
        f" (capped at {r.setpoint_cap_n:.3f} N: {r.cap_reason})" if r.cap_reason else ""
    )
    click.echo(
        err=is_stdout(out_path),
        message=f"wrote {len(rec)} samples to {shown(out_path)}: x_c = {contact_mm:.1f} mm, "
        f"{setpoint}, "
        f"impact {impact}, held force (last 0.2 s) true {held:.4f} N, "
        f"estimated {est:.4f} N, peak {float(np.max(r.force_peak_n)):.4f} N"
        + (f", released: {', '.join(r.faults)}" if r.faults else ""),
    )


@click.command()
@click.option(
    "--contact-mm",
    type=POSITIVE,
    default=240.0,
    show_default=True,
    help="Contact point x_c [mm], in the grasp zone.",
)
@click.option(
    "--push-deg",
    type=finite(0.0, 45.0),
    default=3.0,
    show_default=True,
    help="Motor push past first contact [deg], in [0, 45].",
)
@click.option(
    "--theta-l-deg",
    type=finite(-90.0, 90.0),
    default=0.0,
    show_default=True,
    help="Lower-mandible attitude [deg], in [-90, 90].",
)
@click.option(
    "--noise-nm",
    type=finite(0.0, 1.0),
    default=0.0,
    show_default=True,
    help="Gauge white-noise σ [N·m], in [0, 1].",
)
@click.option("--seed", type=SEED, default=0, show_default=True, help="Noise seed (>= 0).")
@CONFIG_OPTION
@click.option(
    "--out",
    type=click.Path(dir_okay=False, path_type=Path),
    required=True,
    help="Output recording (.csv log, .parquet or .mcap); - writes the log CSV to standard output.",
)
@force_option
def synthesize(
    contact_mm: float,
    push_deg: float,
    theta_l_deg: float,
    noise_nm: float,
    seed: int,
    config_path: Path | None,
    out: Path,
    force: bool,
) -> None:
    """Write a synthetic grasp built from the model (not the FE simulator) as a log CSV."""
    from beaksense.synthetic import synthetic_grasp

    check_outputs_or_exit([("--out", out, "recording")], [config_path], force)
    require_extras_or_exit(*format_needs(out, "recording", "--out"))
    cfg = _load(config_path)
    try:
        g = synthetic_grasp(
            cfg,
            contact_mm / 1e3,
            math.radians(push_deg),
            math.radians(theta_l_deg),
            noise_nm=noise_nm,
            seed=seed,
        )
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    write_recording_or_stdout(
        g.recording,
        out,
        cfg,
        comments=[
            "synthetic grasp from the beaksense model (quasi-static eq. 8 + decaying contact mode)",
            f"true contact point {g.contact_point_m} m, final force {g.final_force_n:.6g} N, "
            f"first contact at {g.contact_time_s:.6g} s",
        ],
    )
    click.echo(f"wrote {len(g.recording)} samples to {shown(out)}", err=is_stdout(out))


__all__ = ["control_report", "control_report_json", "simulate_cmd", "synthesize"]
