"""Former home of the reproduction; kept only for ``beaksense/report/commands.py``.

The command imports :func:`run_reproduction`, :func:`render_summary` and
:func:`update_readme` from here. Import them from :mod:`beaksense.report` instead; this
module goes once the command does.
"""

from __future__ import annotations

from beaksense.report import render_summary, run_reproduction, update_readme

__all__ = ["render_summary", "run_reproduction", "update_readme"]
