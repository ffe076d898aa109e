"""Packaging: the core runs with NumPy and SciPy alone, each optional dependency's absence
names its extra, the metadata (license, classifiers, citation, py.typed), and plots that
leave the matplotlib backend alone."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

from beaksense.compat import tomllib

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))

#: Every optional top-level module, blocked in the core-only subprocess.
OPTIONAL = ("pyarrow", "mcap", "mcap_ros2", "serial", "matplotlib", "pandas", "dask", "control")

BLOCKER = """
import importlib.abc, sys
BLOCKED = set(sys.argv[1].split(","))
class Blocker(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ModuleNotFoundError(f"No module named {name!r} (blocked)", name=name)
        return None
sys.meta_path.insert(0, Blocker())
"""


def run_blocked(code: str, blocked: tuple[str, ...], cwd: Path) -> subprocess.CompletedProcess:
    script = BLOCKER + textwrap.dedent(code)
    return subprocess.run(
        [sys.executable, "-c", script, ",".join(blocked)],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=120,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
    )


def test_the_core_runs_with_numpy_and_scipy_alone(tmp_path):
    """Config, model, both estimators and CSV I/O, with every optional package and click
    blocked; then the command line (click allowed) on the same CSV."""
    code = """
    import sys
    from beaksense import SensorConfig, load_config, run_batch, run_streaming
    from beaksense.io.formats import read_recording, write_recording
    from beaksense.runner import estimate_file
    from beaksense.synthetic import synthetic_grasp
    cfg = SensorConfig()
    write_recording(synthetic_grasp(cfg, 0.2).recording, "g.csv", cfg)
    rec = read_recording("g.csv")
    for method in ("paper", "beaksense"):
        c = rec.config.with_values(estimator__method=method)
        (e,) = run_streaming(c, rec).events
        assert abs(e.contact_point_m - 0.2) < 1e-3, (method, e)
        assert run_batch(c, rec).events[0].impact_index == e.impact_index
    (e,) = estimate_file("g.csv", cfg).events
    assert abs(e.contact_point_m - 0.2) < 1e-3
    heavy = sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED)
    assert not heavy, heavy
    print("core ok")
    """
    r = run_blocked(code, (*OPTIONAL, "click"), tmp_path)
    assert r.returncode == 0 and "core ok" in r.stdout, r.stderr
    cli = """
    import sys
    from beaksense.cli.main import cli
    sys.argv = ["beaksense", "estimate", "g.csv"]
    cli()
    """
    r = run_blocked(cli, OPTIONAL, tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    # the one event's contact point [mm] in the table: the synthetic grasp's 200 mm
    row = [line.split() for line in r.stdout.splitlines() if line.strip().startswith("1 ")]
    assert row and abs(float(row[0][3]) - 200.0) < 0.1, r.stdout


def test_a_missing_extra_is_named(tmp_path):
    code = """
    from beaksense.errors import MissingExtraError
    from beaksense.synthetic import synthetic_grasp
    from beaksense import SensorConfig, run_batch
    from beaksense.io.formats import write_recording, read_recording
    rec = synthetic_grasp(SensorConfig(), 0.2).recording
    def message(f):
        try:
            f()
        except MissingExtraError as exc:
            return str(exc)
        return "no error"
    print(message(lambda: write_recording(rec, "g.parquet")))
    print(message(lambda: write_recording(rec, "g.mcap")))
    print(message(rec.to_dataframe))
    from beaksense.plotting import plot_estimate
    print(message(lambda: plot_estimate(rec, run_batch(SensorConfig(), rec))))
    """
    r = run_blocked(code, OPTIONAL, tmp_path)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    for line, extra in zip(lines, ("parquet", "mcap", "pandas", "plot"), strict=True):
        assert f"pip install 'beaksense[{extra}]'" in line, line
    assert "Parquet needs the optional package 'pyarrow'" in lines[0]
    assert not (tmp_path / "g.parquet").exists() and not (tmp_path / "g.mcap").exists()


def test_the_cli_names_the_extra_in_one_line(tmp_path):
    (tmp_path / "g.csv").write_text("t,gamma1,gamma2,theta_m\n0,0,0,0\n0.005,0,0,0\n")
    code = """
    import sys
    from beaksense.cli.main import cli
    sys.argv = ["beaksense", "convert", "g.csv", "g.parquet"]
    cli()
    """
    r = run_blocked(code, OPTIONAL, tmp_path)
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert "pip install 'beaksense[parquet]'" in r.stderr


def test_dependencies_and_extras():
    project = PYPROJECT["project"]
    deps = {d.split(">")[0].split("=")[0]: d for d in project["dependencies"]}
    assert set(deps) == {"numpy", "scipy", "click", "tomlkit", "tomli"}
    # tomllib's backport, only on the Pythons whose standard library has no tomllib
    assert deps["tomli"].replace(" ", "").endswith(";python_version<'3.11'"), deps["tomli"]
    extras = project["optional-dependencies"]
    assert {"mcap", "parquet", "live", "plot", "dask", "pandas", "all", "dev"} <= set(extras)
    assert all(">=" in d for group in extras.values() for d in group if "beaksense[" not in d)
    (everything,) = extras["all"]
    for extra in ("mcap", "parquet", "live", "plot", "dask", "pandas"):
        assert extra in everything
    assert "'.[all,dev]'" in (ROOT / "Makefile").read_text()


def test_the_supported_pythons_agree():
    """requires-python, the classifiers, ruff's target (so lint refuses newer syntax) and
    the Pythons ``make test-pythons`` runs the suite on all start at the same version."""
    project = PYPROJECT["project"]
    assert project["requires-python"] == ">=3.10"
    prefix = "Programming Language :: Python :: 3."
    minors = sorted(
        int(c.removeprefix(prefix)) for c in project["classifiers"] if c.startswith(prefix)
    )
    assert minors == [10, 11, 12, 13]
    assert PYPROJECT["tool"]["ruff"]["target-version"] == "py310"
    (line,) = [
        line
        for line in (ROOT / "Makefile").read_text().splitlines()
        if line.startswith("TEST_PYTHONS ")
    ]
    assert line.split("?=")[1].split() == ["3.10", "3.12"]


def test_license_classifiers_citation_and_py_typed():
    project = PYPROJECT["project"]
    assert project["license"] == "MIT"  # an SPDX expression, the current form
    assert project["license-files"] == ["LICENSE"]
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License") and "WITHOUT WARRANTY OF ANY KIND" in text
    assert "Typing :: Typed" in project["classifiers"]
    assert not any(c.startswith("License ::") for c in project["classifiers"])  # not with SPDX
    assert (ROOT / "beaksense" / "py.typed").exists()
    assert PYPROJECT["tool"]["setuptools"]["package-data"]["beaksense"] == ["py.typed"]
    cff = (ROOT / "CITATION.cff").read_text(encoding="utf-8")
    assert "cff-version: 1.2.0" in cff and "preferred-citation:" in cff
    assert (
        'title: "A lightweight beak-like sensing system for grasping tasks of flapping '
        'aerial robots"' in cff
    )
    for family in ("Feliu-Talegón", "Acosta", "Feliu-Batlle", "Ollero"):
        assert f"family-names: {family}" in cff


def test_plots_return_a_figure_and_leave_the_backend_alone(tmp_path):
    code = """
    import matplotlib
    matplotlib.use("svg")  # the user's choice, which a plot must not change
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure
    from beaksense import SensorConfig, run_batch
    from beaksense.plotting import plot_estimate
    from beaksense.synthetic import synthetic_grasp
    cfg = SensorConfig()
    rec = synthetic_grasp(cfg, 0.2).recording
    fig = plot_estimate(rec, run_batch(cfg, rec), "p.png")
    assert isinstance(fig, Figure), type(fig)
    assert matplotlib.get_backend() == "svg", matplotlib.get_backend()
    assert plt.get_fignums() == []  # not registered with pyplot
    assert open("p.png", "rb").read(8) == b"\\x89PNG\\r\\n\\x1a\\n"
    print("ok")
    """
    r = run_blocked(code, (), tmp_path)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr
