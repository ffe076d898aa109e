"""The grasp controller's safety layer: what every command keeps, and what opens the beak.

:class:`beaksense.control.grasp.GraspController` passes every command it computes through
:func:`limit_command` and every estimate through :func:`estimate_fault`, and watches the
board-reported motor angle with a :class:`MotorTracker`. Together they keep these
invariants (docs/control.md, "Safety layer"; each has a test that fails if it breaks):

1. **Range**: ``min_angle_rad`` ≤ θ_cmd ≤ ``open_angle_rad``, in every mode.
2. **Rate**: |θ_cmd,k − θ_cmd,k−1| ≤ ``max_rate_rad_s`` · T, except at a
   resynchronisation, where θ_cmd,k is the board-reported angle θm,k itself (the motor is
   asked to stay where it is).
3. **Lead**: θm − θ_cmd ≤ :data:`LEAD_SAMPLES` closing steps (at the rate the mode allows
   then: the approach's, or the soft landing's) plus the tracking tolerance, and no
   command closes further while the motor lags the command it should have reached by more
   than half the tolerance: the command never runs ahead of a motor that does not follow,
   so when the link comes back (or a late burst of commands arrives) the motor cannot slew
   into the object.
4. **Force**: the true contact force stays under :func:`force_bound_n`, min(
   ``force_limit_n``, max(1.5 F_ref, F_ref + 0.05 N)) — kept by the setpoint caps, the guard
   on the predicted force, the soft landing, the approach rate and (3); checked on the
   simulator's true force over the fault matrix (``benchmarks/fault_matrix.py``).
5. **Estimate**: a usable estimate above ``force_limit_n``, or above the bound by more than
   :data:`OVER_BOUND_SIGMAS` of its own 1σ, or implausible (non-finite, negative beyond its
   noise, x̂_c outside the beam, or — once the loop holds the setpoint — a jump that
   neither the noise nor the motor's motion explains, :func:`implausible_jump`), is a
   fault that opens the beak.
6. **Link**: when θm leaves the span of the last :data:`TRACKING_WINDOW` commands by more
   than the tracking tolerance for :data:`TRACKING_SAMPLES` samples (lost, late, reordered
   commands, the board's watchdog, a reader that fell behind), or on a board reset or
   stall, the controller resynchronises on θm: it re-approaches from there (approach) or
   opens from there (contact, release).

Plain floats, no NumPy, never raises on a bad sample (a non-finite θm is no evidence and
changes nothing here).
"""

from __future__ import annotations

#: The force bound: max(FORCE_BOUND_RATIO · F_ref, F_ref + FORCE_BOUND_MARGIN_N), at most
#: ``force_limit_n``.
FORCE_BOUND_RATIO = 1.5
FORCE_BOUND_MARGIN_N = 0.05
#: The command may lead θm by this many closing steps (the motor reaches a command two
#: samples after it was computed: one of transport, one of motion).
LEAD_SAMPLES = 3
#: θm is compared with the span of this many last commands.
TRACKING_WINDOW = 4
#: θm outside that span (± tolerance) this many samples in a row is a link fault.
TRACKING_SAMPLES = 2
#: An estimate this many of its 1σ above the force bound opens the beak.
OVER_BOUND_SIGMAS = 3.0
#: An estimate below −(IMPLAUSIBLE_NEGATIVE_N + IMPLAUSIBLE_SIGMAS σ_F) is implausible
#: (the beak only pushes).
IMPLAUSIBLE_NEGATIVE_N = 0.02
IMPLAUSIBLE_SIGMAS = 5.0

#: Once the loop holds the setpoint, an estimate that moves by more than JUMP_SIGMAS of
#: the two estimates' noise, plus what the motor's motion explains (G |Δθm|), plus
#: JUMP_FRACTION of the setpoint, within one sample is implausible (a wild sample that
#: upset the estimator; a contact that is gone).
JUMP_SIGMAS = 6.0
JUMP_FRACTION = 0.1

#: Fault names (``GraspController.fault``).
ESTIMATE_OVER_LIMIT = "estimate_over_limit"
ESTIMATE_IMPLAUSIBLE = "estimate_implausible"
MOTOR_NOT_FOLLOWING = "motor_not_following"


def force_bound_n(force_ref_n: float, force_limit_n: float) -> float:
    """The largest true force a grasp at ``force_ref_n`` may reach [N]:
    min(force_limit_n, max(1.5 F_ref, F_ref + 0.05 N))."""
    b = FORCE_BOUND_RATIO * force_ref_n
    m = force_ref_n + FORCE_BOUND_MARGIN_N
    b = b if b > m else m
    return b if b < force_limit_n else force_limit_n


def estimate_fault(
    force_n: float,
    force_std_n: float,
    contact_point_m: float,
    bound_n: float,
    force_limit_n: float,
    length_m: float,
) -> str:
    """Why a usable estimate must open the beak ("" if it need not).

    ``ESTIMATE_OVER_LIMIT``: F̂ > ``force_limit_n``, or F̂ − 3σ_F > ``bound_n``;
    ``ESTIMATE_IMPLAUSIBLE``: F̂ or x̂_c not finite, F̂ well below zero, x̂_c outside
    (0, L].
    """
    if not (force_n - force_n == 0.0 and contact_point_m - contact_point_m == 0.0):
        return ESTIMATE_IMPLAUSIBLE
    sigma = force_std_n if force_std_n == force_std_n and force_std_n > 0.0 else 0.0
    if force_n < -(IMPLAUSIBLE_NEGATIVE_N + IMPLAUSIBLE_SIGMAS * sigma):
        return ESTIMATE_IMPLAUSIBLE
    if not 0.0 < contact_point_m <= length_m * (1.0 + 1e-9):
        return ESTIMATE_IMPLAUSIBLE
    if force_n > force_limit_n or force_n - OVER_BOUND_SIGMAS * sigma > bound_n:
        return ESTIMATE_OVER_LIMIT
    return ""


def implausible_jump(
    force_n: float,
    previous_force_n: float,
    force_std_n: float,
    previous_std_n: float,
    motion_force_n: float,
    setpoint_n: float,
) -> bool:
    """True if F̂ moved from ``previous_force_n`` by more than the noise of both
    (:data:`JUMP_SIGMAS` σ), the force the motor's motion explains (``motion_force_n``)
    and :data:`JUMP_FRACTION` of the setpoint."""
    a = force_std_n if force_std_n == force_std_n else 0.0
    b = previous_std_n if previous_std_n == previous_std_n else 0.0
    d = force_n - previous_force_n
    d = d if d > 0.0 else -d
    return d > JUMP_SIGMAS * (a * a + b * b) ** 0.5 + motion_force_n + JUMP_FRACTION * setpoint_n


class MotorTracker:
    """Is the board's motor following the commands?

    The motor reaches a command two samples after it was computed, moving linearly from
    the one before, so θm lies within the span of the last few commands; a board that
    does not take them (lost or late lines, its watchdog, a reset) leaves that span.

    Parameters
    ----------
    tolerance_rad : float
        Slack on the span [rad] (encoder resolution, a motor's own lag).
    """

    __slots__ = ("_history", "_outside", "tolerance_rad")

    def __init__(self, tolerance_rad: float) -> None:
        self.tolerance_rad = float(tolerance_rad)
        self._history: list[float] = []
        self._outside = 0

    def reset(self, command_rad: float) -> None:
        """Start over from one command (at a resynchronisation)."""
        self._history = [command_rad]
        self._outside = 0

    def push(self, command_rad: float) -> None:
        """Remember the command just sent."""
        h = self._history
        h.append(command_rad)
        if len(h) > TRACKING_WINDOW:
            del h[0]

    def last_two(self) -> tuple[float, float] | None:
        """The commands sent before the last one and the last one [rad] (None with fewer
        than two)."""
        h = self._history
        return (h[-2], h[-1]) if len(h) >= 2 else None

    def replace_last(self, command_rad: float) -> None:
        """The board kept another command than the last one sent (a late reply): remember
        that one instead."""
        if self._history:
            self._history[-1] = command_rad

    def behind(self, theta_m_rad: float) -> bool:
        """True if the motor lags, in the closing direction, the command it should have
        reached (the one of two samples ago) by more than half the tolerance: a command
        closing further would only pile up ahead of it."""
        h = self._history
        if len(h) < 2 or theta_m_rad - theta_m_rad != 0.0:
            return False
        return theta_m_rad - h[-2] > 0.5 * self.tolerance_rad

    def lost(self, theta_m_rad: float) -> bool:
        """True once θm has been outside the span ± tolerance for ``TRACKING_SAMPLES``
        samples in a row (a full window of commands is needed to judge)."""
        h = self._history
        if len(h) < TRACKING_WINDOW or theta_m_rad - theta_m_rad != 0.0:
            return False
        tol = self.tolerance_rad
        if min(h) - tol <= theta_m_rad <= max(h) + tol:
            self._outside = 0
            return False
        self._outside += 1
        return self._outside >= TRACKING_SAMPLES


def limit_command(
    new_rad: float,
    previous_rad: float,
    theta_m_rad: float,
    close_step_rad: float,
    max_step_rad: float,
    min_angle_rad: float,
    open_angle_rad: float,
    tolerance_rad: float,
    motor_behind: bool = False,
) -> float:
    """``new_rad`` under the invariants: no further closing while the motor lags behind
    (``motor_behind``), the lead over θm in the closing direction (at most
    ``LEAD_SAMPLES`` steps of ``close_step_rad`` plus ``tolerance_rad``; skipped for a
    non-finite θm), the rate (``max_step_rad`` from ``previous_rad``) and the range."""
    if motor_behind and new_rad < previous_rad:
        new_rad = previous_rad
    if theta_m_rad - theta_m_rad == 0.0:
        floor = theta_m_rad - LEAD_SAMPLES * close_step_rad - tolerance_rad
        if new_rad < floor:
            new_rad = floor  # opening toward the motor: the safe direction
    if new_rad > previous_rad + max_step_rad:
        new_rad = previous_rad + max_step_rad
    elif new_rad < previous_rad - max_step_rad:
        new_rad = previous_rad - max_step_rad
    if new_rad > open_angle_rad:
        new_rad = open_angle_rad
    if new_rad < min_angle_rad:
        new_rad = min_angle_rad
    return new_rad


def clamp_angle(angle_rad: float, min_angle_rad: float, open_angle_rad: float) -> float:
    """``angle_rad`` within [min_angle_rad, open_angle_rad]."""
    if angle_rad > open_angle_rad:
        return open_angle_rad
    if angle_rad < min_angle_rad:
        return min_angle_rad
    return angle_rad


__all__ = [
    "ESTIMATE_IMPLAUSIBLE",
    "ESTIMATE_OVER_LIMIT",
    "FORCE_BOUND_MARGIN_N",
    "FORCE_BOUND_RATIO",
    "IMPLAUSIBLE_NEGATIVE_N",
    "IMPLAUSIBLE_SIGMAS",
    "JUMP_FRACTION",
    "JUMP_SIGMAS",
    "LEAD_SAMPLES",
    "MOTOR_NOT_FOLLOWING",
    "OVER_BOUND_SIGMAS",
    "TRACKING_SAMPLES",
    "TRACKING_WINDOW",
    "MotorTracker",
    "clamp_angle",
    "estimate_fault",
    "force_bound_n",
    "implausible_jump",
    "limit_command",
]
