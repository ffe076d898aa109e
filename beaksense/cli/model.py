"""The sensor configuration and the beam model: ``config show``, ``frequencies``."""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

import click

from beaksense.cli.options import (
    POSITIVE,
    check_outputs_or_exit,
    config_option,
    echo_json,
    json_option,
    load_config_or_exit,
)
from beaksense.config import SECTIONS, config_template, derived_quantities, format_config
from beaksense.errors import BeaksenseError

CONFIG_OPTION = config_option()
_load = load_config_or_exit


@click.group("config")
def config_group() -> None:
    """Sensor configuration files."""


@config_group.command("show")
@click.argument("file", required=False, type=click.Path(dir_okay=False, path_type=Path))
@json_option("the configuration and the derived quantities")
def config_show(file: Path | None, as_json: bool) -> None:
    """Print the resolved configuration of FILE (or the prototype) with derived quantities."""

    cfg = _load(file)
    if as_json:
        echo_json(config_json(cfg))
        return
    click.echo(format_config(cfg))


def config_json(cfg: object) -> dict[str, object]:
    """``config show --json``: every section's keys (their names carry their units), and
    the derived quantities with their units."""

    doc: dict[str, object] = {"source": str(cfg.source)}  # type: ignore[attr-defined]
    for section in SECTIONS:
        part = getattr(cfg, section)
        doc[section] = {
            f.name: getattr(part, f.name) for f in fields(part) if getattr(part, f.name) is not None
        }
    doc["derived"] = [
        {"name": name, "value": value, "unit": unit}
        for name, value, unit in derived_quantities(cfg)  # type: ignore[arg-type]
    ]
    return doc


@config_group.command("init")
@click.argument("file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--force", is_flag=True, help="Overwrite FILE if it exists.")
def config_init(file: Path, force: bool) -> None:
    """Write a commented configuration template to FILE (every key, unit and default)."""
    from beaksense.io.output import atomic_write_text  # start-up: kept out of --help

    check_outputs_or_exit([("FILE", file, "config")], [], force)  # a .toml, not a sidecar
    try:
        atomic_write_text(file, config_template())
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    click.echo(f"configuration template written to {file}")


@click.command()
@CONFIG_OPTION
@click.option(
    "--points",
    type=click.IntRange(2, 10_000),
    default=15,
    show_default=True,
    help="Number of λ values in the table, in [2, 10000].",
)
@click.option(
    "--factor",
    type=POSITIVE,
    default=7.0,
    show_default=True,
    help="ω1,min / ωc ratio for the cut-off, > 0.",
)
@json_option("the table and the cut-off")
def frequencies(config_path: Path | None, points: int, factor: float, as_json: bool) -> None:
    """Contact-mode frequencies ω1..ω3 over λ = x_c/L and the recommended low-pass cut-off."""
    import numpy as np

    from beaksense.model.modes import (
        contact_frequency_table,
        first_mode_range,
        free_cantilever_frequencies,
    )

    cfg = _load(config_path)
    L = cfg.length_m
    x2 = cfg.gauges.x2_m
    ratios = np.linspace(x2 / L, 1.0, points)
    table = contact_frequency_table(cfg, ratios, 3)
    free = free_cantilever_frequencies(cfg, 3)
    lo, hi, lam_hi = first_mode_range(cfg, 0.3, 1.0)
    glo, ghi, _ = first_mode_range(cfg, x2 / L, 1.0)
    from beaksense.design.assessment import aliasing_warning

    warning = aliasing_warning(cfg)
    if as_json:
        echo_json(
            {
                "source": str(cfg.source),
                "rows": [
                    {
                        "lambda": r,
                        "contact_point_m": r * L,
                        "omega_rad_s": [row[0], row[1], row[2]],
                    }
                    for r, row in zip(ratios, table, strict=True)
                ],
                "free_cantilever_omega_rad_s": [free[0], free[1], free[2]],
                "omega1_range_lambda_0_3_to_1_rad_s": [lo, hi],
                "omega1_max_lambda": lam_hi,
                "grasp_zone_m": [x2, L],
                "omega1_range_grasp_zone_rad_s": [glo, ghi],
                "factor": factor,
                "recommended_cutoff_rad_s": glo / factor,
                "configured_cutoff_rad_s": cfg.estimator.cutoff_rad_s,
                "warnings": [warning] if warning else [],
            }
        )
    else:
        click.echo(f"# contact-mode natural frequencies, beam pinned at x_c ({cfg.source})")
        click.echo(
            f"{'lambda':>8} {'x_c [mm]':>9} {'w1 [rad/s]':>11} {'w2 [rad/s]':>11} "
            f"{'w3 [rad/s]':>11}"
        )
        for r, row in zip(ratios, table, strict=True):
            click.echo(f"{r:8.4f} {r * L * 1e3:9.2f} {row[0]:11.2f} {row[1]:11.2f} {row[2]:11.2f}")
        click.echo(f"free cantilever: w1..w3 = {free[0]:.2f}, {free[1]:.2f}, {free[2]:.2f} rad/s")
        click.echo(
            f"w1 over lambda in [0.3, 1]: [{lo:.1f}, {hi:.1f}] rad/s (max at lambda = {lam_hi:.4f})"
        )
        click.echo(
            f"w1 over the grasp zone [x2, L] = [{x2 * 1e3:.2f}, {L * 1e3:.1f}] mm: "
            f"[{glo:.1f}, {ghi:.1f}] rad/s"
        )
        click.echo(
            f"recommended low-pass cut-off: w1,min / {factor:g} = {glo / factor:.2f} rad/s "
            f"(configured: {cfg.estimator.cutoff_rad_s:g} rad/s)"
        )
    if warning:
        click.echo(f"warning: {warning}", err=True)
