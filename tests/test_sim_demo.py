"""The demo runs end to end on a small set and reports accurate estimates."""

from __future__ import annotations

import re

from beaksense.demo import run_demo


def test_demo_small(tmp_path):
    table = run_demo(tmp_path, n_points=2, progress=False)
    assert (tmp_path / "demo.png").stat().st_size > 10_000
    assert len(list(tmp_path.glob("grasp_*.csv"))) == 2
    m = re.search(r"max \|x_c error\| = ([0-9.]+) mm, max \|F error\| = ([0-9.]+) %", table)
    assert m and float(m.group(1)) <= 2.0 and float(m.group(2)) <= 2.0
    assert "2 of 2 grasps" in table
