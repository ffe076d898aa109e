"""Optional dependencies: import one, or fail with a message naming the pip extra.

The core (configuration, beam model, estimators, CSV) needs NumPy and SciPy alone; every
other dependency belongs to an extra of the ``beaksense`` distribution:

========== ============================== ==========================================
extra      packages                       for
========== ============================== ==========================================
``parquet`` pyarrow                       Parquet recordings
``mcap``   mcap, mcap-ros2-support        MCAP (ROS 2) recordings
``live``   pyserial                       the sensor board on a serial port
``plot``   matplotlib                     plots and the report's figures
``pandas`` pandas                         ``Recording.to_dataframe`` and friends
``dask``   dask, distributed              parallel batches of recordings, sweeps
``ros``    rosbags                        rosbag2 directories
``foxglove`` foxglove-sdk                 the Foxglove live view (``--foxglove``)
``elastica`` pyelastica                   the independent simulator (``--engine pyelastica``)
``control`` control (python-control)      the controller's plant model and margins
``ros2``   ros-jazzy-rclpy and messages   the ROS 2 node (``beaksense ros2``; Python 3.12)
``all``    all of the above but ``ros2``
========== ============================== ==========================================
"""

from __future__ import annotations

import importlib
from types import ModuleType
from typing import Any

from beaksense.errors import MissingExtraError

#: Top-level module → (distribution, extra).
EXTRAS: dict[str, tuple[str, str]] = {
    "pyarrow": ("pyarrow", "parquet"),
    "mcap": ("mcap", "mcap"),
    "mcap_ros2": ("mcap-ros2-support", "mcap"),
    "serial": ("pyserial", "live"),
    "matplotlib": ("matplotlib", "plot"),
    "pandas": ("pandas", "pandas"),
    "dask": ("dask", "dask"),
    "distributed": ("distributed", "dask"),
    "rosbags": ("rosbags", "ros"),
    "foxglove": ("foxglove-sdk", "foxglove"),
    "elastica": ("pyelastica", "elastica"),
    "control": ("control", "control"),
    "rclpy": ("ros-jazzy-rclpy", "ros2"),
}


def missing_extra(module: str, purpose: str = "") -> MissingExtraError:
    """The error for a missing optional module, naming its distribution and extra."""
    top = module.split(".")[0]
    dist, extra = EXTRAS.get(top, (top, "all"))
    what = f"{purpose} needs" if purpose else "needs"
    return MissingExtraError(
        f"{what} the optional package {dist!r}, which is not installed: "
        f"pip install 'beaksense[{extra}]'".strip()
    )


def require(module: str, purpose: str = "") -> ModuleType:
    """Import ``module`` (e.g. ``"pyarrow.parquet"``) or raise :class:`MissingExtraError`.

    Parameters
    ----------
    module : str
        The module to import.
    purpose : str
        What needs it, for the message (``"reading Parquet"``).

    Raises
    ------
    MissingExtraError
        The module (or one it imports) is not installed; the message names the extra.
    """
    try:
        return importlib.import_module(module)
    except ImportError:
        raise missing_extra(module, purpose) from None


class Figures:
    """The two pyplot calls the plots use, ``subplots`` and ``close``, without pyplot.

    The figures are plain :class:`matplotlib.figure.Figure` objects: they need no GUI,
    leave the user's matplotlib backend (and pyplot's list of open figures) alone, and save
    with ``fig.savefig``.
    """

    def subplots(self, *args: Any, figsize: Any = None, dpi: Any = None, **kwargs: Any) -> Any:
        """``(figure, axes)`` like :func:`matplotlib.pyplot.subplots`."""
        figure = require("matplotlib.figure", "plotting").Figure
        fig = figure(figsize=figsize, dpi=dpi)
        return fig, fig.subplots(*args, **kwargs)

    def close(self, fig: Any) -> None:
        """Nothing to do: the figure is not registered with pyplot."""


def figures() -> Figures:
    """A :class:`Figures` (raises :class:`MissingExtraError` without matplotlib)."""
    require("matplotlib", "plotting")
    return Figures()
