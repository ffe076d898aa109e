"""Plots of a pipeline run: raw and filtered moments, the impact, the estimates."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from beaksense.estimation.pipeline import PipelineResult
from beaksense.recording import Recording


def plot_estimate(
    recording: Recording, result: PipelineResult, path: str | Path | None = None
) -> Any:
    """Three panels over time: Γ1, Γ2 raw and filtered with the impacts; x_c,e; F_c,e.

    Parameters
    ----------
    recording : Recording
    result : PipelineResult
        Its per-sample outputs and events.
    path : path, optional
        Also save the figure there (PNG, SVG, PDF: by extension).

    Returns
    -------
    matplotlib.figure.Figure
        A figure not registered with pyplot: the matplotlib backend is left alone (show it
        in a notebook by leaving it as a cell's value, or with ``fig.savefig``).

    Raises
    ------
    beaksense.errors.MissingExtraError
        matplotlib is not installed (``pip install 'beaksense[plot]'``).
    """
    from beaksense.extras import figures

    plt = figures()
    t = recording.t
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    ax = axes[0]
    ax.plot(t, recording.gamma1, color="tab:blue", alpha=0.35, lw=0.8, label="Γ1 raw")
    ax.plot(t, recording.gamma2, color="tab:orange", alpha=0.35, lw=0.8, label="Γ2 raw")
    ax.plot(t, result.gamma1_filtered_nm, color="tab:blue", lw=1.5, label="Γ1 filtered")
    ax.plot(t, result.gamma2_filtered_nm, color="tab:orange", lw=1.5, label="Γ2 filtered")
    for i, e in enumerate(result.events):
        for a in axes:
            a.axvline(
                e.impact_time_s,
                color="k",
                ls="--",
                lw=0.8,
                label="detected impact" if (i == 0 and a is ax) else None,
            )
    ax.set_ylabel("moment [N·m]")
    ax.legend(loc="best", fontsize=8)
    valid = result.valid
    xc = np.where(valid, result.contact_point_m, np.nan) * 1e3
    fc = np.where(valid, result.force_n, np.nan)
    axes[1].plot(t, xc, color="tab:green")
    axes[1].set_ylabel("x_c,e [mm]")
    axes[2].plot(t, fc, color="tab:red")
    axes[2].set_ylabel("F_c,e [N]")
    axes[2].set_xlabel("t [s]")
    if "true_force_n" in recording.extras:
        axes[2].plot(t, recording.extras["true_force_n"], color="0.4", ls=":", label="true")
        axes[2].legend(loc="best", fontsize=8)
    for a in axes:
        a.grid(alpha=0.3)
    fig.suptitle(f"beaksense estimate: {recording.source}", fontsize=9)
    fig.tight_layout()
    if path is not None:
        fig.savefig(Path(path), dpi=110)
    return fig
