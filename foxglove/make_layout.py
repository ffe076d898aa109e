"""Write the Foxglove layouts of the live view, one layout in two formats.

- ``beaksense-layout.foxglove.json``: the Foxglove app's own layout file (what it exports
  and what *Layouts* → *Import from file…* reads: ``configById``, ``globalVariables``,
  ``userNodes``, ``playbackConfig`` and ``layout``, a tree of panel ids split in two at
  each node). Import it in the app, then open a connection to ``ws://HOST:8765``
  (``beaksense live … --foxglove``).
- ``beaksense-layout.json``: the same layout as a ``foxglove.layouts.Layout`` of the
  ``foxglove-sdk`` package (``{"version": 1, "content": …}``), for the SDK's notebook
  widget and other SDK tools; the app does not import this form.

The layout opens MCAP recordings too (``live --record run.mcap``, ``estimate --out
run.mcap``): it uses only topics and fields that both the live server
(``beaksense.io.foxglove``) and the MCAP writer (``beaksense.io.mcap_io``) publish — the
samples, the estimates, the phase's number (``data``), the events, the frames
(``/tf``, ``/tf_static``) and the force arrow (``/beaksense/force_arrow``: a
``visualization_msgs/msg/Marker`` in the files, a ``foxglove.SceneUpdate`` live; the 3D panel
draws both, and its topic settings are keyed by topic alone). The live-only channels
(``/beaksense/filtered``, the phase's ``label``) are left out.

Run ``python foxglove/make_layout.py`` after changing the channels of
``beaksense.io.foxglove``; a test checks that both files are this script's output and
use only topics and fields that the server advertises and an MCAP file holds.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import foxglove.layouts as fl

HERE = Path(__file__).resolve().parent
SDK_FILE = HERE / "beaksense-layout.json"
APP_FILE = HERE / "beaksense-layout.foxglove.json"


def _plot(title: str, ylabel: str, paths: list[tuple[str, str]]) -> fl.PlotPanel:
    return fl.PlotPanel(
        title=title,
        config=fl.PlotConfig(
            paths=[
                fl.PlotSeries(value=p, label=label, enabled=True, timestamp_method="receiveTime")
                for p, label in paths
            ],
            x_axis_val="timestamp",
            y_axis_label=ylabel,
            show_legend=True,
            time_window_mode="sliding",
            following_view_width=10.0,
        ),
    )


def build() -> fl.Layout:
    """The layout: moments, angles, estimates with ±1σ, phase, the events and the beak's
    frames and force arrow in 3D."""
    s, e = "/beaksense/samples", "/beaksense/estimate"
    moments = _plot("Moments", "N·m", [(f"{s}.gamma1", "Γ1"), (f"{s}.gamma2", "Γ2")])
    angles = _plot("Angles", "rad", [(f"{s}.theta_m", "θm"), (f"{s}.theta_l", "θl")])
    point = _plot(
        "Contact point",
        "m",
        [
            (f"{e}.contact_point_m", "x_c"),
            (f"{e}.contact_point_std_m", "σ(x_c)"),
        ],
    )
    force = _plot(
        "Contact force",
        "N",
        [(f"{e}.force_n", "F_c"), (f"{e}.force_std_n", "σ(F_c)")],
    )
    phase = fl.StateTransitionsPanel(
        title="Phase",
        config=fl.StateTransitionsConfig(
            paths=[
                fl.StateTransitionsSeries(
                    value="/beaksense/phase.data",
                    label="phase (0 no data, 1 free, 2 settling, 3 estimating, 4 released)",
                    enabled=True,
                    timestamp_method="receiveTime",
                )
            ],
            time_window_mode="sliding",
            x_axis_range=10.0,
        ),
    )
    beak = fl.ThreeDeePanel(
        title="Beak (frames of /tf, /tf_static; the force arrow)",
        config=fl.ThreeDeeConfig(
            follow_tf="lower_mandible",
            # a Marker in the files, a SceneUpdate live: the panel keys it by topic
            topics={
                "/beaksense/force_arrow": fl.BaseRendererSceneUpdateTopicSettings(visible=True)
            },
        ),
    )
    events = fl.RawMessagesPanel(
        title="Contact events",
        config=fl.RawMessagesConfig(topic_path="/beaksense/events", expansion="all"),
    )

    def item(content: object, proportion: float = 1.0) -> fl.SplitItem:
        return fl.SplitItem(proportion=proportion, content=content)

    left = fl.SplitContainer(
        direction="column",
        items=[item(moments, 2), item(angles), item(phase, 0.5)],
    )
    right = fl.SplitContainer(
        direction="column", items=[item(beak, 1.5), item(point), item(force), item(events)]
    )
    return fl.Layout(
        content=fl.SplitContainer(direction="row", items=[item(left, 3), item(right, 2)])
    )


def app_layout(sdk: dict[str, Any]) -> dict[str, Any]:
    """The Foxglove app's layout file for a ``foxglove.layouts.Layout`` (its JSON object).

    Each panel becomes an entry ``"<panelType>!<id>"`` of ``configById``: the SDK's panel
    config (the app's own keys) with the title as ``foxglovePanelTitle``. A split of n
    items becomes nested two-way splits: the first item against the rest, at the share
    of its proportion (``splitPercentage``).
    """
    config_by_id: dict[str, Any] = {}

    def node(content: dict[str, Any]) -> Any:
        if content["type"] == "panel":
            panel_id = f"{content['panelType']}!beaksense{len(config_by_id) + 1}"
            config = dict(content.get("config") or {})
            if content.get("title"):
                config["foxglovePanelTitle"] = content["title"]
            config_by_id[panel_id] = config
            return panel_id
        if content["type"] != "split":
            raise ValueError(f"no app form for a layout container of type {content['type']!r}")
        return split(content["direction"], content["items"])

    def split(direction: str, items: list[dict[str, Any]]) -> Any:
        first = node(items[0]["content"])
        if len(items) == 1:
            return first
        total = sum(float(it.get("proportion", 1)) for it in items)
        share = float(items[0].get("proportion", 1)) / total
        return {
            "direction": direction,
            "first": first,
            "second": split(direction, items[1:]),
            "splitPercentage": round(100 * share, 6),
        }

    tree = node(sdk["content"])
    return {
        "configById": config_by_id,
        "globalVariables": sdk.get("variables") or {},
        "userNodes": {},
        "playbackConfig": {"speed": 1},
        "layout": tree,
    }


def texts() -> dict[Path, str]:
    """The two layout files and their text."""
    sdk = json.loads(build().to_json())

    def dump(doc: dict[str, Any]) -> str:
        return json.dumps(doc, indent=2, ensure_ascii=False) + "\n"

    return {SDK_FILE: dump(sdk), APP_FILE: dump(app_layout(sdk))}


if __name__ == "__main__":
    for path, text in texts().items():
        path.write_text(text, encoding="utf-8")
        print(f"wrote {path}")
