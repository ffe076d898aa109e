"""What the end-to-end tests of an emulated board on a pty share."""

from __future__ import annotations

import subprocess
import time
from pathlib import Path


def wait_for_pty(link: Path, emu: subprocess.Popen, timeout_s: float = 120.0) -> None:
    """Return once the emulator's pty link exists, so that the reader started next finds
    it (the FE board builds its model first); bounded, and the emulator must still run."""
    deadline = time.monotonic() + timeout_s
    while not link.exists():
        assert emu.poll() is None, "the emulator ended before it opened its pty"
        assert time.monotonic() < deadline, f"no pty at {link} within {timeout_s} s"
        time.sleep(0.05)
