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


def test_readme_streaming_example_runs_as_written(capsys):
    # the second block continues the first, with nothing supplied by the test
    text = (Path(__file__).parents[1] / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    namespace: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)
    exec(compile(blocks[1], "README.md", "exec"), namespace)
    estimates = namespace["estimates"]
    assert estimates and abs(estimates[-1][0] - 0.24) < 2e-3  # the simulated contact point
    assert len(namespace["events"]) == 1
    out = capsys.readouterr().out
    last = re.search(r"valid estimates, last x_c = ([0-9.]+) mm", out)
    assert last and abs(float(last.group(1)) - 240.0) < 2.0, out
