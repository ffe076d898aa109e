"""numba compilation of the co-rotational beam's kernels, cached on disk as one family.

The kernels (:mod:`beaksense.sim.corotational_kernel`, which steps, and the functions it
calls: :mod:`beaksense.sim.corotational_geometry`, :mod:`beaksense.sim.corotational_band`)
are decorated with :func:`kernel`. With numba installed (``pip install beaksense[fast]``)
each is compiled on first use with ``cache=True``, so later processes load the machine code
from the cache beside the module instead of compiling; without numba it stays plain
Python (``HAVE_NUMBA`` False). Either way the plain Python function is the compiled one's
``py_func``.

A compiled function holds the machine code of the kernels it calls, and numba checks a
cached function only against its own source file. Every kernel's cache is therefore also
stamped with the digest of all the family's files (:data:`FAMILY_FILES`,
:func:`family_digest`): a change to any of them recompiles every kernel, as when they were
one file.
"""

from __future__ import annotations

import contextlib
import hashlib
from pathlib import Path
from typing import Any

#: The files of the kernel family, beside this module: a change to one recompiles all.
FAMILY_FILES: tuple[str, ...] = (
    "corotational_jit.py",
    "corotational_band.py",
    "corotational_geometry.py",
    "corotational_kernel.py",
)


def family_digest(directory: Path | None = None) -> str:
    """SHA-256 of the names and contents of :data:`FAMILY_FILES` in ``directory`` (default:
    this module's); a file that cannot be read counts by its name alone."""
    here = Path(__file__).resolve().parent if directory is None else directory
    digest = hashlib.sha256()
    for name in FAMILY_FILES:
        digest.update(name.encode())
        with contextlib.suppress(OSError):
            digest.update(hashlib.sha256((here / name).read_bytes()).digest())
    return digest.hexdigest()


try:  # pragma: no cover - depends on the environment
    import numba

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - depends on the environment
    HAVE_NUMBA = False

_DIGEST = family_digest()


def _stamp_with_family(dispatcher: Any) -> None:
    """Add the family's digest to the source stamp of ``dispatcher``'s on-disk cache (its
    index is dropped when the stamp differs). A numba whose cache lacks these parts keeps
    its own per-file stamp."""
    cache_file: Any = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
    stamp = getattr(cache_file, "_source_stamp", None)
    if stamp is not None:
        cache_file._source_stamp = (stamp, _DIGEST)


def kernel(func: Any) -> Any:
    """``func`` compiled by numba (``cache=True``, ``nogil=True``, the cache stamped with
    the family's digest), or ``func`` itself without numba."""
    if not HAVE_NUMBA:  # pragma: no cover - depends on the environment
        return func
    dispatcher = numba.njit(cache=True, nogil=True)(func)
    _stamp_with_family(dispatcher)
    return dispatcher


__all__ = ["FAMILY_FILES", "HAVE_NUMBA", "family_digest", "kernel"]
