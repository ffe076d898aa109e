"""Many recordings at once: each with its own configuration, in parallel, one summary each.

:func:`estimate_files` runs :func:`~beaksense.runner.estimate_file` over a list of files,
sequentially, in a pool of processes (``jobs``), or as a dask bag (``scheduler="dask"``,
the ``[dask]`` extra: the current dask scheduler or distributed client, e.g. a cluster).
Each recording is estimated with the configuration it carries, checked against the user's
(:func:`beaksense.io.provenance.check_config_agrees`). ``beaksense estimate LOG...`` uses it.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from beaksense.config import SensorConfig
from beaksense.errors import BeaksenseError, BeaksenseWarning, UsageError
from beaksense.extras import require
from beaksense.io.formats import recorded_config
from beaksense.io.provenance import check_config_agrees
from beaksense.runner import FILE_MODES, FileRun, estimate_file

#: How :func:`estimate_files` runs the files.
SCHEDULERS: tuple[str, ...] = ("processes", "dask")


@dataclass(frozen=True)
class BatchOptions:
    """What every file of a batch is estimated with (see :func:`estimate_files`)."""

    user_cfg: SensorConfig | None = None
    force: bool = False
    mode: str = "blocks"
    gravity_compensation: bool = True
    threshold_nm: float | None = None
    #: The samples topic (or its namespace) of MCAP and rosbag2 recordings; None: the default.
    topic: str | None = None


def resolve_config(
    path: str | Path, user_cfg: SensorConfig | None, force: bool = False
) -> tuple[SensorConfig, list[str], bool]:
    """The configuration to estimate ``path`` with, the warnings raised while choosing it
    (a ``--force``\\ d disagreement), and whether the recording carries a configuration.

    Without one, the configuration's ``source`` says so ("... (the recording carries
    none)").

    Raises
    ------
    beaksense.errors.ConfigError
        ``user_cfg`` disagrees with the recording's sensor keys and ``force`` is false.
    """

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", BeaksenseWarning)
        own = recorded_config(path)
        cfg = check_config_agrees(own, user_cfg, force=force)
    notes = [str(w.message) for w in caught if issubclass(w.category, BeaksenseWarning)]
    if own is None:
        cfg = replace(cfg, source=f"{cfg.source} (the recording carries none)")
    return cfg, notes, own is not None


def run_file(
    path: str | Path, options: BatchOptions, **outputs: Any
) -> tuple[SensorConfig, FileRun, list[str]]:
    """(configuration, :class:`~beaksense.runner.FileRun`, warnings) of one recording;
    ``outputs`` go to :func:`~beaksense.runner.estimate_file` (``out_mcap``, ``keep``,
    ``samples_path``). The outputs record the configuration only if the recording carries
    one or ``--config`` gave one: a file without one never gets the prototype's as if it
    were recorded."""
    cfg, notes, recorded = resolve_config(path, options.user_cfg, options.force)
    run = estimate_file(
        path,
        cfg,
        options.mode,
        gravity_compensation=options.gravity_compensation,
        threshold_nm=options.threshold_nm,
        config_recorded=recorded or options.user_cfg is not None,
        topic=options.topic,
        **outputs,
    )
    return cfg, run, notes


def summarize_file(path: str | Path, options: BatchOptions) -> dict[str, Any]:
    """One recording of a batch as a JSON-ready summary: ``path``, ``samples``, ``config``
    (its source), ``method``, ``events`` (the events JSON, docs/log-format.md) and
    ``warnings``; ``{"path", "error", "warnings"}`` when it cannot be estimated."""
    try:
        cfg, run, notes = run_file(path, options)
    except BeaksenseError as exc:
        return {"path": str(path), "error": str(exc), "warnings": []}
    return {
        "path": str(path),
        "samples": run.n_samples,
        "config": cfg.source,
        "method": cfg.estimator.method,
        "events": [e.to_json() for e in run.events],
        "warnings": notes,
    }


def estimate_files(
    paths: Sequence[str | Path],
    options: BatchOptions | None = None,
    *,
    jobs: int = 1,
    scheduler: str = "processes",
    dask_scheduler: str | None = None,
    progress: Callable[[Iterable[Any]], Iterable[Any]] | None = None,
) -> list[dict[str, Any]]:
    """Estimate every recording of ``paths``; one summary each (:func:`summarize_file`),
    in the order of ``paths``. A file that fails gives an ``error`` entry, the others go on.

    Parameters
    ----------
    paths : sequence of paths
    options : BatchOptions, optional
        The user's configuration (None: each recording's own), ``force``, reading mode,
        gravity compensation and threshold.
    jobs : int
        With ``scheduler="processes"``: this many worker processes (1: in this process).
    scheduler : str
        ``"processes"`` or ``"dask"`` (a dask bag of the files, one partition per file).
    dask_scheduler : str, optional
        Passed to dask's ``compute`` (``"threads"``, ``"processes"``, ``"sync"``); None for
        dask's default or the active distributed client.
    progress : callable, optional
        Wraps the sequential loop (a progress bar).

    Raises
    ------
    UsageError
        An unknown scheduler or mode, or ``jobs`` < 1.
    beaksense.errors.MissingExtraError
        ``scheduler="dask"`` without dask (``pip install 'beaksense[dask]'``).
    """
    options = options or BatchOptions()
    if scheduler not in SCHEDULERS:
        raise UsageError(f"scheduler {scheduler!r} is not one of {', '.join(SCHEDULERS)}")
    if options.mode not in FILE_MODES:
        raise UsageError(f"mode {options.mode!r} is not one of {', '.join(FILE_MODES)}")
    if jobs < 1:
        raise UsageError(f"jobs = {jobs} must be >= 1")
    paths = [Path(p) for p in paths]
    if scheduler == "dask":
        bag = require("dask.bag", "scheduler='dask'")
        items = bag.from_sequence(paths, npartitions=max(1, len(paths)))
        return list(items.map(summarize_file, options).compute(scheduler=dask_scheduler))
    if jobs > 1 and len(paths) > 1:
        # start-up: multiprocessing costs tens of ms, and a single job needs none
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=min(jobs, len(paths))) as pool:
            return list(pool.map(summarize_file, paths, [options] * len(paths)))
    loop = progress(paths) if progress is not None else paths
    return [summarize_file(p, options) for p in loop]
