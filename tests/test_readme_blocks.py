"""Documented shell examples are tests: every shell block of the README runs as written.

The shell blocks (fences tagged ``sh``, ``bash``, ``shell`` or ``console``) of a document run
in order, each as one ``bash -e -o pipefail`` script, in one temporary directory shared by
all the blocks of that document: a block finds the files the blocks before it wrote and
nothing else. ``beaksense`` is the virtual environment's (its directory first on ``PATH``)
running this checkout's package (``PYTHONPATH``). The few lines of :data:`SKIP` are left
out, each for the reason given; every other line runs exactly as printed.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
#: The documents whose shell blocks are tutorials (relative to the repository root).
DOCS = ("README.md", "docs/cli.md")
SHELL_TAGS = {"sh", "bash", "shell", "console"}
#: Lines (their command, without the trailing comment) that do not run here, and why.
SKIP = {
    "make demo": (
        "make needs the checkout (its Makefile, and a .venv it creates and installs first); "
        "its recipe, beaksense demo, costs about 5 s of CPU, which would take this test past "
        "40 s; tests/test_sim_demo.py runs the demo on a small set"
    ),
    "make test": "it runs this test: it would recurse",
    "beaksense validate": (
        "the whole validation set takes minutes (make validate runs it); the block's quick "
        "form on one record runs here"
    ),
    "beaksense live --port /dev/ttyUSB0 --json": "needs a board on a serial port",
    "beaksense live --port /dev/ttyUSB0 --record run.csv": (
        "needs a board on a serial port; the next block runs the same on an emulated board"
    ),
}
_FENCE = re.compile(r"^```\s*([\w+-]*)\s*$")
_COMMENT = re.compile(r"\s+#.*$")
#: Longest run of one block [s] before it counts as hung.
BLOCK_TIMEOUT_S = 300.0


@dataclass(frozen=True)
class Block:
    """One fenced block: its language tag, first line number (1-based) and text."""

    doc: str
    line: int
    tag: str
    text: str


def fenced_blocks(doc: str) -> list[Block]:
    """Every fenced block of ``doc``, in order."""
    blocks: list[Block] = []
    opened: tuple[int, str] | None = None
    body: list[str] = []
    for number, line in enumerate((ROOT / doc).read_text().splitlines(), start=1):
        fence = _FENCE.match(line)
        if opened is None:
            if fence:
                opened, body = (number, fence.group(1)), []
        elif fence and not fence.group(1):
            blocks.append(Block(doc, opened[0], opened[1], "\n".join(body) + "\n"))
            opened = None
        else:
            body.append(line)
    assert opened is None, f"{doc}:{opened[0]}: a fence that is never closed"
    return blocks


def shell_blocks(doc: str) -> list[Block]:
    """The shell blocks of ``doc``, in order."""
    return [b for b in fenced_blocks(doc) if b.tag in SHELL_TAGS]


def command_of(line: str) -> str:
    """The command of one line: without a ``console`` prompt and the trailing comment."""
    return _COMMENT.sub("", line.removeprefix("$ ")).strip()


def script_of(block: Block) -> tuple[str, list[str]]:
    """The script a block runs and the lines of :data:`SKIP` it leaves out.

    A ``console`` block runs its prompted lines (``$ ...``) only; the rest is output.
    """
    lines = block.text.splitlines()
    if block.tag == "console":
        lines = [line[2:] for line in lines if line.startswith("$ ")]
    kept, skipped = [], []
    for line in lines:
        if command_of(line) in SKIP:
            skipped.append(command_of(line))
            kept.append(": skipped")  # keeps the line numbers of bash's messages
        else:
            kept.append(line)
    return "\n".join(kept) + "\n", skipped


def _environment() -> dict[str, str]:
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    env["MPLBACKEND"] = "Agg"
    return env


def _tail(text: str, limit: int = 4000) -> str:
    return text if len(text) <= limit else "…" + text[-limit:]


@pytest.mark.parametrize("doc", DOCS)
def test_every_fenced_block_names_its_language(doc):
    # an untagged block would be a shell block that escapes the run below
    bare = [b.line for b in fenced_blocks(doc) if not b.tag]
    assert not bare, f"{doc}: fences without a language at lines {bare} (sh, text, ...)"


def test_every_skipped_line_is_in_a_document():
    # a stale entry would hide nothing, but it would read as if something were skipped
    commands = {
        command_of(line) for doc in DOCS for b in shell_blocks(doc) for line in b.text.splitlines()
    }
    assert not set(SKIP) - commands, sorted(set(SKIP) - commands)


@pytest.mark.parametrize("doc", [doc for doc in DOCS if shell_blocks(doc)])
def test_shell_blocks_run_as_written(doc, tmp_path):
    env = _environment()
    ran = 0
    for block in shell_blocks(doc):
        script, _skipped = script_of(block)
        if not any(command_of(line) not in {"", ": skipped"} for line in script.splitlines()):
            continue  # every line of it is in SKIP
        proc = subprocess.run(
            ["bash", "-e", "-o", "pipefail", "-c", script],
            cwd=tmp_path,
            env=env,
            capture_output=True,
            text=True,
            timeout=BLOCK_TIMEOUT_S,
            stdin=subprocess.DEVNULL,
        )
        assert proc.returncode == 0, (
            f"{doc}:{block.line}: the block exits with {proc.returncode}\n"
            f"--- block ---\n{block.text}--- stderr ---\n{_tail(proc.stderr)}\n"
            f"--- stdout ---\n{_tail(proc.stdout)}"
        )
        ran += 1
    assert ran, f"{doc}: no shell block ran"
