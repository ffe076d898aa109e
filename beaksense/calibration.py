"""Gauge calibration: gain and offset from known masses, re-zeroing, the impact threshold.

**Known masses.** With the beam horizontal and a mass m hung at x, the bending moment at a
gauge at x_i is (the sign convention of docs/theory.md §1: weight pulls down, moments negative)::

    Γ_i = −m g (x − x_i)⁺ − ρ g (L − x_i)² / 2

and the gauge reads raw_i = Γ_i / gain_i + offset_i. For each gauge a linear least-squares
fit raw = a Γ + b over all loads gives gain = 1/a and offset = b, with residuals, R², the
RMS residual in N·m and its ratio to the moment range. A fit is flagged (``warnings``) when
R² < ``R2_WARN``, when the RMS residual exceeds ``REL_RMS_WARN`` of the moment range, or
when fewer than three distinct moments were applied.

Input table (CSV, ``#`` comments allowed): ``position_m,mass_kg,gauge1_raw,gauge2_raw``, one
row per reading (repeat rows for repeated readings; include unloaded rows with
``mass_kg = 0``).

**Re-zero.** From a short rest in free motion (motor still), Γ_i is the gravity moment
−ρ g cos θu (L − x_i)²/2, so offset_i = mean(raw_i) − Γ_i / gain_i; gains are kept.

**Threshold.** ``threshold_from_files`` applies the paper's rule (max free-motion residue +
50 %, :func:`beaksense.estimation.impact.calibrate_threshold`) over recordings in any
format.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from beaksense.config import SensorConfig
from beaksense.config_edit import set_config_values
from beaksense.errors import BeaksenseError, LogFormatError
from beaksense.estimation.impact import calibrate_threshold, free_motion_residue
from beaksense.estimation.pipeline import run_batch
from beaksense.io.formats import detect_format, read_recording
from beaksense.io.logs import capped_lines, parse_number
from beaksense.recording import Recording

R2_WARN = 0.999
REL_RMS_WARN = 0.01
CAL_COLUMNS: tuple[str, ...] = ("position_m", "mass_kg", "gauge1_raw", "gauge2_raw")


@dataclass(frozen=True)
class GaugeFit:
    """Least-squares fit of one gauge: raw = Γ / gain + offset.

    Attributes
    ----------
    gain_nm_per_unit, offset_units : float
        The calibration values.
    gain_stderr_nm_per_unit, offset_stderr_units : float
        Their standard errors (from the residual variance).
    residuals_units : ndarray
        raw − fitted raw, per reading.
    rms_residual_nm : float
        RMS residual converted to moment [N·m].
    moment_range_nm : float
        Spread of the applied moments [N·m].
    r_squared : float
    warnings : list of str
    """

    gain_nm_per_unit: float
    offset_units: float
    gain_stderr_nm_per_unit: float
    offset_stderr_units: float
    residuals_units: NDArray[np.float64]
    rms_residual_nm: float
    moment_range_nm: float
    r_squared: float
    warnings: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """True when the fit raised no warning."""
        return not self.warnings


def applied_moments(
    cfg: SensorConfig, position_m: NDArray[np.float64], mass_kg: NDArray[np.float64], x_m: float
) -> NDArray[np.float64]:
    """Γ at a gauge at ``x_m`` [N·m] for masses hung at positions (beam horizontal)."""
    g = cfg.environment.gravity_m_s2
    L = cfg.length_m
    self_weight = -0.5 * cfg.linear_density_kg_m * g * (L - x_m) ** 2
    return -mass_kg * g * np.clip(position_m - x_m, 0.0, None) + self_weight


def fit_gauge(moment_nm: NDArray[np.float64], raw: NDArray[np.float64], name: str) -> GaugeFit:
    """Fit raw = a Γ + b by least squares; gain = 1/a, offset = b."""
    moment_nm = np.asarray(moment_nm, dtype=float)
    raw = np.asarray(raw, dtype=float)
    ok = np.isfinite(moment_nm) & np.isfinite(raw)
    m, r = moment_nm[ok], raw[ok]
    distinct = np.unique(np.round(m, 12)).size
    if distinct < 2:
        raise BeaksenseError(
            f"{name}: the loads apply fewer than two distinct moments at this gauge; hang "
            "masses beyond the gauge at different points or of different weights"
        )
    A = np.column_stack([m, np.ones_like(m)])
    coef, *_ = np.linalg.lstsq(A, r, rcond=None)
    a, b = float(coef[0]), float(coef[1])
    if a == 0.0 or not math.isfinite(a):
        raise BeaksenseError(f"{name}: the readings do not change with the load (slope 0)")
    resid = r - A @ coef
    dof = max(r.size - 2, 1)
    s2 = float(resid @ resid) / dof
    cov = s2 * np.linalg.inv(A.T @ A)
    gain = 1.0 / a
    ss_tot = float(((r - r.mean()) ** 2).sum())
    r2 = 1.0 - float(resid @ resid) / ss_tot if ss_tot > 0 else 0.0
    rms_nm = math.sqrt(float(np.mean(resid**2))) * abs(gain)
    span = float(m.max() - m.min())
    warnings = []
    if distinct < 3:
        warnings.append(f"{name}: only {distinct} distinct moments; use at least three loads")
    if r2 < R2_WARN:
        warnings.append(f"{name}: poor fit, R² = {r2:.5f} < {R2_WARN}")
    if span > 0 and rms_nm > REL_RMS_WARN * span:
        warnings.append(
            f"{name}: RMS residual {rms_nm:.3g} N·m is {rms_nm / span:.1%} of the moment range"
        )
    return GaugeFit(
        gain_nm_per_unit=gain,
        offset_units=b,
        gain_stderr_nm_per_unit=math.sqrt(cov[0, 0]) / a**2,  # d(1/a) = da / a²
        offset_stderr_units=math.sqrt(cov[1, 1]),
        residuals_units=resid,
        rms_residual_nm=rms_nm,
        moment_range_nm=span,
        r_squared=r2,
        warnings=warnings,
    )


def read_calibration_table(path: str | Path) -> dict[str, NDArray[np.float64]]:
    """Read ``position_m,mass_kg,gauge1_raw,gauge2_raw`` rows (errors name line and column)."""
    p = Path(path)
    try:
        handle = p.open(newline="", encoding="utf-8")
    except FileNotFoundError as exc:
        raise LogFormatError(f"{p}: no such calibration table") from exc
    with handle:
        rows = csv.reader(capped_lines(handle, str(p)))
        header = None
        data: list[list[float]] = []
        for row in rows:
            line = rows.line_num
            if not row or row[0].lstrip().startswith("#"):
                continue
            if header is None:
                header = [h.strip() for h in row]
                missing = [c for c in CAL_COLUMNS if c not in header]
                if missing:
                    raise LogFormatError(
                        f"{p}:{line}: header lacks column(s) {', '.join(missing)} "
                        f"(expected {','.join(CAL_COLUMNS)})"
                    )
                continue
            if len(row) != len(header):
                raise LogFormatError(f"{p}:{line}: {len(row)} fields, the header has {len(header)}")
            values = []
            for name, cell in zip(header, row, strict=True):
                try:
                    values.append(parse_number(cell))
                except ValueError:
                    raise LogFormatError(
                        f"{p}:{line}: column {name!r}: {cell.strip()!r} is not a number"
                    ) from None
            mass = values[header.index("mass_kg")]
            if mass < 0:
                raise LogFormatError(f"{p}:{line}: column 'mass_kg': {mass!r} kg is negative")
            data.append(values)
    if header is None:
        raise LogFormatError(f"{p}: file is empty (expected a header {','.join(CAL_COLUMNS)})")
    if not data:
        raise LogFormatError(f"{p}: header only, no readings")
    arr = np.array(data, dtype=float)
    return {name: arr[:, header.index(name)] for name in CAL_COLUMNS}


def calibrate_gauges(
    cfg: SensorConfig, table: dict[str, NDArray[np.float64]]
) -> tuple[GaugeFit, GaugeFit]:
    """Fit both gauges from a calibration table (see the module docstring).

    Before fitting, the loads are checked against the beam model: no negative mass, loads
    on the beam (0 <= position <= L), and the largest moment they apply at each gauge
    (the predicted moment per kg times the mass) within ``[gauges] range_nm``; masses in
    grams fail this (a 50 g load read as 50 kg).

    Raises
    ------
    BeaksenseError
        A check fails; the message gives the predicted moment per kg at the gauge.
    """
    pos, mass = np.asarray(table["position_m"]), np.asarray(table["mass_kg"])
    check_loads(cfg, pos, mass)
    fits = []
    for i, x in ((1, cfg.gauges.x1_m), (2, cfg.gauges.x2_m)):
        moment = applied_moments(cfg, pos, mass, x)
        fits.append(fit_gauge(moment, np.asarray(table[f"gauge{i}_raw"]), f"gauge {i}"))
    return fits[0], fits[1]


def moment_per_kg(cfg: SensorConfig, position_m: float, x_m: float) -> float:
    """Predicted |moment| per kg hung at ``position_m`` at a gauge at ``x_m`` [N·m/kg]:
    g (position − x) beyond the gauge, 0 before it (statics of the horizontal cantilever)."""
    return cfg.environment.gravity_m_s2 * max(position_m - x_m, 0.0)


def check_loads(
    cfg: SensorConfig, position_m: NDArray[np.float64], mass_kg: NDArray[np.float64]
) -> None:
    """Refuse loads the beam model says are impossible (see :func:`calibrate_gauges`)."""
    if (mass_kg < 0).any():
        i = int(np.flatnonzero(mass_kg < 0)[0])
        raise BeaksenseError(f"calibration row {i + 1}: mass_kg = {mass_kg[i]!r} is negative")
    L = cfg.length_m
    off = (position_m < 0) | (position_m > L)
    if off.any():
        i = int(np.flatnonzero(off)[0])
        raise BeaksenseError(
            f"calibration row {i + 1}: position_m = {position_m[i]!r} is off the beam "
            f"[0, {L:g}] m (positions are in metres from the clamp)"
        )
    r = cfg.gauges.range_nm
    for k, x in ((1, cfg.gauges.x1_m), (2, cfg.gauges.x2_m)):
        lever = np.clip(position_m - x, 0.0, None)
        moments = cfg.environment.gravity_m_s2 * mass_kg * lever
        i = int(np.argmax(moments))
        if moments[i] > r:
            per_kg = moment_per_kg(cfg, float(position_m[i]), x)
            raise BeaksenseError(
                f"calibration row {i + 1}: {mass_kg[i]:g} kg at {position_m[i]:g} m gives "
                f"{moments[i]:.3g} N·m at gauge {k} (the beam model predicts {per_kg:.3g} "
                f"N·m per kg there), beyond [gauges] range_nm = {r:g} N·m: are the masses "
                "in grams? mass_kg is in kilograms"
            )


def synthetic_calibration_table(
    cfg: SensorConfig,
    gains_nm_per_unit: tuple[float, float],
    offsets_units: tuple[float, float],
    masses_kg: Sequence[float] = (0.0, 0.02, 0.05, 0.1, 0.2),
    positions_m: Sequence[float] = (0.1, 0.15, 0.2, 0.25, 0.29),
    repeats: int = 3,
    noise_units: float = 0.0,
    quantum_units: float = 0.0,
    seed: int = 0,
) -> dict[str, NDArray[np.float64]]:
    """Readings of gauges with known gains/offsets under hung masses (seeded noise)."""
    rng = np.random.default_rng(seed)
    grid = [(x, m) for x in positions_m for m in masses_kg for _ in range(repeats)]
    pos = np.array([g[0] for g in grid])
    mass = np.array([g[1] for g in grid])
    out = {"position_m": pos, "mass_kg": mass}
    for i, x in ((0, cfg.gauges.x1_m), (1, cfg.gauges.x2_m)):
        raw = applied_moments(cfg, pos, mass, x) / gains_nm_per_unit[i] + offsets_units[i]
        if noise_units > 0:
            raw = raw + rng.normal(0.0, noise_units, raw.size)
        if quantum_units > 0:
            raw = np.round(raw / quantum_units) * quantum_units
        out[f"gauge{i + 1}_raw"] = raw
    return out


@dataclass(frozen=True)
class RezeroResult:
    """New offsets from a rest recording and what they were derived from."""

    gauge1_offset_units: float
    gauge2_offset_units: float
    samples: int
    theta_u_rad: float
    warnings: list[str] = field(default_factory=list)


def rezero_offsets(
    cfg: SensorConfig,
    gauge1_raw: Iterable[float],
    gauge2_raw: Iterable[float],
    theta_u_rad: Iterable[float],
    encoder_counts: Iterable[float] | None = None,
) -> RezeroResult:
    """Offsets that make a free-motion rest read the gravity moments (gains kept)."""
    g1 = np.asarray(list(gauge1_raw), dtype=float)
    g2 = np.asarray(list(gauge2_raw), dtype=float)
    th = np.asarray(list(theta_u_rad), dtype=float)
    ok = np.isfinite(g1) & np.isfinite(g2) & np.isfinite(th)
    if ok.sum() < 2:
        raise BeaksenseError("rezero: fewer than two finite rest samples")
    g1, g2, th = g1[ok], g2[ok], th[ok]
    warnings = []
    span = 0.0
    if encoder_counts is not None:
        enc = np.asarray(list(encoder_counts), dtype=float)
        enc = enc[np.isfinite(enc)]
        span = float(enc.max() - enc.min()) if enc.size else 0.0
        if span > 1.0:
            warnings.append(f"the encoder moved {span:g} counts: not a rest")
    if float(th.max() - th.min()) > math.radians(0.5):
        warnings.append("θu changed by more than 0.5° during the rest")
    cal = cfg.calibration
    rho_g = cfg.linear_density_kg_m * cfg.environment.gravity_m_s2
    L = cfg.length_m
    cos_u = float(np.mean(np.cos(th)))
    rest1 = -0.5 * rho_g * cos_u * (L - cfg.gauges.x1_m) ** 2
    rest2 = -0.5 * rho_g * cos_u * (L - cfg.gauges.x2_m) ** 2
    return RezeroResult(
        gauge1_offset_units=float(np.mean(g1)) - rest1 / cal.gauge1_gain_nm_per_unit,
        gauge2_offset_units=float(np.mean(g2)) - rest2 / cal.gauge2_gain_nm_per_unit,
        samples=int(g1.size),
        theta_u_rad=float(np.mean(th)),
        warnings=warnings,
    )


def rezero_from_file(cfg: SensorConfig, path: str | Path) -> RezeroResult:
    """:func:`rezero_offsets` on a raw CSV rest recording."""

    if detect_format(path) != "raw-csv":
        raise LogFormatError(
            f"{path}: re-zeroing needs a raw CSV (t,gauge1_raw,gauge2_raw,encoder_counts)"
        )
    rec = read_recording(path, cfg)
    ex = rec.extras
    return rezero_offsets(
        cfg, ex["gauge1_raw"], ex["gauge2_raw"], rec.theta_u, ex["encoder_counts"]
    )


def threshold_from_files(
    cfg: SensorConfig,
    paths: Iterable[str | Path],
    margin: float = 0.5,
    topic: str | None = None,
) -> tuple[float, list[tuple[str, int, float]]]:
    """Impact threshold γ over free-motion recordings in any format.

    Returns γ [N·m] and (file, samples, max |residue| [N·m]) per file. ``topic``: the
    samples topic (or its namespace) of MCAP and rosbag2 recordings
    (:func:`beaksense.io.formats.read_recording`).
    """

    recs = [read_recording(p, cfg, topic=topic) for p in paths]
    rows = []
    for rec in recs:
        refuse_contacts(cfg, rec)
        r = free_motion_residue(cfg, rec)
        finite = r[np.isfinite(r)]
        rows.append(
            (rec.source, len(rec), float(np.max(np.abs(finite))) if finite.size else math.nan)
        )
    return calibrate_threshold(cfg, recs, margin), rows


def refuse_contacts(cfg: SensorConfig, recording: Recording) -> None:
    """Refuse a "free-motion" recording in which the configured detector finds a contact
    with a valid estimate: its residue holds the contact's moment, and a threshold above
    it would disable detection.

    Raises
    ------
    BeaksenseError
        Naming the file and the time of the contact.
    """

    result = run_batch(cfg, recording)
    for event in result.events:
        if event.valid:
            raise BeaksenseError(
                f"{recording.source}: the residue shows a contact at t = "
                f"{event.impact_time_s:.3f} s (x_c = {1e3 * (event.contact_point_m or 0):.1f} "
                f"mm, F = {event.force_n or 0:.3f} N): calibrate on free motion only"
            )


def update_config_file(path: str | Path, section: str, values: dict[str, float]) -> SensorConfig:
    """Set ``values`` in ``[section]`` of a TOML config, keeping its comments and layout.

    A missing file is created with empty required sections (the prototype's values). The
    result is validated first; on an error the file is left unchanged. The file is
    replaced atomically (:func:`beaksense.config_edit.set_config_values`, tomlkit).
    """

    return set_config_values(path, {section: values})
