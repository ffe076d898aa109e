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
