"""Identify the contact-mode damper's phase on the FE beak (writes damper-phase.md).

For each contact point and servo, the damper runs with a constant phase φ swept over 24
values (gain 0.15, noise-free sensors, F_ref = 0.1 N, seed 0) and the ring left in the
true contact force — its standard deviation 0.2–0.45 s after the impact — is measured.
The φ that leaves the least ring is the identified one; the table compares it with what
``beaksense.control.damping`` uses (the rigid servo's delay law φ0 + ω1 τ_d and the
compliant servo's table). Run: ``python benchmarks/control-targets/damper_phase.py``
(about a minute).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from beaksense.config import SensorConfig
from beaksense.control import damping
from beaksense.model.modes import contact_frequencies
from beaksense.report.control import _params
from beaksense.report.progress import ProgressBar
from beaksense.sim.closed_loop import simulate_force_control
from beaksense.sim.simulator import BeakModel

POINTS_M = (0.09, 0.11, 0.13, 0.15, 0.17)
N_PHASES = 24
GAIN = 0.15


def ring_std_n(cfg: SensorConfig, x: float, rigid: bool, model: BeakModel) -> float:
    params = _params(0, rigid=rigid, noise="off")
    r = simulate_force_control(cfg, x, 0.1, params=params, model=model, duration_s=2.3)
    t0 = r.impact_time_s or 0.0
    sel = (r.t_s > t0 + 0.2) & (r.t_s < t0 + 0.45)
    return float(np.std(r.force_true_n[sel]))


def main() -> None:
    cfg = SensorConfig().with_values(control__mode_damping_gain=GAIN)
    original = damping.phase_table
    rows = []
    bar = ProgressBar(2 * len(POINTS_M) * (N_PHASES + 1), True)
    for rigid in (True, False):
        model = BeakModel(cfg, _params(0, rigid=rigid, noise="off"))
        compliance = 0.0 if rigid else 1.0 / model.params.servo.stiffness_nm_rad
        for x in POINTS_M:
            stds = []
            for j in range(N_PHASES + 1):
                phi = 2 * math.pi * j / N_PHASES
                if j == N_PHASES:  # the phase the damper uses
                    damping.phase_table = original
                else:
                    damping.phase_table = lambda p, w, c, phi=phi: tuple(phi for _ in p)
                stds.append(ring_std_n(cfg, x, rigid, model))
                bar.step(f"{'rigid' if rigid else 'compliant'} x_c = {x * 1e3:.0f} mm, φ {j}")
            damping.phase_table = original
            ws = (float(contact_frequencies(cfg, x, 1)[0]),)
            used = original((x,), ws, compliance)[0]
            best = int(np.argmin(stds[:N_PHASES]))
            off = cfg.with_values(control__mode_damping_gain=0.0)
            base = ring_std_n(off, x, rigid, model)
            rows.append(
                (
                    "rigid" if rigid else "compliant",
                    x,
                    ws[0],
                    2 * math.pi * best / N_PHASES,
                    (used + math.pi) % (2 * math.pi) - math.pi,
                    base,
                    stds[best],
                    stds[N_PHASES],
                )
            )
    lines = [
        "# Contact-mode damper: identified phase",
        "",
        "Reproduce: `python benchmarks/control-targets/damper_phase.py` (noise-free FE beak, "
        f"F_ref = 0.1 N, damper gain {GAIN}, φ swept over {N_PHASES} values; ring = std of "
        "the true force 0.2–0.45 s after the impact).",
        "",
        "| servo | x_c [mm] | ω1 [rad/s] | best φ [rad] | φ used [rad] | ring, no damper [mN] "
        "| ring, best φ [mN] | ring, φ used [mN] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for servo, x, w, best, used, base, at_best, shipped in rows:
        best_w = (best + math.pi) % (2 * math.pi) - math.pi
        lines.append(
            f"| {servo} | {x * 1e3:.0f} | {w:.1f} | {best_w:+.2f} | {used:+.2f} | "
            f"{base * 1e3:.2f} | {at_best * 1e3:.2f} | {shipped * 1e3:.2f} |"
        )
    out = Path(__file__).with_name("damper-phase.md")
    out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(out.read_text(encoding="utf-8"))


if __name__ == "__main__":
    main()
