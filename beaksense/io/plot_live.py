"""A live plot window (matplotlib) for those without Foxglove: ``--plot-live``.

:class:`LivePlotSink` is a sink of :mod:`beaksense.runner`: it keeps the last
``window_s`` seconds of samples and redraws every ``refresh_s`` seconds of sample time:

1. the moments Γ1, Γ2 as received and low-passed, the impact threshold [N·m];
2. the beak angles θm and the filtered θu [deg];
3. the contact point x_c with its ±1σ band [mm];
4. the contact force F_c with its ±1σ band [N];

with the phase in the title and each contact event marked (impact and release). It never
selects a matplotlib backend: with ``show=True`` it opens a pyplot figure in the backend
in use (an interactive one shows a window; :attr:`LivePlotSink.shows_window` says whether
it can, so that the command line can warn when it cannot, e.g. without a display); with
``show=False`` the figure is a plain :class:`matplotlib.figure.Figure` for the caller to
draw (tests use an Agg canvas). An unknown ``MPLBACKEND`` is a :class:`UsageError`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from typing import Any

from beaksense.errors import UsageError
from beaksense.extras import require

_LABELS = ("no data", "free", "settling", "estimating", "released")


class LivePlotSink:
    """Sink drawing the live signals, estimates and events (see the module docstring).

    Parameters
    ----------
    window_s : float
        Seconds of samples shown [s].
    refresh_s : float
        Sample time between redraws [s].
    show : bool
        Open a pyplot window (else a bare Figure, :attr:`figure`).
    """

    def __init__(self, window_s: float = 10.0, refresh_s: float = 0.2, show: bool = True) -> None:
        if not (window_s > 0 and refresh_s > 0):
            raise UsageError("--plot-live: the window and refresh interval must be > 0 s")

        try:
            require("matplotlib", "--plot-live")
        except ValueError as exc:  # matplotlib refuses an unknown backend at import
            raise UsageError(_bad_backend(exc)) from None
        #: The matplotlib backend in use, and whether it can show a window.
        self.backend = ""
        self.shows_window = False
        if show:
            try:
                import matplotlib.pyplot as plt

                fig = plt.figure(figsize=(10, 8))
                plt.show(block=False)
            except (ValueError, ImportError) as exc:  # a bad or unusable MPLBACKEND
                raise UsageError(_bad_backend(exc)) from None
            self.backend = str(plt.get_backend()).lower()
            self.shows_window = is_interactive_backend(self.backend)
        else:
            from matplotlib.figure import Figure

            fig = Figure(figsize=(10, 8))
        self.figure = fig
        self.window_s, self.refresh_s, self.show = window_s, refresh_s, show
        axes = fig.subplots(4, 1, sharex=True)
        self.axes = axes
        self.t: list[float] = []
        self._cols: dict[str, list[float]] = {}
        specs: list[tuple[int, str, str, dict[str, Any]]] = [
            (0, "gamma1", "Γ1", {"lw": 0.8, "alpha": 0.5}),
            (0, "gamma2", "Γ2", {"lw": 0.8, "alpha": 0.5}),
            (0, "gamma1_f", "Γ1 filtered", {"lw": 1.5}),
            (0, "gamma2_f", "Γ2 filtered", {"lw": 1.5}),
            (0, "threshold", "impact threshold", {"lw": 1.0, "ls": ":", "color": "k"}),
            (1, "theta_m", "θm", {"lw": 1.0}),
            (1, "theta_u", "θu filtered", {"lw": 1.0}),
            (2, "contact_point", "x_c", {"lw": 1.5, "color": "C3"}),
            (2, "contact_point_lo", "x_c − σ", {"lw": 0.8, "ls": "--", "color": "C3"}),
            (2, "contact_point_hi", "x_c + σ", {"lw": 0.8, "ls": "--", "color": "C3"}),
            (3, "force", "F_c", {"lw": 1.5, "color": "C2"}),
            (3, "force_lo", "F_c − σ", {"lw": 0.8, "ls": "--", "color": "C2"}),
            (3, "force_hi", "F_c + σ", {"lw": 0.8, "ls": "--", "color": "C2"}),
        ]
        self.lines: dict[str, Any] = {}
        for ax_i, key, label, style in specs:
            (self.lines[key],) = axes[ax_i].plot([], [], label=label, **style)
            self._cols[key] = []
        for ax, ylabel in zip(
            axes, ("moment [N·m]", "angle [deg]", "contact point [mm]", "force [N]"), strict=True
        ):
            ax.set_ylabel(ylabel)
            ax.legend(loc="upper left", fontsize="small")
            ax.grid(True, alpha=0.3)
        axes[-1].set_xlabel("t [s]")
        self.event_lines: list[Any] = []
        self._phase = 0
        self._next = -math.inf
        self.redraws = 0
        self.closed = False

    def on_sample(self, sample: Sequence[Any], out: Any) -> None:
        """Keep the sample and its outputs; redraw every ``refresh_s`` of sample time."""
        t = float(sample[0])
        c = self._cols
        self.t.append(t)
        deg = 180.0 / math.pi
        valid = int(out.reason) == 0
        x = float(out.contact_point_m) * 1e3 if valid else math.nan
        f = float(out.force_n) if valid else math.nan
        xs = _or_nan(out.contact_point_std_m) * 1e3 if valid else math.nan
        fs = _or_nan(out.force_std_n) if valid else math.nan
        for key, value in (
            ("gamma1", sample[1]),
            ("gamma2", sample[2]),
            ("gamma1_f", out.gamma1_filtered_nm),
            ("gamma2_f", out.gamma2_filtered_nm),
            ("threshold", out.detection_threshold_nm),
            ("theta_m", float(sample[3]) * deg),
            ("theta_u", float(out.theta_u_filtered_rad) * deg),
            ("contact_point", x),
            ("contact_point_lo", x - xs),
            ("contact_point_hi", x + xs),
            ("force", f),
            ("force_lo", f - fs),
            ("force_hi", f + fs),
        ):
            c[key].append(float(value))
        self._phase = int(out.phase)
        if t >= self._next:
            self._next = t + self.refresh_s
            self.redraw()

    def on_event(self, event: Any) -> None:
        """Mark the event's impact (and release) on every axis."""
        for ax in self.axes:
            self.event_lines.append(ax.axvline(event.impact_time_s, color="C1", lw=1.0))
            if event.release_time_s is not None:
                self.event_lines.append(
                    ax.axvline(event.release_time_s, color="C1", lw=1.0, ls="--")
                )
        if event.valid:
            self.axes[2].set_title(
                f"contact: x_c = {event.contact_point_m * 1e3:.1f} mm, F_c = {event.force_n:.3f} N",
                fontsize="small",
            )

    def redraw(self) -> None:
        """Trim to the window, update the lines and draw."""
        if self.t and self.t[-1] - self.t[0] > self.window_s:
            cut = 0
            start = self.t[-1] - self.window_s
            while self.t[cut] < start:
                cut += 1
            del self.t[:cut]
            for col in self._cols.values():
                del col[:cut]
        for key, line in self.lines.items():
            line.set_data(self.t, self._cols[key])
        for ax in self.axes:
            ax.relim()
            ax.autoscale_view()
        label = _LABELS[self._phase] if 0 <= self._phase < len(_LABELS) else str(self._phase)
        self.figure.suptitle(f"beaksense live — {label}")
        self.redraws += 1
        canvas = self.figure.canvas
        canvas.draw_idle()
        if self.show:
            canvas.flush_events()

    def close(self) -> None:
        """A last redraw with every sample received."""
        if not self.closed:
            self.closed = True
            self.redraw()


def _or_nan(v: Any) -> float:
    return math.nan if v is None else float(v)


def is_interactive_backend(backend: str) -> bool:
    """Whether the matplotlib backend ``backend`` (a name, e.g. ``"tkagg"``) shows windows."""
    name = backend.lower()
    try:
        from matplotlib.backends import BackendFilter, backend_registry
    except ImportError:  # matplotlib < 3.9
        from matplotlib import rcsetup

        return name in {b.lower() for b in rcsetup.interactive_bk}  # type: ignore[attr-defined]  # matplotlib < 3.9 only
    builtin = {b.lower() for b in backend_registry.list_builtin(BackendFilter.INTERACTIVE)}
    if name in builtin:
        return True
    non_interactive = backend_registry.list_builtin(BackendFilter.NON_INTERACTIVE)
    # a third-party backend ("module://…"): assume it can show a window
    return name not in {b.lower() for b in non_interactive} and name != "inline"


def _bad_backend(exc: Exception) -> str:
    """One line for a matplotlib backend that cannot be used, naming ``MPLBACKEND``."""

    env = os.environ.get("MPLBACKEND")
    why = str(exc).split(";")[0].strip().removeprefix("Key backend: ")
    named = f"MPLBACKEND={env!r}" if env is not None else "the matplotlib backend"
    return (
        f"--plot-live: {named} cannot be used ({why}); set MPLBACKEND to an interactive "
        "backend (e.g. tkagg, qtagg) or unset it"
    )
