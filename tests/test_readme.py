"""Documented examples are tests: the README's 30-second example runs as printed."""

from __future__ import annotations

import re
from pathlib import Path


def test_readme_first_example_runs(capsys):
    text = (Path(__file__).parents[1] / "README.md").read_text()
    block = re.findall(r"```python\n(.*?)```", text, flags=re.S)[0]
    exec(compile(block, "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert "impact at" in out and "x_c = 2" in out


def test_readme_streaming_example_runs():
    from beaksense import SensorConfig
    from beaksense.synthetic import synthetic_grasp

    text = (Path(__file__).parents[1] / "README.md").read_text()
    block = re.findall(r"```python\n(.*?)```", text, flags=re.S)[1]
    cfg = SensorConfig()
    rec = synthetic_grasp(cfg, 0.2).recording
    cols = (rec.t, rec.gamma1, rec.gamma2, rec.theta_m, rec.theta_l)
    samples = zip(*(c.tolist() for c in cols), strict=True)
    used: list = []
    logged: list = []
    namespace = {
        "cfg": cfg,
        "samples": samples,
        "use": lambda *a: used.append(a),
        "log": logged.append,
    }
    exec(compile(block, "README.md", "exec"), namespace)
    assert used and abs(used[-1][0] - 0.2) < 1e-3
    assert len(namespace["events"]) == 1 and logged == []  # the grasp is still held at the end
