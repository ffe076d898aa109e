"""One test per fault kind: the live host (``ControlledSession``: reader, pipeline,
controller, protocol) against the FE board in process on a simulated clock
(``beaksense.sim.board.run_loopback``), fixed seeds, so the run is the same on any machine
and under any load. The true force (the board's, on the integrator's internal steps) must
stay under the grasp's bound min(force_limit_n, max(1.5 F_ref, F_ref + 0.05 N)) and the
grasp must end in the expected state. The whole matrix (every kind × phase × 4 contact
points × 3 setpoints, on this harness and the closed-loop simulator) is
``benchmarks/fault_matrix.py``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from beaksense.config import SensorConfig
from beaksense.control import force_bound_n
from beaksense.sim.board import run_loopback
from beaksense.sim.closed_loop import simulate_force_control
from beaksense.sim.faults import FAULT_KINDS, Fault, parse_faults
from beaksense.sim.sensors import NOISE_PRESETS, sensor_model_from_options
from beaksense.sim.simulator import SimulationParams

CFG = SensorConfig().with_values(estimator__servo_compliance_rad_per_nm=1.0 / 0.6)
X_C, F_REF = 0.17, 0.2
BOUND = force_bound_n(F_REF, CFG.control.force_limit_n)
DURATION_S = 4.0

#: kind → (phase, final states allowed: "hold" = in contact within ±5 %, else the fault
#: the grasp opened on)
CASES: dict[str, tuple[str, tuple[str, ...]]] = {
    "lost_commands": ("hold", ("motor_not_following",)),
    "late_commands": ("impact", ("motor_not_following", "hold")),
    "duplicated_commands": ("hold", ("hold",)),
    "reordered_commands": ("impact", ("hold", "motor_not_following")),
    "stall": ("hold", ("board_stalled",)),
    "reset": ("hold", ("board_reset",)),
    "watchdog": ("hold", ("motor_not_following",)),
    "reader_stall": ("hold", ("motor_not_following", "board_stalled")),
    "invalid_estimates": ("hold", ("invalid_estimates",)),
    "saturation": ("hold", ("hold",)),
    "wild_sample": ("hold", ("hold", "estimate_implausible", "lost_contact", "invalid_estimates")),
    "object_removed": ("hold", ("estimate_implausible", "lost_contact")),
    "object_moved": ("hold", ("hold",)),
}


def _params(seed: int = 11) -> SimulationParams:
    return SimulationParams(
        sensors=sensor_model_from_options({**NOISE_PRESETS["typical"], "seed": seed})
    )


def _final(mode: int, faults: list[str], force_end: float) -> str:
    if mode == 2 and abs(force_end / F_REF - 1.0) <= 0.05:
        return "hold"
    return faults[-1] if faults else f"mode {mode}"


def test_every_fault_kind_has_a_case():
    assert set(CASES) == set(FAULT_KINDS)


@pytest.mark.parametrize("kind", sorted(CASES))
def test_fault_on_the_live_path_stays_under_the_bound(kind):
    phase, finals = CASES[kind]
    lb = run_loopback(CFG, X_C, F_REF, DURATION_S, params=_params(), faults=[Fault(kind, phase)])
    force = np.asarray(lb.report.force_n)
    ctrl = lb.session.controller
    final = _final(int(ctrl.mode), lb.session.faults, float(np.mean(force[-20:])))
    assert force.max() <= BOUND, (force.max(), lb.messages[-5:])
    assert final in finals, (final, lb.session.faults, lb.messages[-5:])


@pytest.mark.parametrize("kind", ["lost_commands", "stall", "object_moved", "wild_sample"])
def test_fault_in_the_closed_loop_simulator_stays_under_the_bound(kind):
    phase, finals = CASES[kind]
    r = simulate_force_control(
        CFG, X_C, F_REF, params=_params(), duration_s=DURATION_S, faults=[Fault(kind, phase)]
    )
    final = _final(r.final_mode, r.faults, float(np.mean(r.force_true_n[-20:])))
    assert r.force_peak_n.max() <= BOUND
    assert final in finals, (final, r.faults)


def test_the_loopback_does_not_depend_on_the_machine():
    """Same seed, same fault: the same board report to the last bit (the host's clock is
    the simulated one)."""
    a = run_loopback(CFG, X_C, F_REF, 2.0, params=_params(), faults=[Fault("stall", "hold")])
    b = run_loopback(CFG, X_C, F_REF, 2.0, params=_params(), faults=[Fault("stall", "hold")])
    assert a.report.force_n == b.report.force_n and a.report.motor_rad == b.report.motor_rad


def test_lost_commands_while_holding_no_longer_push_into_the_object():
    """`emulate --contact-mm 150 --faults lost_commands@1.8` with `live --force-n 0.2
    --hold-s 5`: the true force peaked at 1.70–3.29 N; now it stays under the bound."""
    lb = run_loopback(
        CFG, 0.15, 0.2, 3.5, params=_params(3), faults=parse_faults("lost_commands@1.8"), hold_s=5
    )
    assert max(lb.report.force_n) <= force_bound_n(0.2, CFG.control.force_limit_n)
    assert "motor_not_following" in lb.session.faults


def test_fault_plans_parse_and_refuse_bad_ones():
    plan = parse_faults("stall@hold,lost_commands@1.2:0.3,reset")
    assert [(f.kind, f.phase, f.at_s, f.length_s) for f in plan] == [
        ("stall", "hold", None, 0.5),
        ("lost_commands", None, 1.2, 0.3),
        ("reset", None, 1.5, 0.0),
    ]
    from beaksense.errors import UsageError

    for bad in ("nope@hold", "stall@later", "stall@-1", "stall@1:x"):
        with pytest.raises(UsageError):
            parse_faults(bad)
    assert math.isinf(Fault("object_removed", "hold").length_s)


def _late_at_impact_params() -> SimulationParams:
    # the fault matrix's cell at 170 mm, 0.2 N (seed 511 of benchmarks/fault_matrix.py)
    return _params(511)


def test_commands_delayed_at_the_impact_are_not_caught_up_at_once():
    """Every command 4 samples late at the impact: the motor lags, the command holds, and
    then resumed with the error piled up meanwhile (7 mrad a sample), the late link took
    those steps at once; the release on the lagging motor then opened it by 16 mrad in one
    sample and the beam rang back into the object: 0.408 N against the 0.300 N bound. After
    a lag the command resumes at the approach's step for a window of commands."""
    lb = run_loopback(
        CFG,
        X_C,
        F_REF,
        4.5,
        params=_late_at_impact_params(),
        faults=[Fault("late_commands", "impact")],
    )
    assert max(lb.report.force_n) <= BOUND, max(lb.report.force_n)


@pytest.mark.xfail(
    strict=True,
    reason="known: the same delayed commands in the closed-loop simulator still ring the "
    "beam into the object after the release (0.376 N against 0.300 N): the release opens "
    "from the reported angle while closing commands are still on their way",
)
def test_commands_delayed_at_the_impact_in_the_simulator_stay_under_the_bound():
    r = simulate_force_control(
        CFG,
        X_C,
        F_REF,
        params=_late_at_impact_params(),
        duration_s=4.5,
        faults=[Fault("late_commands", "impact")],
    )
    assert r.force_peak_n.max() <= BOUND, r.force_peak_n.max()
