"""Recordings and the sensor board: ``convert``, ``info``, ``live``, ``emulate``.

The commands live in :mod:`beaksense.cli.recordings` (``convert``, ``info``),
:mod:`beaksense.cli.live` (``live``) and :mod:`beaksense.cli.emulate` (``emulate``), the
live-view options and sinks they share with ``estimate`` in :mod:`beaksense.cli.views`;
this module re-exports them.
"""

from __future__ import annotations

from beaksense.cli.emulate import emulate_cmd
from beaksense.cli.live import JsonLinesSink, live_cmd
from beaksense.cli.recordings import convert_cmd, info_cmd
from beaksense.cli.views import view_options, view_sinks

__all__ = [
    "JsonLinesSink",
    "convert_cmd",
    "emulate_cmd",
    "info_cmd",
    "live_cmd",
    "view_options",
    "view_sinks",
]
