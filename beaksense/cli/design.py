"""Designing a sensor: ``design``, ``optimise``, ``sweep``.

Examples::

    beaksense design --noise typical --out design-out
    beaksense design --config my-rod.toml --noise typical --write
    beaksense optimise --band-mm 90,300 --max-mass-g 6 --out opt
    beaksense sweep sweep.toml --out results.parquet --workers 2
"""

from __future__ import annotations

import math
from pathlib import Path

import click

from beaksense.cli.options import config_option, load_config_or_exit
from beaksense.errors import BeaksenseError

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
    type=float,
    default=None,
    help="The nearest contact point the application expects [mm] (warns if x2 is beyond).",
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
def design_cmd(
    config_path: Path | None,
    noise: str,
    push_deg: float,
    servo_stiffness: float,
    nearest_contact_mm: float | None,
    no_threshold: bool,
    out_dir: Path | None,
    write: bool,
) -> None:
    """Predicted accuracy, frequencies vs sampling, cut-off, threshold and limits of a design.

    The 1σ contact-point and force errors come from first-order propagation of the noise
    model through the estimator's equations (paper eqs. 10–12) with its averaging.
    """
    from beaksense.design.accuracy import PushForce
    from beaksense.design.assessment import assess_design

    if write and config_path is None:
        raise click.UsageError("--write needs --config FILE (the file to write into)")
    cfg = _load(config_path)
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
        file=click.get_text_stream("stderr"),
    ) as bar:
        result = assess_design(
            cfg,
            sensors,
            noise_label=noise,
            push=push,
            nearest_contact_m=nearest,
            threshold=not no_threshold,
            on_step=lambda: bar.update(1),
        )
    text = result.format()
    click.echo(text)
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / "design.txt").write_text(text + "\n", encoding="utf-8")
        result.figure().savefig(out_dir / "design.png", dpi=110)
        click.echo(f"wrote {out_dir / 'design.txt'} and {out_dir / 'design.png'}")
    if write:
        from beaksense.config_edit import set_config_values

        values = result.config_values()
        try:
            set_config_values(config_path, values)  # type: ignore[arg-type]
        except BeaksenseError as exc:
            raise click.ClickException(str(exc)) from exc
        pairs = ", ".join(f"{k} = {v:g}" for k, v in values["estimator"].items())
        click.echo(f"wrote {pairs} into [estimator] of {config_path}")
