"""The grasp controller's tuning constants (:class:`beaksense.control.grasp.GraspController`).

Each is a named value with the reason for it; none is a configuration key (the
``[control]`` keys are in :mod:`beaksense.control.settings`). Chosen on the tuning grid of
``benchmarks/control_grid.py`` (contact points 110–270 mm, seeds from 0), never on its
held-out points and seeds.
"""

from __future__ import annotations

#: The approach and the release speed up from rest to their rate over this time [s] (a rate
#: step would ring the beam, raise the free-motion residue the impact detector sees, and on
#: a release jolt the held object: +13 % of the force for a 0.5 rad/s step).
APPROACH_RAMP_S = 0.1
#: Until the first usable estimate, the approach continues while the force estimate is
#: below this [N] (twice the pipeline's default release force, 0.03 N).
CONFIRM_FORCE_N = 0.06
#: ... and below this fraction of the setpoint (a light setpoint is not passed blind),
#: with a finite estimate, for at most CONFIRM_S after the impact [s].
CONFIRM_SETPOINT_FRACTION = 0.5
CONFIRM_S = 0.1
#: Hold speed: the loop's time constant grows this many times once the filtered force has
#: stayed within ±HOLD_BAND of the setpoint for HOLD_SAMPLES samples; it drops back to τ as
#: soon as the mean error passes ±FAST_BAND or the setpoint changes (both on the error's
#: running mean over ~HOLD_SAMPLES samples: one noisy estimate does not speed the loop up).
HOLD_SLOWDOWN = 4.0
HOLD_BAND = 0.025
HOLD_SAMPLES = 10
FAST_BAND = 0.08
#: The hold and fast bands are at least these many standard deviations of the filtered
#: force estimate (σ_F̄ = σ_F √(g/(2 − g)) for the low-pass of gain g per sample): at a light
#: setpoint the estimate's own noise, not the relative band, decides (0.1 N: σ_F ≈ 8 mN,
#: σ_F̄ ≈ 3 mN against a ±2.5 % band of 2.5 mN).
HOLD_SIGMAS = 2.0
FAST_SIGMAS = 4.0
#: Near the hub (where the contact-mode damper acts) a setpoint under this [N] is
#: regulated with the loop's time constant scaled by 1 + w (LIGHT_FORCE_N / F_ref − 1),
#: w the beam's share of the plant's compliance (1 with a rigid servo and object).
LIGHT_FORCE_N = 0.1
#: An estimate whose 1σ exceeds max(UNUSABLE_STD_FRACTION F_ref, UNUSABLE_STD_FLOOR_N) is
#: too uncertain to regulate on: the command holds as on an invalid one (after a wild
#: sample the tracking estimator may lose the point and say so: σ_F of 45 mN at 0.4 N).
UNUSABLE_STD_FRACTION = 0.1
UNUSABLE_STD_FLOOR_N = 0.01
#: The gain schedule takes the object's compliance at its estimate less this many σ.
COMPLIANCE_SIGMAS = 2.0
#: When the object's compliance estimate lowers the plant gain G at x̂_c below the gain
#: without the object over this ratio (the loop's speed steps up by as much), the
#: engagement ramp restarts from the force then, over periods of the mode with the object
#: (:mod:`beaksense.control.engage`); once a contact.
REENGAGE_GAIN_RATIO = 4.0
#: Soft landing: in contact the command closes at most at max_rate · min(1, F̂ / this) [N]
#: (at least at the approach rate), so a light or lost contact is not closed on at speed.
SOFT_LANDING_FORCE_N = 0.05
#: ... on a lower bound of the force, min(F̂, F̄) less this many σ_F.
SOFT_LANDING_SIGMAS = 1.0
#: Fraction of ``force_limit_n`` the predicted force may reach (the guard's margin).
GUARD_FRACTION = 0.9

__all__ = [
    "APPROACH_RAMP_S",
    "COMPLIANCE_SIGMAS",
    "CONFIRM_FORCE_N",
    "CONFIRM_S",
    "CONFIRM_SETPOINT_FRACTION",
    "FAST_BAND",
    "FAST_SIGMAS",
    "GUARD_FRACTION",
    "HOLD_BAND",
    "HOLD_SAMPLES",
    "HOLD_SIGMAS",
    "HOLD_SLOWDOWN",
    "LIGHT_FORCE_N",
    "REENGAGE_GAIN_RATIO",
    "SOFT_LANDING_FORCE_N",
    "SOFT_LANDING_SIGMAS",
    "UNUSABLE_STD_FLOOR_N",
    "UNUSABLE_STD_FRACTION",
]
