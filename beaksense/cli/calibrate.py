"""Calibration: ``calibrate-gauges``, ``rezero``, ``calibrate-threshold``.

Each prints the new config values, or writes them into a sensor config with ``--write``.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path
from typing import Any

import click

from beaksense.cli.options import (
    CALIBRATION_CONFIG_HELP,
    check_outputs_or_exit,
    common_config_or_exit,
    config_option,
    echo_info,
    echo_json,
    finite,
    json_option,
    load_config_or_exit,
    load_user_config_or_exit,
    topic_option,
)
from beaksense.config import SensorConfig, load_config
from beaksense.errors import BeaksenseError

_CONFIG = config_option(CALIBRATION_CONFIG_HELP)
_RECORDING_CONFIG = config_option(
    "Sensor configuration TOML (default: the one the recording carries, else the paper's "
    "prototype); its sensor keys must agree with the recording's (see --force)."
)
_FORCE = click.option(
    "--force",
    is_flag=True,
    help="Use --config even where it disagrees with the configuration the recording "
    "carries (a warning, not an error).",
)
_load = load_config_or_exit

_WRITE = click.option(
    "--write",
    "write_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write the result into this sensor config .toml (other lines kept; created if "
    "missing; replaced atomically).",
)


@click.command("calibrate-gauges")
@click.argument("table", type=click.Path(dir_okay=False, path_type=Path))
@_CONFIG
@_WRITE
@json_option("the fits and the config values")
def calibrate_gauges_cmd(
    table: Path, config_path: Path | None, write_path: Path | None, as_json: bool
) -> None:
    """Gauge gains and offsets from known masses hung on the beam (TABLE: CSV of
    position_m,mass_kg,gauge1_raw,gauge2_raw)."""
    from beaksense.calibration import calibrate_gauges, read_calibration_table

    _check_write(write_path, [table])
    cfg = _load(config_path)
    try:
        data = read_calibration_table(table)
        fits = calibrate_gauges(cfg, data)
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    from beaksense.calibration import moment_per_kg

    x_mean = float(data["position_m"].mean())
    per_kg = [moment_per_kg(cfg, x_mean, x) for x in (cfg.gauges.x1_m, cfg.gauges.x2_m)]
    echo = echo_info(as_json)
    echo(
        f"# {table}: {data['mass_kg'].size} readings; the beam model predicts "
        f"{per_kg[0]:.3g} and {per_kg[1]:.3g} N·m per kg at gauges 1 and 2 for a load at "
        f"the mean position {x_mean:.3g} m"
    )
    values: dict[str, float] = {}
    gauges: list[dict[str, Any]] = []
    for i, fit in enumerate(fits, 1):
        gauges.append(
            {
                "gauge": i,
                "gain_nm_per_unit": fit.gain_nm_per_unit,
                "gain_stderr_nm_per_unit": fit.gain_stderr_nm_per_unit,
                "offset_units": fit.offset_units,
                "offset_stderr_units": fit.offset_stderr_units,
                "r_squared": fit.r_squared,
                "rms_residual_nm": fit.rms_residual_nm,
                "rms_residual_fraction_of_range": fit.rms_residual_nm / fit.moment_range_nm,
                "max_abs_residual_units": float(abs(fit.residuals_units).max()),
                "warnings": list(fit.warnings),
            }
        )
        echo(
            f"gauge {i}: gain = {fit.gain_nm_per_unit:.6g} ± {fit.gain_stderr_nm_per_unit:.2g} "
            f"N·m/unit, offset = {fit.offset_units:.6g} ± {fit.offset_stderr_units:.2g} units, "
            f"R² = {fit.r_squared:.6f}, RMS residual = {fit.rms_residual_nm:.3g} N·m "
            f"({fit.rms_residual_nm / fit.moment_range_nm:.3%} of the range), "
            f"max |residual| = {abs(fit.residuals_units).max():.3g} units"
        )
        for w in fit.warnings:
            click.echo(f"warning: {w}", err=True)
        values[f"gauge{i}_gain_nm_per_unit"] = fit.gain_nm_per_unit
        values[f"gauge{i}_offset_units"] = fit.offset_units
    _write_back(write_path, "calibration", values, as_json)
    if as_json:
        echo_json(
            {
                "table": str(table),
                "readings": int(data["mass_kg"].size),
                "mean_position_m": x_mean,
                "model_moment_per_kg_nm": per_kg,
                "gauges": gauges,
                "calibration": values,
                "written_to": None if write_path is None else str(write_path),
            }
        )


def _check_write(write_path: Path | None, inputs: list[Path] | tuple[Path, ...]) -> None:
    """The ``--write`` file: a .toml that is none of the inputs (it may exist) and not the
    sidecar of a recording (see :func:`beaksense.io.output.check_outputs`)."""
    check_outputs_or_exit([("--write", write_path, "config", True)], list(inputs))


def _write_back(
    write_path: Path | None, section: str, values: dict[str, float], as_json: bool = False
) -> None:
    """Print the values (``as_json``: nothing, the JSON document carries them) or write
    them into ``write_path`` (``as_json``: the note on stderr)."""
    from beaksense.calibration import update_config_file

    if write_path is None:
        if not as_json:
            for k, v in values.items():
                click.echo(f"{k} = {v!r}   # [{section}]")
        return
    try:
        update_config_file(write_path, section, values)
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    click.echo(f"wrote {', '.join(values)} into [{section}] of {write_path}", err=as_json)


def _check_gains(write_path: Path | None, cfg: Any) -> None:
    """Refuse ``--write`` into a config whose gauge gains differ from ``cfg``'s: offsets
    computed with one pair of gains are wrong with another."""
    if write_path is None:
        return

    try:
        with warnings.catch_warnings():  # only its gains matter here
            warnings.simplefilter("ignore")
            target = load_config(write_path) if write_path.exists() else SensorConfig()
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    mine, theirs = cfg.calibration, target.calibration
    names = ("gauge1_gain_nm_per_unit", "gauge2_gain_nm_per_unit")
    if not all(math.isclose(getattr(mine, n), getattr(theirs, n), rel_tol=1e-12) for n in names):
        file_gains = ", ".join(repr(getattr(theirs, n)) for n in names)
        used_gains = ", ".join(repr(getattr(mine, n)) for n in names)
        raise click.ClickException(
            f"--write {write_path}: its gauge gains ({file_gains} N·m/unit) differ from the "
            f"ones the offsets are computed with ({used_gains} N·m/unit, {cfg.source}); "
            "the offsets would not fit them: set the same gains in the file first, or write "
            "into the configuration that has them"
        )


@click.command("rezero")
@click.argument("rest", type=click.Path(dir_okay=False, path_type=Path))
@_RECORDING_CONFIG
@_FORCE
@_WRITE
@json_option("the new offsets")
def rezero_cmd(
    rest: Path, config_path: Path | None, force: bool, write_path: Path | None, as_json: bool
) -> None:
    """Re-zero the gauge offsets from a short free-motion rest (raw CSV), keeping the gains.

    The gains are those of the configuration the recording carries (checked against
    --config, if given); --write refuses a file whose gains differ from them.
    """
    from beaksense.calibration import rezero_from_file

    _check_write(write_path, [rest])  # --write may be the --config it updates
    cfg = common_config_or_exit([rest], load_user_config_or_exit(config_path), force)
    _check_gains(write_path, cfg)
    try:
        r = rezero_from_file(cfg, rest)
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    cal = cfg.calibration
    click.echo(
        err=as_json,
        message=f"# {rest}: {r.samples} rest samples at θu = {r.theta_u_rad:.4f} rad; offsets "
        f"{cal.gauge1_offset_units:.6g} -> {r.gauge1_offset_units:.6g}, "
        f"{cal.gauge2_offset_units:.6g} -> {r.gauge2_offset_units:.6g} units",
    )
    for w in r.warnings:
        click.echo(f"warning: {w}", err=True)
    values = {
        "gauge1_offset_units": r.gauge1_offset_units,
        "gauge2_offset_units": r.gauge2_offset_units,
    }
    _write_back(write_path, "calibration", values, as_json)
    if as_json:
        echo_json(
            {
                "rest": str(rest),
                "samples": r.samples,
                "theta_u_rad": r.theta_u_rad,
                "previous": {
                    "gauge1_offset_units": cal.gauge1_offset_units,
                    "gauge2_offset_units": cal.gauge2_offset_units,
                },
                "calibration": values,
                "warnings": list(r.warnings),
                "written_to": None if write_path is None else str(write_path),
            }
        )


@click.command("calibrate-threshold")
@click.argument("files", nargs=-1, required=True, type=click.Path(path_type=Path))  # dir: a bag
@_RECORDING_CONFIG
@_FORCE
@click.option(
    "--margin",
    type=finite(0.0, 100.0),
    default=0.5,
    show_default=True,
    help="Safety margin on the max residue, in [0, 100] (0.5: +50 %).",
)
@_WRITE
@topic_option
@json_option("the residue per file and the threshold")
def threshold_cmd(
    files: tuple[Path, ...],
    config_path: Path | None,
    force: bool,
    margin: float,
    write_path: Path | None,
    topic: str | None,
    as_json: bool,
) -> None:
    """Impact threshold γ from free-motion recordings, any format: max |Γ1 − Γ1^p| + 50 %.

    The paper's rule (IV-A). Prints ``impact_threshold_nm``, or writes it into the
    ``[estimator]`` section of a config file with ``--write``. A recording whose residue
    shows a contact (a step that stays) is refused, naming the time. The recordings are
    read with the configuration they carry (checked against --config, if given); files
    that carry different configurations are refused.
    """
    from beaksense.calibration import threshold_from_files

    _check_write(write_path, files)  # --write may be the --config it updates
    cfg = common_config_or_exit(files, load_user_config_or_exit(config_path), force)
    try:
        gamma, rows = threshold_from_files(cfg, files, margin, topic)
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    for src, n, worst in rows:
        click.echo(f"{src}: {n} samples, max |residue| = {worst:.6g} N·m", err=as_json)
    _write_back(write_path, "estimator", {"impact_threshold_nm": gamma}, as_json)
    if as_json:
        echo_json(
            {
                "files": [
                    {"path": str(src), "samples": n, "max_abs_residue_nm": worst}
                    for src, n, worst in rows
                ],
                "margin": margin,
                "impact_threshold_nm": gamma,
                "written_to": None if write_path is None else str(write_path),
            }
        )
