"""``beaksense demo``: the main job on the built-in prototype, end to end.

1. Calibrate the impact threshold γ with the paper's rule (max free-motion residue + 50 %)
   on simulated free motions of the prototype up to twice the nominal closing speed.
2. Simulate grasps at several points across the grasp zone [x2, L] with the paper's
   experimental manoeuvre (the simulator's compliant servo, the paper's push) on the FE
   beak, and write each log (CSV log format with the ground-truth columns).
3. Run the streaming pipeline on every log and make a table of true vs estimated contact
   point and force with their errors, the impact-detection delay and the convergence
   delay into the paper's contact-point zone (paper V, Fig. 6), both as the reproduction
   defines them (:mod:`beaksense.report.analysis`); plot the estimates against the truth.

The module writes nothing to the terminal: :func:`run_demo` returns the table and reports
its progress through a callback, and the ``demo`` command of the CLI prints both.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from beaksense.config import SensorConfig
from beaksense.errors import SimulationError
from beaksense.estimation.impact import calibrate_threshold
from beaksense.estimation.pipeline import ContactEvent, PipelineResult, run_streaming
from beaksense.extras import figures
from beaksense.io.formats import write_recording
from beaksense.report.analysis import X_ZONE_M, convergence_delays, detection_delay_s
from beaksense.report.experiments import EXPERIMENT_PUSH_DEG
from beaksense.report.large_push import fig_large_push, render_large_push, run_large_push
from beaksense.report.records import known
from beaksense.sim.scenarios import SimulationResult, free_motion_set, simulate_grasp
from beaksense.sim.simulator import BeakModel, SimulationParams

#: Push past first contact of the demo grasps [°]: the paper's experiments'.
PUSH_DEG = EXPERIMENT_PUSH_DEG

#: Number of grasps of ``beaksense demo``, evenly spread over [90 mm, 290 mm].
DEMO_POINTS = 8


@dataclass
class DemoRow:
    """One grasp of the demo (SI units; None where the pipeline gave no estimate).

    ``convergence_delay_s`` is the reproduction's Fig. 6 delay into the contact-point
    zone (``ConvergenceDelays.filtered_x`` of :mod:`beaksense.report.analysis`): from the
    detected impact until eqs. 10–12 on the filtered signals enter x_c ± ``X_ZONE_M`` and
    stay there for ``DWELL_S``.
    """

    contact_point_m: float
    force_n: float
    estimate_m: float | None
    force_estimate_n: float | None
    detection_delay_s: float | None
    convergence_delay_s: float | None
    log: Path

    @property
    def point_error_m(self) -> float | None:
        """x_c,e − x_c [m]."""
        return None if self.estimate_m is None else self.estimate_m - self.contact_point_m

    @property
    def force_error(self) -> float | None:
        """F_c,e / F_c − 1."""
        return None if self.force_estimate_n is None else self.force_estimate_n / self.force_n - 1


def grasp_row(
    cfg: SensorConfig, sim: SimulationResult, result: PipelineResult, log: Path
) -> DemoRow:
    """One grasp's row: its first event's settled estimate and the analysis delays."""
    ev: ContactEvent | None = result.events[0] if result.events else None
    x_c, f_c = known(sim.contact_point_m), sim.final_force_n
    if ev is None:
        return DemoRow(x_c, f_c, None, None, None, None, log)
    delays = convergence_delays(cfg, result, ev.impact_index, x_c, f_c)
    return DemoRow(
        contact_point_m=x_c,
        force_n=f_c,
        estimate_m=ev.contact_point_m,
        force_estimate_n=ev.force_n,
        detection_delay_s=detection_delay_s(ev, known(sim.first_contact_time_s)),
        convergence_delay_s=delays.filtered_x,
        log=log,
    )


def _fmt(value: float | None, spec: str) -> str:
    return "-" if value is None or not math.isfinite(value) else format(value, spec)


def format_table(
    rows: list[DemoRow],
    threshold_nm: float,
    params: SimulationParams | None = None,
    push_deg: float = PUSH_DEG,
) -> str:
    """The demo table (mm, N, %, ms).

    Parameters
    ----------
    rows : list of DemoRow
        The grasps.
    threshold_nm : float
        The calibrated impact threshold [N·m].
    params : SimulationParams, optional
        The simulation's parameters, for the title (default: the simulator's).
    push_deg : float
        The push past first contact [°], for the title.
    """
    params = params or SimulationParams()
    zone = f"to ±{1e3 * X_ZONE_M:g} mm [s]"
    head = (
        f"{'x_c [mm]':>9} {'x_c,e [mm]':>10} {'err [mm]':>9} {'F_c [N]':>8} {'F_c,e [N]':>9} "
        f"{'err [%]':>8} {'detect [ms]':>11} {zone:>13}"
    )
    lines = [
        f"Simulated grasps of the prototype ({params.n_elements}-element FE beak, compliant "
        f"servo k_s = {params.servo.stiffness_nm_rad:g} N·m/rad, push {push_deg:g}°, "
        "horizontal)",
        f"impact threshold from calibrate-threshold on free motions: {threshold_nm:.4g} N·m",
        head,
        "-" * len(head),
    ]
    for r in rows:
        pe = None if r.point_error_m is None else 1e3 * r.point_error_m
        fe = None if r.force_error is None else 100 * r.force_error
        lines.append(
            f"{1e3 * r.contact_point_m:9.1f} "
            f"{_fmt(None if r.estimate_m is None else 1e3 * r.estimate_m, '10.2f')} "
            f"{_fmt(pe, '9.3f')} {r.force_n:8.4f} {_fmt(r.force_estimate_n, '9.4f')} "
            f"{_fmt(fe, '8.3f')} "
            f"{_fmt(None if r.detection_delay_s is None else 1e3 * r.detection_delay_s, '11.1f')} "
            f"{_fmt(r.convergence_delay_s, '13.3f')}"
        )
    pes = [abs(r.point_error_m) for r in rows if r.point_error_m is not None]
    fes = [abs(r.force_error) for r in rows if r.force_error is not None]
    if pes:
        lines.append(
            f"max |x_c error| = {1e3 * max(pes):.3f} mm, max |F error| = {100 * max(fes):.3f} %"
            f" over {len(pes)} of {len(rows)} grasps with a valid estimate"
        )
    return "\n".join(lines)


def _plot(
    rows: list[DemoRow], example: tuple[SimulationResult, PipelineResult], path: Path
) -> None:

    plt = figures()  # figures that leave the matplotlib backend alone
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    ok = [r for r in rows if r.estimate_m is not None]
    x = np.array([1e3 * r.contact_point_m for r in ok])
    ax = axes[0]
    ax.plot([80, 300], [80, 300], "k--", lw=0.8, label="ideal")
    ax.plot(x, [1e3 * known(r.estimate_m) for r in ok], "o", label="estimate (eqs. 10–12)")
    ax.set(xlabel="true x_c [mm]", ylabel="estimated x_c [mm]", title="Contact point")
    ax.legend()
    ax = axes[1]
    f = np.array([r.force_n for r in ok])
    ax.plot([0, f.max() * 1.1], [0, f.max() * 1.1], "k--", lw=0.8)
    ax.plot(f, [r.force_estimate_n for r in ok], "o")
    ax.set(xlabel="true F_c [N]", ylabel="estimated F_c [N]", title="Contact force")
    sim, result = example
    ax = axes[2]
    rec = sim.recording
    ax.plot(rec.t, 1e3 * np.where(result.valid, result.contact_point_m, np.nan), label="x_c,e")
    xt = 1e3 * known(sim.contact_point_m)
    ax.axhline(xt, color="k", ls="--", lw=0.8, label="x_c")
    ax.axhspan(
        xt - 1e3 * X_ZONE_M,
        xt + 1e3 * X_ZONE_M,
        color="g",
        alpha=0.15,
        label=f"±{1e3 * X_ZONE_M:g} mm zone",
    )
    ax.set_ylim(xt - 15, xt + 15)
    ax.axvline(sim.first_contact_time_s, color="r", lw=0.8, label="first contact")
    ax.set(
        xlabel="t [s]",
        ylabel="x_c [mm]",
        title=f"Estimate over time, x_c = {xt:.0f} mm",
    )
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def run_demo(
    out_dir: Path,
    n_points: int = DEMO_POINTS,
    progress: Callable[[str], None] | None = None,
    cfg: SensorConfig | None = None,
) -> str:
    """Simulate grasps across the grasp zone, estimate, plot, and return the table.

    Parameters
    ----------
    out_dir : Path
        Where the logs (``grasp_XXXmm.csv``) and ``demo.png`` go (created if needed).
    n_points : int
        Number of contact points, evenly spread over [90 mm, 290 mm] (≥ 1).
    progress : callable, optional
        Called with a label after each of the ``n_points + 2`` steps: the threshold
        calibration on free motions, then every grasp (default: silent).
    cfg : SensorConfig, optional
        Sensor configuration (default: the prototype).

    Returns
    -------
    str
        The table, followed by a line naming the output directory and the plot.

    Raises
    ------
    SimulationError
        ``n_points`` is not a positive integer.
    """

    if int(n_points) != n_points or n_points < 1:
        raise SimulationError(f"n_points must be a positive integer, got {n_points!r}")
    cfg = cfg or SensorConfig()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    params = SimulationParams()
    model = BeakModel(cfg, params)
    lo = max(0.09, cfg.gauges.x2_m + 0.01)
    hi = 0.29 * cfg.length_m / 0.3
    points = np.linspace(lo, hi, n_points) if n_points > 1 else np.array([0.5 * (lo + hi)])
    push = math.radians(PUSH_DEG)
    report = progress or (lambda _label: None)
    recs = [r.recording for r in free_motion_set(cfg, params=params)]
    threshold = calibrate_threshold(cfg, recs)
    c = cfg.with_values(estimator__impact_threshold_nm=threshold)
    report("impact threshold")
    rows: list[DemoRow] = []
    example = None
    for x in points:
        x_c = float(x)
        sim = simulate_grasp(cfg, x_c, push, model=model)
        log = out_dir / f"grasp_{1e3 * x_c:05.1f}mm.csv"
        write_recording(sim.recording, log, cfg, comments=sim.comments())
        result = run_streaming(c, sim.recording)
        rows.append(grasp_row(c, sim, result, log))
        if example is None or abs(x_c - 0.24) < abs(known(example[0].contact_point_m) - 0.24):
            example = (sim, result)
        report(f"grasp at {1e3 * x_c:.1f} mm")
    table = format_table(rows, threshold, params, PUSH_DEG)
    png = out_dir / "demo.png"
    _plot(rows, known(example), png)  # n_points >= 1
    large = _large_pushes(cfg, out_dir)
    report("large pushes")
    return table + "\n" + large + f"\nlogs and plots in {out_dir} ({png.name}, large_push.png)"


#: The demo's large-push series: pushes [deg] on the geometrically exact beak at 150 mm.
DEMO_LARGE_PUSHES_DEG: tuple[float, ...] = (3.0, 10.0, 20.0)


def _large_pushes(cfg: SensorConfig, out_dir: Path) -> str:
    """Pushes far past the small-deflection range (rigid servo, 150 mm, geometrically exact
    beak): the linear statics against the default exact inverse, as a table and a plot."""

    cases = run_large_push(
        cfg, pushes_deg=DEMO_LARGE_PUSHES_DEG, points_m=(0.15,), servos=("rigid",)
    )
    fig_large_push(cases, out_dir / "large_push.png")
    return (
        "\nlarge pushes on the geometrically exact beak (rigid servo, noise-free): "
        "linear statics vs the default exact inverse\n" + render_large_push(cases)
    )


__all__ = [
    "DEMO_LARGE_PUSHES_DEG",
    "DEMO_POINTS",
    "PUSH_DEG",
    "DemoRow",
    "format_table",
    "grasp_row",
    "run_demo",
]
