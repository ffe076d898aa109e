"""Work-size limits: a command refuses at once a plan larger than its limit.

Every command whose work grows with counts the user gives (seeds, grids, durations)
counts its planned work arithmetically, before building the plan, and refuses a count
beyond the limit below with a :class:`~beaksense.errors.WorkSizeError` that gives the
planned size and the limit; ``--force`` runs it anyway (except a free motion longer than
:data:`MAX_FREE_MOTION_SAMPLES`, which would change nothing). The limits are far above any
study the project runs (its largest, ``beaksense reproduce``, stays under a tenth of each)
and far below what exhausts a workstation's memory or a day of CPU.
"""

from __future__ import annotations

from beaksense.errors import WorkSizeError

#: ``beaksense sweep``: tasks (designs × contact points × seeds); a task is one simulated
#: grasp and its estimate, about a second of CPU, and a row of the output in memory.
MAX_SWEEP_TASKS = 100_000
#: ``beaksense control-report``: closed-loop runs (contact points × setpoints × seeds and
#: the step and moving-object runs), 0.2–0.5 s of CPU each.
MAX_CONTROL_RUNS = 100_000
#: ``beaksense simulate``: the simulator's work, finite-element nodes × internal steps
#: (2 (elements + 1) × duration / step); 10¹⁰ is about an hour of CPU.
MAX_SIMULATION_WORK = 1e10
#: ``beaksense design`` and ``optimise``: samples of ``--free-motion-s`` over which the
#: auto-zero's weights are computed one by one (a day at 200 Hz); no ``--force``: the
#: offsets' memory (``offset_memory_s``, seconds) forgets all but the last few anyway.
MAX_FREE_MOTION_SAMPLES = 20_000_000
#: ``beaksense validate``: estimator runs (records × methods × (noise seeds + 1));
#: counted once the set (the input) is read, before any run is planned.
MAX_VALIDATION_RUNS = 100_000
#: ``beaksense validity``: cells of the validity map (contact points × load steps), one
#: large-deflection solve each.
MAX_VALIDITY_CELLS = 1_000_000


def check_work_size(what: str, planned: float, limit: float, unit: str, force: bool | None) -> None:
    """Refuse a plan of ``planned`` units of work beyond ``limit`` unless ``force``.

    Parameters
    ----------
    what
        The command or its option, e.g. ``"sweep SPEC.toml"``; the message starts with it.
    planned
        The work planned, counted arithmetically (never by building the plan).
    limit
        The module's limit for this kind of work.
    unit
        What is counted, plural (``"tasks"``).
    force
        Run it anyway (``--force``); None where no ``--force`` can (the message then
        offers none).

    Raises
    ------
    WorkSizeError
        ``planned`` > ``limit`` and not ``force``.
    """
    if planned > limit and not force:
        hint = "" if force is None else "; give --force to run it anyway"
        raise WorkSizeError(
            f"{what}: {planned:.6g} {unit} planned, more than the limit of {limit:.6g} "
            f"(beaksense.worksize){hint}"
        )
