"""Which step loop marches the linear simulator: the pure one (Python over banded
LAPACK/BLAS calls, always available) or the one compiled by numba
(:mod:`beaksense.sim.compiled_kernel`, the optional ``fast`` extra), by name or by the
work of a run.
"""

from __future__ import annotations

import functools
import importlib.util
import sys

from beaksense.errors import SimulationError

#: Names accepted by ``run_kernel(kernel=...)`` and ``IntegratorParams.kernel``.
KERNELS = ("auto", "python", "compiled")


@functools.cache
def compiled_march():
    """The compiled march function, or the reason it cannot be had (a str)."""
    if importlib.util.find_spec("numba") is None:
        return "numba is not installed (pip install 'beaksense[fast]')"
    try:
        from beaksense.sim.compiled_kernel import march
    except ImportError as exc:  # numba present but unusable (e.g. a NumPy it does not support)
        return f"numba cannot be imported: {exc}"
    return march


#: Work [DOF × steps] of one run below which numba's one-off start-up in a fresh process
#: (import, loading the cached machine code: ≈ 0.3 s of CPU) costs more than the compiled
#: kernel saves over the pure one (≈ 0.085 µs per DOF and step): measured 3.0e6–4.0e6 on
#: the prototype at 60–240 elements; ``benchmarks/bench_sim.py`` reports both costs.
COMPILED_BREAK_EVEN_DOF_STEPS = 3.5e6


def kernel_for_one_run(dof_steps: float) -> str:
    """The kernel for a process that runs a single simulation of ``dof_steps`` DOF × steps.

    ``"compiled"`` when numba is installed and either it is already imported (its start-up
    is paid) or the run is long enough to repay it (:data:`COMPILED_BREAK_EVEN_DOF_STEPS`);
    else ``"python"``. Used by ``beaksense simulate --kernel auto``; it does not import
    numba.
    """
    if importlib.util.find_spec("numba") is None:
        return "python"
    if "numba" in sys.modules or dof_steps >= COMPILED_BREAK_EVEN_DOF_STEPS:
        return "compiled"
    return "python"


def resolve_kernel(kernel: str = "auto") -> str:
    """The kernel that ``kernel`` selects: ``"python"`` or ``"compiled"``.

    ``"auto"`` is ``"compiled"`` when numba can be imported (importing it the first time),
    else ``"python"``.

    Raises
    ------
    SimulationError
        An unknown name, or ``"compiled"`` without a usable numba.
    """
    if kernel not in KERNELS:
        raise SimulationError(f"kernel = {kernel!r} must be one of {', '.join(KERNELS)}")
    if kernel == "python":
        return "python"
    march = compiled_march()
    if isinstance(march, str):
        if kernel == "compiled":
            raise SimulationError(f"kernel = 'compiled' is unavailable: {march}")
        return "python"
    return "compiled"


__all__ = [
    "COMPILED_BREAK_EVEN_DOF_STEPS",
    "KERNELS",
    "compiled_march",
    "kernel_for_one_run",
    "resolve_kernel",
]
