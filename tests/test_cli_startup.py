"""Start-up cost: ``beaksense --help`` and ``import beaksense`` stay free of heavy imports,
and ``beaksense simulate`` imports only what its run needs.

Each check runs in a fresh interpreter, so an eager ``import numpy`` (or of a domain module
that pulls SciPy) at the top of any ``beaksense.cli`` module, or in ``beaksense/__init__``,
makes it fail.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys

import pytest

import beaksense

HEAVY = ("numpy", "scipy", "matplotlib", "pyarrow", "mcap", "serial")


def run_python(code: str, timeout_s: float = 60.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout_s, check=False
    )


def test_help_does_not_import_scipy():
    r = run_python(
        "import sys, beaksense.cli as c; c.cli(['--help'], standalone_mode=False); "
        "assert 'scipy' not in sys.modules"
    )
    assert r.returncode == 0, r.stderr
    assert "Commands:" in r.stdout


def test_every_command_help_imports_nothing_heavy():
    code = f"""
import sys
import click
import beaksense.cli as c

HEAVY = {HEAVY!r}

def paths(group, prefix):
    ctx = click.Context(group)
    for name in group.list_commands(ctx):
        cmd = group.get_command(ctx, name)
        yield [*prefix, name]
        if isinstance(cmd, click.Group):
            yield from paths(cmd, [*prefix, name])

bad = []
for path in [[], *paths(c.cli, [])]:
    assert c.cli([*path, '--help'], standalone_mode=False) == 0, path
    loaded = [m for m in HEAVY if m in sys.modules]
    if loaded:
        bad.append((' '.join(path) or '(group)', loaded))
        break
print('BAD', bad, file=sys.stderr)
assert not bad
"""
    r = run_python(code)
    assert r.returncode == 0, r.stderr


def test_import_beaksense_is_light():
    r = run_python(
        f"import sys, beaksense; loaded = [m for m in {HEAVY!r} if m in sys.modules]; "
        "assert not loaded, loaded; assert beaksense.__version__"
    )
    assert r.returncode == 0, r.stderr


def test_public_names_resolve_lazily_to_their_modules():
    import beaksense.config
    import beaksense.estimation.pipeline
    import beaksense.io.logs
    import beaksense.recording
    from beaksense import SensorConfig, StreamingPipeline, read_log_csv, run_streaming

    assert SensorConfig is beaksense.config.SensorConfig
    assert StreamingPipeline is beaksense.estimation.pipeline.StreamingPipeline
    assert run_streaming is beaksense.estimation.pipeline.run_streaming
    assert read_log_csv is beaksense.io.logs.read_log_csv
    assert beaksense.Recording is beaksense.recording.Recording
    for name in beaksense.__all__:
        assert getattr(beaksense, name) is not None
        assert name in dir(beaksense)


def test_unknown_attribute_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'nosuch'"):
        _ = beaksense.nosuch


# --- `beaksense simulate`: only what the run needs ----------------------------------------

#: Never needed to simulate and write a CSV log (plots, other file formats, fitting, ports,
#: the random generator of the sensor noise when there is none, the other commands).
NOT_FOR_SIMULATE = (
    "matplotlib",
    "pyarrow",
    "mcap",
    "mcap_ros2",
    "serial",
    "scipy",
    "numpy.random",
    "pandas",
    "beaksense.io.parquet",
    "beaksense.io.mcap_io",
    "beaksense.io.mcap_reader",
    "beaksense.io.mcap_records",
    "beaksense.io.mcap_schema",
    "beaksense.io.mcap_sink",
    "beaksense.io.mcap_writer",
    "beaksense.cli.estimate",
    "beaksense.cli.design",
    "beaksense.cli.io",
    "beaksense.cli.recordings",
    "beaksense.cli.live",
    "beaksense.cli.emulate",
    "beaksense.cli.views",
    "beaksense.cli.calibrate",
    "beaksense.cli.report",
    "beaksense.cli.validity",
)


def simulate_modules(tmp_path, *options: str) -> set[str]:
    """The modules a fresh ``python -m beaksense.cli simulate … --out sim.csv`` has loaded
    when it ends."""
    out = tmp_path / "sim.csv"
    code = f"""
import runpy, sys
sys.argv = ['beaksense', 'simulate', '--contact-mm', '200', '--elements', '8', '--out',
            {str(out)!r}, '--force', *{options!r}]
try:
    runpy.run_module('beaksense.cli', run_name='__main__', alter_sys=True)
except SystemExit as exc:
    assert not exc.code, exc.code
print(' '.join(sorted(sys.modules)))
"""
    r = run_python(code)
    assert r.returncode == 0, r.stderr
    assert out.exists()
    return set(r.stdout.split("\n")[-2].split())


def _heavy(loaded: set[str]) -> list[str]:
    return sorted(m for m in loaded if m in NOT_FOR_SIMULATE or m.split(".")[0] in NOT_FOR_SIMULATE)


def _scipy_linalg_modules() -> set[str]:
    """The modules ``import scipy.linalg`` loads into a fresh interpreter that has NumPy
    (the banded routines of the simulator come from it)."""
    r = run_python(
        "import sys, numpy; before = set(sys.modules); import scipy.linalg; "
        "print(' '.join(sorted(set(sys.modules) - before)))"
    )
    assert r.returncode == 0, r.stderr
    return set(r.stdout.split())


def test_simulate_to_csv_imports_only_scipy_linalg_beyond_its_run(tmp_path):
    loaded = simulate_modules(tmp_path)  # a short run: --kernel auto takes the pure kernel
    assert {"numpy", "beaksense.sim.simulator", "beaksense.sim.banded"} <= loaded
    assert "scipy.linalg" in loaded  # the banded LAPACK/BLAS routines
    linalg = _scipy_linalg_modules()
    heavy = [m for m in _heavy(loaded) if m not in linalg]
    assert not heavy, heavy
    assert "numba" not in loaded and "beaksense.sim.compiled_kernel" not in loaded


@pytest.mark.skipif(importlib.util.find_spec("numba") is None, reason="numba is not installed")
def test_simulate_imports_numba_only_for_the_compiled_kernel(tmp_path):
    loaded = simulate_modules(tmp_path, "--kernel", "compiled")
    assert {"numba", "beaksense.sim.compiled_kernel"} <= loaded
    assert not [m for m in _heavy(loaded) if not m.startswith(("scipy", "numpy.random"))]
    assert "numba" not in simulate_modules(tmp_path, "--kernel", "python")


# --- `beaksense estimate` of a small recording: no SciPy, no heavy import ----------------

#: Never needed by a default ``estimate`` of a small CSV log once the design tables are in
#: the disk cache (the array twins' ``scipy.signal``, the compiled kernels' numba, the
#: other commands and formats, the live transport, and ``numpy.ma``, which ``np.median``
#: and ``np.unique`` import).
NOT_FOR_SMALL_ESTIMATE = (
    "scipy",
    "numba",
    "matplotlib",
    "pyarrow",
    "mcap",
    "serial",
    "pandas",
    "numpy.ma",
    "numpy.random",
    "beaksense.estimation.compiled_batch",
    "beaksense.io.live",
    "beaksense.io.sequencer",
    "beaksense.io.parquet",
    "beaksense.io.mcap_io",
    "beaksense.io.mcap_reader",
    "beaksense.io.mcap_records",
    "beaksense.io.mcap_schema",
    "beaksense.io.mcap_sink",
    "beaksense.io.mcap_writer",
    "beaksense.sim",
    "beaksense.cli.simulate",
    "beaksense.cli.design",
    "beaksense.cli.report",
)


def estimate_modules(log: str, timeout_s: float = 60.0) -> tuple[set[str], str]:
    """The modules a fresh ``python -m beaksense.cli estimate LOG`` has loaded when it
    ends, and its output."""
    code = f"""
import runpy, sys
sys.argv = ['beaksense', 'estimate', {log!r}]
try:
    runpy.run_module('beaksense.cli', run_name='__main__', alter_sys=True)
except SystemExit as exc:
    assert not exc.code, exc.code
print('MODULES', ' '.join(sorted(sys.modules)))
"""
    r = run_python(code, timeout_s)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    return set(lines[-1].split()[1:]), "\n".join(lines[:-1])


def test_small_estimate_imports_no_scipy_once_its_tables_are_cached(tmp_path):
    """The first ``estimate`` of a configuration computes its design tables (SciPy) and
    caches them; the next one reads them and imports neither SciPy nor anything heavy,
    with the same output."""
    log = tmp_path / "small.csv"
    r = subprocess.run(
        [sys.executable, "-m", "beaksense.cli", "simulate", "--contact-mm", "200", "--out", log],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert r.returncode == 0, r.stderr
    # warms the cache: on a fresh machine it builds the tables (the large-deflection one
    # takes tens of seconds on a loaded machine)
    _, first = estimate_modules(str(log), timeout_s=900.0)
    loaded, again = estimate_modules(str(log))
    assert {"numpy", "beaksense.estimation.pipeline", "beaksense.cache"} <= loaded
    heavy = sorted(
        m for m in loaded if any(m == h or m.startswith(h + ".") for h in NOT_FOR_SMALL_ESTIMATE)
    )
    assert not heavy, heavy
    assert again == first and "199.9" in again
