"""An emulated sensor board: ``emulate`` (a pseudo-terminal that plays a grasp at real
speed, with faults, or the closed-loop FE board)."""

from __future__ import annotations

from pathlib import Path

import click

from beaksense.cli.options import (
    CALIBRATION_CONFIG_HELP,
    POSITIVE,
    SEED,
    check_outputs_or_exit,
    config_option,
    finite,
    force_option,
    load_config_or_exit,
    require_extras_or_exit,
    topic_option,
    view_needs,
)
from beaksense.cli.views import view_options, view_sinks
from beaksense.errors import BeaksenseError

_CONFIG = config_option(CALIBRATION_CONFIG_HELP)

_load = load_config_or_exit


@click.command("emulate")
@click.option(
    "--pty",
    "link",
    required=True,
    type=click.Path(path_type=Path),
    help="Path of the symlink to the emulated device's pty (the reader opens it).",
)
@click.option(
    "--log",
    "log_path",
    type=click.Path(path_type=Path),  # a directory: a rosbag2 bag
    default=None,
    help="Play this recording (any format, a rosbag2 directory too); default: a synthetic grasp.",
)
@topic_option
@_CONFIG
@click.option(
    "--contact-mm",
    type=POSITIVE,
    default=240.0,
    show_default=True,
    help="Synthetic grasp x_c [mm], in the grasp zone (--model fe: where the object is).",
)
@click.option(
    "--noise-nm",
    type=finite(0.0, 1.0),
    default=2e-4,
    show_default=True,
    help="Synthetic gauge noise [N·m], in [0, 1].",
)
@click.option(
    "--speed",
    type=finite(0.0, 1000.0, min_open=True),
    default=1.0,
    show_default=True,
    help="Playback speed (1 = real time), in (0, 1000].",
)
@click.option(
    "--faults",
    default="",
    help="Comma-separated faults to inject once each, or 'all' "
    "(garbage, partial, overlong, field_count, non_numeric, checksum, duplicate, "
    "out_of_order, bad_time, gap, reset, disconnect). --model fe: lost_commands, "
    "late_commands, duplicated_commands, reordered_commands, stall, reset, watchdog, "
    "invalid_estimates, saturation, wild_sample, object_removed, object_moved, each as "
    "KIND[@SECONDS|@approach|@impact|@hold][:LENGTH_S] (default at 1.5 s).",
)
@click.option(
    "--seed", type=SEED, default=0, show_default=True, help="Seed of the fault placement (>= 0)."
)
@click.option("--adc", is_flag=True, help="Round gauge readings to integer counts.")
@click.option(
    "--connect-timeout",
    type=POSITIVE,
    default=30.0,
    show_default=True,
    help="Wait for a reader [s], > 0.",
)
@click.option(
    "--report",
    "report_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write what was sent (counts, and every good sample) as JSON (.json).",
)
@click.option(
    "--model",
    type=click.Choice(["playback", "fe"]),
    default="playback",
    show_default=True,
    help="playback: play a recording; fe: run the FE beak in real time as a board that "
    "takes motor command lines (closed loop with `live --control force`).",
)
@click.option(
    "--duration",
    type=finite(0.0, 3600.0, min_open=True),
    default=4.0,
    show_default=True,
    help="--model fe: simulated (= real) time [s], in (0, 3600].",
)
@click.option(
    "--servo",
    type=click.Choice(["config", "compliant", "rigid"]),
    default="config",
    show_default=True,
    help="--model fe: servo model (config: the one the configuration describes, rigid for "
    "[estimator] servo_compliance_rad_per_nm = 0, else k_s = 1/c; compliant: k_s = 0.6 "
    "N·m/rad).",
)
@click.option(
    "--object-stiffness",
    type=POSITIVE,
    default=None,
    help="--model fe: the object is a spring-damper of this stiffness [N/m] (default: rigid).",
)
@click.option(
    "--noise",
    type=click.Choice(["off", "typical"]),
    default="typical",
    show_default=True,
    help="--model fe: sensor noise preset.",
)
@click.option(
    "--protocol",
    "protocol_version",
    type=click.IntRange(1, 3),
    default=3,
    show_default=True,
    help="Line protocol version: 3 (CRC-32), 2 (CRC-16) or 1 (XOR checksum), as older boards send.",
)
@click.option(
    "--seq-bits",
    type=click.IntRange(8, 64),
    default=32,
    show_default=True,
    help="Width of the board's seq counter [bits], in [8, 64]: it wraps to 0 after "
    "2^bits - 1 (declared in its header line).",
)
@force_option
@view_options
def emulate_cmd(
    link: Path,
    log_path: Path | None,
    topic: str | None,
    config_path: Path | None,
    contact_mm: float,
    noise_nm: float,
    speed: float,
    faults: str,
    seed: int,
    adc: bool,
    connect_timeout: float,
    report_path: Path | None,
    foxglove_port: int | None,
    foxglove_host: str,
    plot_live: bool,
    model: str,
    duration: float,
    servo: str,
    object_stiffness: float | None,
    noise: str,
    protocol_version: int,
    seq_bits: int,
    force: bool,
) -> None:
    """Emulate the sensor board on a pseudo-terminal, playing a grasp at real speed.

    The --pty path must not exist, or be a link to a pseudo-terminal (left by an earlier
    run); anything else there is refused, never replaced.

    With --foxglove or --plot-live, the samples sent also run through the pipeline here
    and are shown as they go out.

    With --model fe the board is the FE beak in real time, with an object at --contact-mm,
    and it takes motor command lines; --faults then takes lost_commands, stall and reset,
    each as KIND or KIND@SECONDS (default at 1.5 s).
    """
    import json  # start-up: kept out of --help

    from beaksense.io.emulator import FAULT_KINDS, board_samples, check_pty_link, emulate

    check_outputs_or_exit([("--report", report_path, "json")], [log_path, config_path], force)
    require_extras_or_exit(*view_needs(foxglove_port, plot_live))
    try:
        check_pty_link(link)
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    if model == "fe":
        _emulate_fe(
            config_path,
            link,
            contact_mm,
            duration,
            servo,
            noise,
            faults,
            seed,
            connect_timeout,
            report_path,
            object_stiffness,
        )
        return
    cfg = _load(config_path)
    try:
        if log_path is not None:
            from beaksense.io.formats import read_recording

            rec = read_recording(log_path, cfg, topic=topic)
        else:
            from beaksense.synthetic import synthetic_grasp

            rec = synthetic_grasp(cfg, contact_mm / 1e3, noise_nm=noise_nm, seed=seed).recording
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    kinds = list(FAULT_KINDS) if faults == "all" else [f for f in faults.split(",") if f]
    unknown = [k for k in kinds if k not in FAULT_KINDS]
    if unknown:
        raise click.BadParameter(
            f"unknown fault(s) {', '.join(unknown)} (known: {', '.join(FAULT_KINDS)}, all)",
            param_hint="--faults",
        )
    views = view_sinks(foxglove_port, foxglove_host, plot_live)
    on_sent = None
    runner = None
    if views:
        from beaksense.estimation.pipeline import StreamingPipeline
        from beaksense.runner import Runner

        runner = Runner(StreamingPipeline(cfg), views)
        cols = board_samples(cfg, rec, adc)  # what the board sends, as a reader decodes it
        push = runner.push

        def on_sent(i: int) -> None:
            push((cols[0][i], cols[1][i], cols[2][i], cols[3][i], cols[4][i]))

    click.echo(f"# emulating {len(rec)} samples on {link} (waiting for a reader)")
    try:
        rep = emulate(
            cfg,
            rec,
            link,
            kinds,
            speed,
            seed,
            adc,
            connect_timeout,
            version=protocol_version,
            on_sent=on_sent,
            seq_bits=seq_bits,
        )
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    finally:
        if runner is not None:
            runner.finish()
    click.echo(
        f"# sent {rep.sent_good} good samples, injected {sum(rep.injected.values())} "
        f"fault(s): {json.dumps(rep.injected)}, {rep.expected_missing} seq number(s) missing"
    )
    if report_path is not None:
        doc = rep.to_json()
        doc["good"] = rep.good
        from beaksense.io.output import atomic_write_text  # start-up: kept out of --help

        atomic_write_text(report_path, json.dumps(doc) + "\n")


def _emulate_fe(
    cfg_path: Path | None,
    link: Path,
    contact_mm: float,
    duration: float,
    servo: str,
    noise: str,
    faults: str,
    seed: int,
    connect_timeout: float,
    report_path: Path | None,
    object_stiffness: float | None = None,
) -> None:
    """``emulate --model fe``: the closed-loop FE board."""
    import json  # start-up: kept out of --help

    from beaksense.sim.board import CONTROL_FAULT_KINDS, emulate_fe
    from beaksense.sim.closed_loop import servo_from_config, servo_mismatch
    from beaksense.sim.faults import check_kinds, parse_faults
    from beaksense.sim.sensors import NOISE_PRESETS, sensor_model_from_options
    from beaksense.sim.servo import ServoParams
    from beaksense.sim.simulator import SimulationParams
    from beaksense.sim.stepped import ObjectModel

    cfg = _load(cfg_path)
    try:
        plan = parse_faults(faults)
        check_kinds([f.kind for f in plan], CONTROL_FAULT_KINDS, "--model fe")
    except BeaksenseError as exc:
        raise click.BadParameter(str(exc), param_hint="--faults") from None
    sim_servo = servo_from_config(cfg) if servo == "config" else ServoParams(rigid=servo == "rigid")
    note = servo_mismatch(cfg, sim_servo)
    if note is not None:
        click.echo(f"warning: {note}", err=True)
    params = SimulationParams(
        servo=sim_servo,
        sensors=sensor_model_from_options({**NOISE_PRESETS[noise], "seed": seed}),
    )
    obj = ObjectModel() if object_stiffness is None else ObjectModel(object_stiffness)
    kind = (
        "rigid" if sim_servo.rigid else f"compliant (k_s = {sim_servo.stiffness_nm_rad:g} N·m/rad)"
    )
    what = "rigid" if obj.rigid else f"{obj.stiffness_n_per_m:g} N/m"
    click.echo(
        f"# FE board on {link}: object ({what}) at {contact_mm:g} mm, {kind} servo, "
        f"{noise} noise, {duration:g} s (waiting for a reader)"
    )
    try:
        rep = emulate_fe(
            cfg,
            link,
            contact_mm * 1e-3,
            duration,
            params=params,
            faults=plan,
            obj=obj,
            connect_timeout_s=connect_timeout,
        )
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    peak = max(rep.force_n) if rep.force_n else 0.0
    click.echo(
        f"# sent {rep.sent} samples, took {rep.commands_taken} command(s) "
        f"({rep.commands_late} late, {rep.reads_without_command} read(s) without one, "
        f"{rep.commands_missing} missing, "
        f"{rep.commands_dropped} dropped, "
        f"{sum(rep.commands_rejected.values())} rejected), watchdog trips "
        f"{rep.watchdog_trips}, resets {rep.resets}, stalls {rep.stalls}; true force: "
        f"peak {peak:.4f} N, final {rep.force_n[-1]:.4f} N"
    )
    if report_path is not None:
        from beaksense.io.output import atomic_write_text  # start-up: kept out of --help

        atomic_write_text(report_path, json.dumps(rep.to_json()) + "\n")
