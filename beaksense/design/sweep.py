"""Monte-Carlo sweeps: the FE simulator and the estimator over designs × contact points ×
noise seeds, serially or on a Dask cluster, with the same results.

A sweep is a TOML specification (:func:`load_spec`)::

    [sweep]
    contact_points_mm = [90, 150, 210, 270]
    seeds = 10              # seeds first_seed .. first_seed + seeds − 1
    first_seed = 0
    noise = "typical"       # as `beaksense simulate --noise`
    push_deg = 10.0         # motor push past first contact

    [[design]]
    name = "prototype"      # no tables: the prototype

    [[design]]
    name = "carbon"
    config = "carbon.toml"  # a configuration file (relative to the spec) ...
    [design.gauges]         # ... and/or tables that override it
    x2_m = 0.06

Each task (design, contact point, seed) simulates the paper's grasp with the FE model
(:func:`beaksense.sim.scenarios.simulate_grasp`; the sensor model seeded with the task's
seed), runs the configured estimator (:func:`beaksense.estimation.pipeline.run_batch`)
and returns one row: the truth, the settled estimate, its reason and the predicted 1σ of
:mod:`beaksense.design.accuracy` (with the auto-zero's offsets after the free motion up to
the first contact). A task depends on nothing but its inputs, so the rows
are the same whichever machine runs it: serially, on a local Dask cluster or on a remote
one (``scheduler`` = its address).

On Dask the tasks go out in batches, in task order, each holding 1/(:data:`GUIDED_SHARE`
× workers) of the tasks not yet sent (guided self-scheduling: Polychronopoulos & Kuck,
"Guided self-scheduling: a practical scheduling scheme for parallel supercomputers",
IEEE Trans. Computers 1987): a batch runs its tasks one after the other in a worker, so
the scheduler's per-future cost (about 10 ms with serialisation and the round trip) is
paid per batch, not per task, while the batches shrink to single tasks at the end, so
that no worker waits long for the last one (equal batches left up to half a batch's time
idle at the end: 0.3 s of a 2.9 s sweep of 200 tasks of 23 ms on 2 workers). A batch lost
as a whole (a worker that dies) sends its tasks out again one by one.

Robustness: a task that raises is retried (``retries`` times) and, if it still fails,
reported as a row with ``status = "failed"`` and the error, never fatal. Finished rows are
written in small Parquet part files next to the output as they arrive
(``OUT.parts/``); an interrupted sweep resumes from them (finished tasks are skipped),
and the final output is written once every task has a row, in task order.
"""

from __future__ import annotations

import math
import shutil
import traceback
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from beaksense import __version__
from beaksense.config import config_from_mapping, parse_toml
from beaksense.design.accuracy import (
    NoiseLevels,
    auto_zero_offset_covariance,
    predicted_errors,
    sensor_model_from_name,
)
from beaksense.errors import ConfigError, UsageError
from beaksense.estimation.pipeline import run_batch as estimate_batch
from beaksense.extras import require
from beaksense.sim.scenarios import simulate_grasp
from beaksense.sim.simulator import SimulationParams
from beaksense.worksize import MAX_SWEEP_TASKS, check_work_size

#: Rows per part file written while the sweep runs.
PART_ROWS = 8
#: Each Dask batch holds 1/(GUIDED_SHARE × workers) of the tasks not yet sent (module
#: docstring): the first ones carry most of the work, the last ones a task each.
GUIDED_SHARE = 2
#: An event detected more than this before the first contact is a false alarm [s].
FALSE_ALARM_MARGIN_S = 0.02


@dataclass(frozen=True)
class SweepTask:
    """One simulation of a sweep (plain, picklable values).

    Attributes
    ----------
    design : str
        Design name.
    config : dict
        The design's configuration as a TOML mapping (``config_from_mapping``).
    contact_point_m : float
    seed : int
    noise : str
        Noise model (preset or key=value pairs).
    push_rad : float
    """

    design: str
    config: dict[str, Any]
    contact_point_m: float
    seed: int
    noise: str
    push_rad: float

    @property
    def key(self) -> str:
        """Unique task key: ``design/x_c in µm/seed``."""
        return f"{self.design}/{round(self.contact_point_m * 1e6)}/{self.seed}"


@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep specification (see the module docstring)."""

    designs: dict[str, dict[str, Any]]
    contact_points_m: tuple[float, ...]
    seeds: tuple[int, ...]
    noise: str = "typical"
    push_rad: float = math.radians(10.0)
    source: str = "<spec>"

    @property
    def task_count(self) -> int:
        """The number of tasks, designs × contact points × seeds (without listing them)."""
        return len(self.designs) * len(self.contact_points_m) * len(self.seeds)

    def tasks(self) -> list[SweepTask]:
        """Every task, designs × contact points × seeds, in that order."""
        return [
            SweepTask(name, cfg, a, s, self.noise, self.push_rad)
            for name, cfg in self.designs.items()
            for a in self.contact_points_m
            for s in self.seeds
        ]


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in base.items()}
    for k, v in over.items():
        if isinstance(v, dict):
            out.setdefault(k, {}).update(v)
        else:
            out[k] = v
    return out


def spec_from_mapping(
    data: dict[str, Any],
    source: str = "<spec>",
    base: Path | None = None,
    force: bool = False,
) -> SweepSpec:
    """Build a :class:`SweepSpec` from a parsed TOML mapping, checking every key.

    The number of tasks (designs × contact points × seeds) is counted before any is
    planned: beyond :data:`beaksense.worksize.MAX_SWEEP_TASKS` it is refused unless
    ``force``.

    Raises
    ------
    ConfigError
        A missing or unknown key, a bad value, or a design configuration that is not valid
        (named with the file and the design).
    beaksense.errors.WorkSizeError
        More tasks than :data:`~beaksense.worksize.MAX_SWEEP_TASKS` and not ``force``.
    """

    known_top = {"sweep", "design"}
    for key in data:
        if key not in known_top:
            raise ConfigError(f"{source}: unknown table [{key}] (known: sweep, design)")
    sweep = data.get("sweep")
    if not isinstance(sweep, dict):
        raise ConfigError(f"{source}: missing [sweep] table")
    known = {"contact_points_mm", "seeds", "first_seed", "noise", "push_deg"}
    for key in sweep:
        if key not in known:
            raise ConfigError(f"{source}: unknown key {key!r} in [sweep] ({', '.join(known)})")
    points = sweep.get("contact_points_mm")
    if not isinstance(points, list) or not points:
        raise ConfigError(f"{source}: [sweep] contact_points_mm must be a non-empty list")
    try:
        points_m = tuple(float(p) * 1e-3 for p in points)
        seeds = int(sweep.get("seeds", 1))
        first = int(sweep.get("first_seed", 0))
        push = math.radians(float(sweep.get("push_deg", 10.0)))
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{source}: [sweep] has a non-numeric value ({exc})") from None
    if seeds < 1:
        raise ConfigError(f"{source}: [sweep] seeds = {seeds} must be >= 1")
    noise = str(sweep.get("noise", "typical"))

    try:
        sensor_model_from_name(noise)
    except UsageError as exc:
        raise ConfigError(f"{source}: [sweep] noise: {exc}") from None
    entries = data.get("design")
    if not isinstance(entries, list) or not entries:
        raise ConfigError(f"{source}: no [[design]] entry")
    check_work_size(
        f"{source}: {len(entries)} designs × {len(points_m)} contact points × {seeds} seeds",
        len(entries) * len(points_m) * seeds,
        MAX_SWEEP_TASKS,
        "tasks",
        force,
    )
    designs: dict[str, dict[str, Any]] = {}
    for i, entry in enumerate(entries):
        if not isinstance(entry, dict):
            raise ConfigError(f"{source}: [[design]] #{i + 1} must be a table")
        name = entry.get("name")
        if not isinstance(name, str) or not name or "/" in name:
            raise ConfigError(f"{source}: [[design]] #{i + 1} needs a name (no '/')")
        if name in designs:
            raise ConfigError(f"{source}: design {name!r} appears twice")
        mapping: dict[str, Any] = {}
        if "config" in entry:
            path = Path(entry["config"])
            if base is not None and not path.is_absolute():
                path = base / path
            try:
                text = path.read_text(encoding="utf-8")
            except FileNotFoundError:
                raise ConfigError(f"{source}: design {name!r}: config {path} not found") from None
            except (OSError, UnicodeDecodeError) as exc:
                raise ConfigError(f"{source}: design {name!r}: config {path}: {exc}") from None
            mapping = parse_toml(text, f"{source}: design {name!r}: {path}")
        tables = {k: v for k, v in entry.items() if k not in ("name", "config")}
        mapping = _merge(mapping, tables)
        for section in ("beam", "gauges", "estimator"):
            mapping.setdefault(section, {})
        cfg = config_from_mapping(mapping, source=f"{source} design {name!r}")
        L = cfg.length_m
        x2 = cfg.gauges.x2_m
        for a in points_m:
            if not x2 < a <= L:
                raise ConfigError(
                    f"{source}: contact point {a * 1e3:g} mm outside design {name!r}'s grasp "
                    f"zone ({x2 * 1e3:g}, {L * 1e3:g}] mm"
                )
        designs[name] = mapping
    return SweepSpec(designs, points_m, tuple(range(first, first + seeds)), noise, push, source)


def load_spec(path: str | Path, force: bool = False) -> SweepSpec:
    """Read a sweep specification TOML (see the module docstring); ``force`` accepts more
    tasks than :data:`beaksense.worksize.MAX_SWEEP_TASKS`.

    Raises
    ------
    ConfigError
        Unreadable file or a bad key (the message names the file).
    beaksense.errors.WorkSizeError
        More tasks than the limit and not ``force``.
    """
    p = Path(path)
    try:
        data = parse_toml(p.read_text(encoding="utf-8"), str(p))
    except FileNotFoundError:
        raise ConfigError(f"{p}: sweep specification not found") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{p}: not UTF-8 text ({exc.reason} at byte {exc.start}): not a sweep specification"
        ) from None
    except IsADirectoryError:
        raise ConfigError(f"{p}: is a directory, expected a sweep specification") from None
    return spec_from_mapping(data, str(p), p.parent, force)


def run_task(task: SweepTask) -> dict[str, Any]:
    """Simulate one grasp and estimate it: the task's row (see the module docstring)."""

    cfg = config_from_mapping(task.config, source=task.design)
    sensors = sensor_model_from_name(task.noise)
    sensors = replace(sensors, seed=task.seed)
    sim = simulate_grasp(
        cfg, task.contact_point_m, task.push_rad, params=SimulationParams(sensors=sensors)
    )
    result = estimate_batch(cfg, sim.recording)
    force = sim.final_force_n
    noise = NoiseLevels.from_sensor_model(sensors)
    offsets = auto_zero_offset_covariance(cfg, noise, sim.first_contact_time_s)
    sx, sf = predicted_errors(
        cfg,
        noise,
        task.contact_point_m,
        force,
        offset_covariance_nm2=offsets,
        free_motion_s=sim.first_contact_time_s,
    )
    row: dict[str, Any] = {
        "key": task.key,
        "design": task.design,
        "contact_point_m": task.contact_point_m,
        "seed": task.seed,
        "method": cfg.estimator.method,
        "true_force_n": force,
        "events": len(result.events),
        "false_alarms": 0,
        "estimate_point_m": math.nan,
        "estimate_force_n": math.nan,
        "valid": False,
        "reason": "no_event",
        "predicted_point_std_m": float(sx),
        "predicted_force_std_n": float(sf),
    }
    # the event of the grasp: the first one detected from first contact on (earlier ones
    # are false alarms in free motion, counted)
    t_contact = sim.first_contact_time_s if sim.first_contact_time_s is not None else 0.0
    grasp = [e for e in result.events if e.impact_time_s >= t_contact - FALSE_ALARM_MARGIN_S]
    row["false_alarms"] = len(result.events) - len(grasp)
    if grasp:
        e = grasp[0]
        row["valid"] = bool(e.valid)
        row["reason"] = e.reason
        if e.contact_point_m is not None:
            row["estimate_point_m"] = float(e.contact_point_m)
        if e.force_n is not None:
            row["estimate_force_n"] = float(e.force_n)
    return row


@dataclass
class SweepReport:
    """What a sweep did.

    Attributes
    ----------
    rows : list of dict
        One row per task, in task order.
    ran, resumed : int
        Tasks run now, and rows taken from the part files of an earlier run.
    retried : dict of str -> int
        Task key -> failed attempts before it succeeded (or was given up).
    failed : dict of str -> str
        Task key -> the last error of a task that failed every attempt.
    """

    rows: list[dict[str, Any]]
    ran: int = 0
    resumed: int = 0
    retried: dict[str, int] = field(default_factory=dict)
    failed: dict[str, str] = field(default_factory=dict)


def parts_dir(out_path: Path) -> Path:
    """Directory of the part files of ``out_path`` (``OUT.parts``)."""
    return out_path.with_name(out_path.name + ".parts")


def _parquet():

    return require("pyarrow.parquet", "the sweep's Parquet output")


def _read_rows(path: Path) -> dict[str, dict[str, Any]]:
    pq = _parquet()

    try:
        return {row["key"]: row for row in pq.read_table(path).to_pylist()}
    except Exception:  # not a sweep output: everything runs again
        return {}


def _read_parts(directory: Path) -> dict[str, dict[str, Any]]:
    pq = _parquet()

    rows: dict[str, dict[str, Any]] = {}
    if not directory.is_dir():
        return rows
    for part in sorted(directory.glob("part-*.parquet")):
        try:
            table = pq.read_table(part)
        except Exception:  # a part cut short by the interruption: its tasks run again
            continue
        for row in table.to_pylist():
            rows[row["key"]] = row
    return rows


#: Key of the Parquet schema metadata that marks a file as a beaksense sweep's results.
SWEEP_METADATA_KEY = b"beaksense.sweep"


def is_sweep_output(path: str | Path) -> bool:
    """Whether ``path`` holds a beaksense sweep's results (which a new run may resume and
    replace), as opposed to any other file."""
    pq = _parquet()
    try:
        schema = pq.read_schema(path)
    except Exception:  # not Parquet at all
        return False
    if SWEEP_METADATA_KEY in (schema.metadata or {}):
        return True
    return {"key", "design", "contact_point_m", "seed", "status"} <= set(schema.names)


def _write_rows(path: Path, rows: list[dict[str, Any]]) -> None:
    pq = _parquet()
    import pyarrow as pa

    table = pa.Table.from_pylist(rows)
    meta = dict(table.schema.metadata or {})
    meta[SWEEP_METADATA_KEY] = b"1"
    meta[b"beaksense.version"] = __version__.encode()
    tmp = path.with_name(path.name + ".tmp")
    pq.write_table(table.replace_schema_metadata(meta), tmp)
    tmp.replace(path)


def _failed_row(task: SweepTask, error: str) -> dict[str, Any]:
    return {
        "key": task.key,
        "design": task.design,
        "contact_point_m": task.contact_point_m,
        "seed": task.seed,
        "status": "failed",
        "error": error,
    }


class _PartWriter:
    def __init__(self, directory: Path) -> None:
        self.directory = directory
        directory.mkdir(parents=True, exist_ok=True)
        self.pending: list[dict[str, Any]] = []
        self.count = len(list(directory.glob("part-*.parquet")))

    def add(self, row: dict[str, Any]) -> None:
        self.pending.append(row)
        if len(self.pending) >= PART_ROWS:
            self.flush()

    def flush(self) -> None:
        if self.pending:
            _write_rows(self.directory / f"part-{self.count:06d}.parquet", self.pending)
            self.count += 1
            self.pending = []


def _error_text(exc: BaseException) -> str:
    last = traceback.format_exception_only(type(exc), exc)[-1].strip()
    return last[:500]


def _run_serial(
    tasks: list[SweepTask], fn: Callable[[SweepTask], dict], retries: int
) -> Iterable[tuple[SweepTask, dict | None, int, str | None]]:
    for task in tasks:
        errors = 0
        last = None
        while errors <= retries:
            try:
                yield task, fn(task), errors, None
                break
            except Exception as exc:
                errors += 1
                last = _error_text(exc)
        else:
            yield task, None, errors, last


def run_batch(
    tasks: list[SweepTask], fn: Callable[[SweepTask], dict], retries: int
) -> list[tuple[SweepTask, dict | None, int, str | None]]:
    """Run ``tasks`` one after the other, each with its retries, as :func:`_run_serial` does
    (the body of one Dask batch)."""
    return list(_run_serial(tasks, fn, retries))


def batches(tasks: list[SweepTask], n_workers: int) -> list[list[SweepTask]]:
    """``tasks`` cut into runs of consecutive tasks, each of ⌈R / (:data:`GUIDED_SHARE` ×
    ``n_workers``)⌉ tasks, R those not yet in a run: sizes that never grow, the last ones
    single tasks (about 2 W ln(n / 2W) + 2 W runs for n tasks on W workers)."""
    share = max(1, GUIDED_SHARE * max(1, n_workers))
    out, start, n = [], 0, len(tasks)
    while start < n:
        size = -(-(n - start) // share)  # ⌈R / share⌉ ≥ 1
        out.append(tasks[start : start + size])
        start += size
    return out


def _run_dask(
    tasks: list[SweepTask],
    fn: Callable[[SweepTask], dict],
    retries: int,
    scheduler: str | None,
    workers: int | None,
) -> Iterable[tuple[SweepTask, dict | None, int, str | None]]:

    distributed = require("distributed", "beaksense sweep on Dask (use --serial without it)")
    Client, LocalCluster = distributed.Client, distributed.LocalCluster
    as_completed = distributed.as_completed
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(
            n_workers=workers or 1,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",
        )
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError, distributed.TimeoutError) as exc:  # asyncio's on 3.10
            raise UsageError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
    try:
        n_workers = max(1, sum(client.nthreads().values()))
        by_key: dict[str, tuple[list[SweepTask], int]] = {}
        futures = []
        for i, batch in enumerate(batches(tasks, n_workers)):
            key = f"beaksense-batch-{i}-{batch[0].key}"
            by_key[key] = (batch, 0)
            futures.append(client.submit(run_batch, batch, fn, retries, key=key, pure=False))
        pool = as_completed(futures)
        for future in pool:
            batch, lost = by_key.pop(future.key)
            if future.status == "finished":
                for task, row, errors, error in future.result():
                    yield task, row, errors + lost, error
                continue
            # the batch as a whole was lost (its worker died): each task again on its own,
            # counting the loss as one failed attempt
            lost_exc = future.exception()
            for task in batch:
                if lost + 1 <= retries:
                    key = f"beaksense-{task.key}-retry{lost + 1}"
                    by_key[key] = ([task], lost + 1)
                    pool.add(
                        client.submit(
                            run_batch, [task], fn, retries - lost - 1, key=key, pure=False
                        )
                    )
                else:
                    yield task, None, lost + 1, _error_text(lost_exc)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_sweep(
    spec: SweepSpec,
    out_path: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    serial: bool = False,
    retries: int = 2,
    task_fn: Callable[[SweepTask], dict[str, Any]] = run_task,
    on_result: Callable[[int, int], None] | None = None,
) -> SweepReport:
    """Run a sweep and write its rows to ``out_path`` (Parquet), resuming a partial run.

    Parameters
    ----------
    spec : SweepSpec
    out_path : str or Path
        The Parquet output; part files go to ``OUT.parts/`` while it runs.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``); default a local cluster.
    workers : int, optional
        Worker processes of the local cluster (default 1).
    serial : bool
        Run in this process without Dask (the reference for the Dask results).
    retries : int
        Attempts after the first for a task that raises.
    task_fn : callable
        The task (default :func:`run_task`; tests pass a failing one).
    on_result : callable, optional
        ``on_result(done, total)`` after each task (a progress bar).

    Returns
    -------
    SweepReport
    """
    out = Path(out_path)
    tasks = spec.tasks()
    parts = parts_dir(out)
    earlier = _read_parts(parts)
    if out.exists():  # a finished earlier run: its rows count as done too
        earlier = {**_read_rows(out), **earlier}
    done = {k: r for k, r in earlier.items() if r.get("status", "ok") != "failed"}
    todo = [t for t in tasks if t.key not in done]
    report = SweepReport(rows=[], resumed=sum(1 for t in tasks if t.key in done))
    writer = _PartWriter(parts)
    results = dict(done)
    total = len(tasks)
    count = report.resumed
    if on_result is not None:
        on_result(count, total)
    if todo:
        runner = (
            _run_serial(todo, task_fn, retries)
            if serial
            else _run_dask(todo, task_fn, retries, scheduler, workers)
        )
        try:
            for task, row, errors, error in runner:
                if errors:
                    report.retried[task.key] = errors
                if row is None:
                    report.failed[task.key] = error or "unknown error"
                    row = _failed_row(task, error or "unknown error")
                else:
                    row = {**row, "status": "ok", "error": ""}
                results[task.key] = row
                writer.add(row)
                report.ran += 1
                count += 1
                if on_result is not None:
                    on_result(count, total)
        finally:
            writer.flush()
    report.rows = _uniform([results[t.key] for t in tasks])
    _write_rows(out, report.rows)
    shutil.rmtree(parts, ignore_errors=True)
    return report


def _uniform(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows with the same columns (failed rows get nan / empty values)."""
    columns: list[str] = []
    for row in rows:
        for k in row:
            if k not in columns:
                columns.append(k)
    sample = next((r for r in rows if r.get("status") == "ok"), rows[0])
    blank = {k: (math.nan if isinstance(v, float) else type(v)()) for k, v in sample.items()}
    return [{k: row.get(k, blank.get(k)) for k in columns} for row in rows]


def rows_equal(a: list[dict[str, Any]], b: list[dict[str, Any]]) -> bool:
    """True when two lists of rows hold the same values (nan equal to nan)."""
    if len(a) != len(b):
        return False
    for ra, rb in zip(a, b, strict=True):
        if ra.keys() != rb.keys():
            return False
        for k, va in ra.items():
            vb = rb[k]
            same_nan = isinstance(va, float) and isinstance(vb, float) and va != va and vb != vb
            if va != vb and not same_nan:
                return False
    return True


def summarise(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (design, contact point): valid estimates, the spread (sample std) of the
    settled contact point and force over the seeds, their mean error, and the predicted 1σ.
    """

    groups: dict[tuple[str, float], list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["design"], row["contact_point_m"]), []).append(row)
    out = []
    for (design, a), items in groups.items():
        ok = [r for r in items if r.get("status") == "ok" and r["valid"]]
        xs = np.array([r["estimate_point_m"] for r in ok])
        fs = np.array([r["estimate_force_n"] for r in ok])
        tf = np.array([r["true_force_n"] for r in ok])
        n = len(ok)
        out.append(
            {
                "design": design,
                "contact_point_m": a,
                "tasks": len(items),
                "valid": n,
                "point_std_m": float(np.std(xs, ddof=1)) if n > 1 else math.nan,
                "predicted_point_std_m": float(np.mean([r["predicted_point_std_m"] for r in ok]))
                if n
                else math.nan,
                "point_bias_m": float(np.mean(xs) - a) if n else math.nan,
                "force_std_n": float(np.std(fs - tf, ddof=1)) if n > 1 else math.nan,
                "predicted_force_std_n": float(np.mean([r["predicted_force_std_n"] for r in ok]))
                if n
                else math.nan,
                "force_bias_n": float(np.mean(fs - tf)) if n else math.nan,
            }
        )
    return out


__all__ = [
    "SweepReport",
    "SweepSpec",
    "SweepTask",
    "load_spec",
    "parts_dir",
    "rows_equal",
    "run_sweep",
    "run_task",
    "spec_from_mapping",
    "summarise",
]
