"""Write ``beaksense-layout.json``, the Foxglove layout of the live view.

Run ``python foxglove/make_layout.py`` after changing the channels of
``beaksense.io.foxglove``; a test checks that the layout only plots fields the server
advertises. In Foxglove: *Layouts* → *Import from file…*, then open a connection to
``ws://HOST:8765`` (``beaksense live … --foxglove``).
"""

from __future__ import annotations

from pathlib import Path

import foxglove.layouts as fl

HERE = Path(__file__).resolve().parent


def _plot(title: str, ylabel: str, paths: list[tuple[str, str]]) -> fl.PlotPanel:
    return fl.PlotPanel(
        title=title,
        config=fl.PlotConfig(
            paths=[fl.PlotSeries(value=p, label=label) for p, label in paths],
            y_axis_label=ylabel,
            show_legend=True,
            time_window_mode="sliding",
            following_view_width=10.0,
        ),
    )


def build() -> fl.Layout:
    """The layout: moments, angles, estimates with ±1σ, phase and the events."""
    s, f, e = "/beaksense/samples", "/beaksense/filtered", "/beaksense/estimate"
    moments = _plot(
        "Moments",
        "N·m",
        [
            (f"{s}.gamma1", "Γ1"),
            (f"{s}.gamma2", "Γ2"),
            (f"{f}.gamma1_filtered_nm", "Γ1 filtered"),
            (f"{f}.gamma2_filtered_nm", "Γ2 filtered"),
            (f"{f}.residue_nm", "residue"),
            (f"{f}.threshold_nm", "threshold"),
        ],
    )
    angles = _plot(
        "Angles",
        "rad",
        [
            (f"{s}.theta_m", "θm"),
            (f"{s}.theta_l", "θl"),
            (f"{f}.theta_u_filtered_rad", "θu filtered"),
        ],
    )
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
            paths=[fl.StateTransitionsSeries(value="/beaksense/phase.label", label="phase")],
            time_window_mode="sliding",
            x_axis_range=10.0,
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
    right = fl.SplitContainer(direction="column", items=[item(point), item(force), item(events)])
    return fl.Layout(
        content=fl.SplitContainer(direction="row", items=[item(left, 3), item(right, 2)])
    )


if __name__ == "__main__":
    import json

    text = json.dumps(json.loads(build().to_json()), indent=2, ensure_ascii=False) + "\n"
    (HERE / "beaksense-layout.json").write_text(text, encoding="utf-8")
    print(f"wrote {HERE / 'beaksense-layout.json'}")
