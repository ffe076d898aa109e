"""The host's side of a grasp, one sample at a time: start, hold, release, and the link.

:class:`GraspHost` drives a :class:`beaksense.control.grasp.GraspController` from the
samples that reach the host: it starts the approach, releases after the hold time, turns
the link's faults into the controller's resynchronisation (a board reset, a stalled
board) and says what happens (impact, the setpoint's cap, faults, resynchronisations).
The live session (:class:`beaksense.control.live.ControlledSession`) and the closed-loop
simulator (:func:`beaksense.sim.closed_loop.simulate_force_control`) both run their grasps
through it, so a fault is handled the same way in both. The host's clock (``now_s``) is
the caller's: the wall clock live, the simulated time in the simulator and the loopback.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from beaksense.control.grasp import CAP_REASONS, ControlSettings, GraspController

#: Host side: no sample for this long is a stalled board [s].
STALL_TIMEOUT_S = 0.1
#: Why a setpoint is capped, in words (``GraspController.cap_reason``).
CAP_CAUSES: dict[str, str] = dict(
    zip(
        CAP_REASONS,
        (
            "80 % of [control] force_limit_n",
            "the estimator's validity (tip deflection)",
            "the gauges' full scale (F x_c within 90 % of [gauges] range_nm)",
            "the motor's travel to [control] min_angle_rad",
        ),
        strict=True,
    )
)


class GraspHost:
    """One grasp on the host: the controller, its requests and the link's faults.

    Parameters
    ----------
    settings : ControlSettings
    hold_s : float
        Release this long after the impact was detected [s] (``inf``: hold to the end).
    approach_after_s : float
        Start the approach this long after the first sample [s].
    stall_timeout_s : float
        No sample for this long on the host's clock is a stalled board [s].
    echo : callable, optional
        Receives one line per event (impact, cap, fault, resynchronisation).

    Attributes
    ----------
    controller : GraspController or None
        Made at the first sample, holding the reported angle.
    faults : list of str
        Every fault, in order (``board_reset``, ``board_stalled`` and the controller's).
    log : list of tuple
        (t, F̂, x̂_c, command, mode) per sample.
    detect_t_s : float or None
        Board time of the detected impact.
    cap_n, cap_reason : float, str
        The largest setpoint at the last estimate and what capped the setpoint ("" if
        nothing did).
    """

    def __init__(
        self,
        settings: ControlSettings,
        hold_s: float = math.inf,
        approach_after_s: float = 0.3,
        stall_timeout_s: float = STALL_TIMEOUT_S,
        echo: Callable[[str], None] | None = None,
    ) -> None:
        self.settings = settings
        self.hold_s = hold_s
        self.approach_after_s = approach_after_s
        self.stall_timeout_s = stall_timeout_s
        self.echo = echo or (lambda _s: None)
        self.controller: GraspController | None = None
        self.faults: list[str] = []
        self.log: list[tuple[float, float, float, float, int]] = []
        self.detect_t_s: float | None = None
        self.cap_n = math.nan
        self.cap_reason = ""
        self._t0: float | None = None
        self._started = False
        self._last_sample_now: float | None = None
        self._stalled = False
        self._resyncs = 0
        self._last_t = math.nan
        self._noted_fault = ""

    # --- events from the transport ------------------------------------------------
    def board_reset(self, t_s: float) -> None:
        """The board rebooted (a ``B,`` line or ``seq`` back to 0): the contact estimate is
        stale; resynchronise on the reported angle and open."""
        self._fault("board_reset", t_s, "releasing from the reported angle")

    def command_missed(self) -> float:
        """The last command missed the board's read (a late reply, which the board takes
        with the next one): the next command does not stack a whole second closing step
        on it (:meth:`GraspController.command_missed`). The share of the step taken back."""
        ctrl = self.controller
        return 0.0 if ctrl is None else ctrl.command_missed()

    def tick(self, now_s: float) -> float | None:
        """Between samples (host clock ``now_s``): a board silent for ``stall_timeout_s``
        is stalled: the controller releases, and the host stops commanding — a board that
        still listens opens under its own watchdog, smoothly at the release rate (a burst
        of opening commands read at once after a stall would slew the motor open at its
        full speed and jolt the object). Returns the command to send: always None."""
        ctrl = self.controller
        last = self._last_sample_now
        if ctrl is None or ctrl.mode == 0 or last is None:
            return None
        if now_s - last <= self.stall_timeout_s:
            return None
        if not self._stalled:
            self._stalled = True
            self.faults.append("board_stalled")
            self.echo(
                f"fault: no sample for {self.stall_timeout_s:g} s after t = {self._last_t:.3f} s "
                "(board stalled or gone); releasing"
            )
            ctrl.link_fault("board_stalled")
            self._resyncs = ctrl.resyncs
        return None

    def _fault(self, kind: str, t_s: float, action: str) -> None:
        self.faults.append(kind)
        self.echo(f"fault: {kind} at t = {t_s:.3f} s; {action}")
        if self.controller is not None:
            self.controller.link_fault(kind)
            self._resyncs = self.controller.resyncs  # said here, not as a lost motor

    # --- one sample ---------------------------------------------------------------
    def sample(self, t_s: float, theta_m_rad: float, pipeline: Any, now_s: float) -> float:
        """The command [rad] for a sample at board time t (after the pipeline's update)."""
        ctrl = self.controller
        if ctrl is None:
            ctrl = self.controller = GraspController(self.settings, theta_m_rad)
            self._t0 = t_s
        self._last_sample_now = now_s
        self._stalled = False
        self._last_t = t_s
        t0 = t_s if self._t0 is None else self._t0
        if not self._started and t_s - t0 >= self.approach_after_s - 1e-12:
            ctrl.start()
            self._started = True
        was = ctrl.mode
        cmd = ctrl.step_pipeline(pipeline, theta_m_rad)
        if was == 1 and ctrl.mode == 2:
            self.detect_t_s = t_s
            self.echo(f"impact detected at t = {t_s:.3f} s: regulating to {ctrl.reference_n:g} N")
        if (
            self.detect_t_s is not None
            and t_s - self.detect_t_s >= self.hold_s - 1e-12
            and ctrl.mode == 2
        ):
            ctrl.release()
            self.echo(f"release requested at t = {t_s:.3f} s")
        self._note_cap(ctrl, t_s)
        if ctrl.resyncs != self._resyncs:
            self._resyncs = ctrl.resyncs
            self.echo(
                f"link: the motor does not follow the commands at t = {t_s:.3f} s (reported "
                f"{theta_m_rad:.4f} rad); resynchronised on it"
            )
        f = ctrl.fault
        if f and f not in ("board_reset", "board_stalled") and self._noted_fault != f:
            self.faults.append(f)
            self.echo(f"release: {f} at t = {t_s:.3f} s")
        self._noted_fault = f
        self.log.append((t_s, pipeline.force_n, pipeline.contact_point_m, cmd, int(ctrl.mode)))
        return cmd

    def _note_cap(self, ctrl: GraspController, t_s: float) -> None:
        why = ctrl.cap_reason if ctrl.mode == 2 else ""
        if ctrl.mode == 2 and ctrl.cap_n == ctrl.cap_n:
            self.cap_n = ctrl.cap_n
        if why and why != self.cap_reason:
            self.echo(
                f"warning: setpoint {ctrl.reference_n:g} N is out of reach at x_c = "
                f"{ctrl.last_contact_point_m * 1e3:.0f} mm: regulating to {ctrl.cap_n:.3f} N "
                f"(capped by {CAP_CAUSES[why]}) at t = {t_s:.3f} s"
            )
        if ctrl.mode == 2:
            self.cap_reason = why

    # --- results ------------------------------------------------------------------
    def regulated_force_n(self, last_s: float = 0.5) -> float:
        """Mean estimated force over the last ``last_s`` in contact mode (nan if none)."""
        rows = [r for r in self.log if r[4] == 2 and r[1] == r[1]]
        if not rows:
            return math.nan
        t_end = rows[-1][0]
        sel = [r[1] for r in rows if r[0] >= t_end - last_s]
        return sum(sel) / len(sel)

    def summary(self) -> dict[str, Any]:
        """The control part of a session's summary JSON."""
        return {
            "force_n": self.settings.force_n,
            "regulated_force_n": _json_float(self.regulated_force_n()),
            "setpoint_cap_n": _json_float(self.cap_n),
            "setpoint_capped": bool(self.cap_reason),
            "cap_reason": self.cap_reason or None,
            "cap_cause": CAP_CAUSES.get(self.cap_reason),
            "faults": self.faults,
            "resyncs": 0 if self.controller is None else self.controller.resyncs,
            "log": [[r if r == r else None for r in row] for row in self.log],
        }

    def status(self) -> str:
        """One line on the setpoint: requested, held, capped (and why)."""
        f = self.settings.force_n
        if self.cap_reason:
            return (
                f"setpoint {f:.3f} N capped at {self.cap_n:.3f} N by {CAP_CAUSES[self.cap_reason]}"
            )
        return f"setpoint {f:.3f} N"


def _json_float(v: float) -> float | None:
    return v if v == v and abs(v) != math.inf else None


__all__ = ["CAP_CAUSES", "STALL_TIMEOUT_S", "GraspHost"]
