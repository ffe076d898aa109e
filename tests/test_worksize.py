"""Work size checked up front: a plan beyond its limit is refused at once, counted
arithmetically, with --force to insist (beaksense.worksize)."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from beaksense import worksize
from beaksense.cli.main import cli
from beaksense.design import sweep
from beaksense.errors import UsageError, WorkSizeError

SPEC = {"sweep": {"contact_points_mm": [150, 210], "seeds": 10**9}, "design": [{"name": "p"}]}


def test_check_work_size_refuses_beyond_the_limit_unless_forced():
    worksize.check_work_size("x", 10, 10, "tasks", False)
    worksize.check_work_size("x", 11, 10, "tasks", True)
    with pytest.raises(WorkSizeError, match=r"^x: 11 tasks planned, more than the limit of 10"):
        worksize.check_work_size("x", 11, 10, "tasks", False)
    with pytest.raises(UsageError, match=r"\(beaksense.worksize\)$"):  # no --force offered
        worksize.check_work_size("x", 11, 10, "tasks", None)


def test_a_billion_seed_sweep_is_refused_at_once_without_building_its_plan():
    # building the plan would take minutes and tens of GB: the test would not finish
    with pytest.raises(WorkSizeError) as info:
        sweep.spec_from_mapping(SPEC, "s.toml")
    assert str(info.value) == (
        "s.toml: 1 designs × 2 contact points × 1000000000 seeds: 2e+09 tasks planned, more "
        "than the limit of 100000 (beaksense.worksize); give --force to run it anyway"
    )


def test_force_accepts_a_sweep_beyond_the_limit(monkeypatch):
    monkeypatch.setattr(sweep, "MAX_SWEEP_TASKS", 3)
    small = {"sweep": {"contact_points_mm": [150, 210], "seeds": 2}, "design": [{"name": "p"}]}
    with pytest.raises(WorkSizeError, match="4 tasks planned"):
        sweep.spec_from_mapping(small)
    spec = sweep.spec_from_mapping(small, force=True)
    assert spec.task_count == len(spec.tasks()) == 4


@pytest.mark.parametrize(
    "args, words",
    [
        (
            [
                "simulate",
                "--out",
                "x.csv",
                "--elements",
                "2000",
                "--step-ms",
                "0.001",
                "--hold-s",
                "3600",
            ],
            ("1.44099e+13 node-steps planned", "limit of 1e+10", "--force"),
        ),
        (
            ["control-report", "--out", "cr", "--seeds", "1000000000"],
            ("3e+10 runs planned", "limit of 100000"),
        ),
        (
            ["validity", "--points", "100000", "--loads", "100000"],
            ("1e+10 map cells planned", "limit of 1e+06"),
        ),
        (["design", "--free-motion-s", "1e9"], ("2e+11 samples planned", "limit of 2e+07")),
        (
            ["validate", "--seeds", ",".join(str(i) for i in range(2001)), "--no-figure"],
            ("2001 seeds + noise-free", "runs planned, more than the limit of 100000"),
        ),
    ],
)
def test_commands_refuse_a_plan_beyond_their_limit_at_once(tmp_path, monkeypatch, args, words):
    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(cli, args)
    assert result.exit_code in (1, 2), result.output
    for w in words:
        assert w in result.output
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_sweep_command_refuses_a_billion_seeds(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(
        '[sweep]\ncontact_points_mm = [150, 210]\nseeds = 1000000000\n[[design]]\nname = "p"\n',
        encoding="utf-8",
    )
    result = CliRunner().invoke(cli, ["sweep", str(spec), "--out", str(tmp_path / "r.parquet")])
    assert result.exit_code == 1
    assert "2e+09 tasks planned, more than the limit of 100000" in result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]
