"""The ROS 2 node: ``ros2 replay`` (a recording) and ``ros2 live`` (the sensor board)."""

from __future__ import annotations

import os
import signal
from pathlib import Path
from typing import Any

import click

from beaksense.cli.options import NON_NEGATIVE, POSITIVE, config_option, require_extras_or_exit
from beaksense.errors import BeaksenseError

_ROS_ARGS_HELP = (
    "ROS arguments after --ros-args (remappings, -p NAME:=VALUE parameters, "
    "--params-file FILE), passed to the node."
)
_SETTINGS = {"ignore_unknown_options": True}


def _ros_options(f: Any) -> Any:
    """``--stamp`` and the trailing ``--ros-args ...``."""
    f = click.argument("ros_args", nargs=-1, type=click.UNPROCESSED, metavar="[--ros-args ...]")(f)
    return click.option(
        "--stamp",
        type=click.Choice(["now", "sample"]),
        default="now",
        show_default=True,
        help="header.stamp: the node's clock when the sample is published, or the sample "
        "time t itself.",
    )(f)


_wait_option = click.option(
    "--wait-for-subscribers",
    "wait_s",
    type=NON_NEGATIVE,
    default=0.0,
    show_default=True,
    help="Before the first sample, wait up to this many seconds [s] until every topic has "
    "a subscriber (a subscriber that joins later misses what came before).",
)


def _wait(node: Any, wait_s: float) -> None:
    if wait_s > 0 and not node.wait_for_subscribers(wait_s):
        _err(f"warning: not every topic has a subscriber after {wait_s:g} s; going on")


def _check_ros_args(ros_args: tuple[str, ...]) -> list[str]:
    if ros_args and ros_args[0] != "--ros-args":
        raise click.UsageError(
            f"unexpected argument {ros_args[0]!r} (ROS arguments follow --ros-args)"
        )
    return list(ros_args)


def _require_ros2_or_exit() -> None:
    """Before any work: rclpy and the message packages, or one line naming the extra."""
    from beaksense.io.ros2_node import ros2_missing

    why = ros2_missing()
    if why is not None:
        raise click.ClickException(why)


def _err(line: str) -> None:
    click.echo(line, err=True)


def _open_node(ros_args: list[str], **kwargs: Any) -> Any:
    from beaksense.io.ros2_node import BeaksenseNode

    try:
        return BeaksenseNode(ros_args, **kwargs)
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc


def _recording_config(path: Path, force: bool) -> Any:
    """The configuration a replay of ``path`` runs with, as ``estimate`` chooses it: the
    recording's own, checked against the node's ``config_path`` (warnings as lines)."""

    def resolve(user: Any) -> Any:
        from beaksense.batch import resolve_config

        cfg, notes, _ = resolve_config(path, user, force)
        for note in notes:
            _err(f"warning: {note}")
        return cfg

    return resolve


def _announce(node: Any) -> None:

    domain = os.environ.get("ROS_DOMAIN_ID", "0")
    _err(
        f"# ROS 2 node {node.name} (domain {domain}, config {node.cfg.source}) publishing "
        f"{', '.join(node.topics)}"
    )


def _sigterm_as_interrupt() -> None:
    """SIGTERM stops the command as Ctrl-C does (the node is closed on the way out)."""

    def _raise(_signum: int, _frame: object) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _raise)


@click.group("ros2")
def ros2_group() -> None:
    """Run a ROS 2 node around the estimator (needs rclpy: the extra [ros2]).

    The node publishes /beaksense/joint_states (sensor_msgs/JointState), and for each valid
    estimate /beaksense/contact_point (geometry_msgs/PointStamped) and
    /beaksense/contact_force (geometry_msgs/WrenchStamped) and the force as an arrow
    /beaksense/force_arrow (visualization_msgs/Marker, deleted when the estimates stop),
    the phase on change
    (/beaksense/phase, std_msgs/UInt8) and each contact event as JSON
    (/beaksense/events, std_msgs/String), in frame beak_base; with the beaksense_msgs
    package installed, also /beaksense/samples and /beaksense/estimate, and the events
    as beaksense_msgs/ContactEvent (parameter beaksense_msgs:=false: not). Its parameters
    are config_path and every configuration key as section.key (read-only; a value given
    with --ros-args -p replaces the TOML's).
    """


@ros2_group.command("replay", context_settings=_SETTINGS)
@click.argument("file", type=click.Path(exists=True, path_type=Path))
@click.option(
    "--speed",
    type=POSITIVE,
    default=1.0,
    show_default=True,
    help="Replay at this many times the recording's own pace (> 0).",
)
@config_option(
    "Sensor configuration TOML (the node parameter config_path; default: the recording's "
    "own, else the paper's prototype)."
)
@click.option(
    "--force",
    is_flag=True,
    help="Use --config even where its sensor keys disagree with the recording's.",
)
@_wait_option
@_ros_options
def replay_cmd(
    file: Path,
    speed: float,
    config_path: Path | None,
    force: bool,
    wait_s: float,
    stamp: str,
    ros_args: tuple[str, ...],
) -> None:
    """Replay the recording FILE through the estimator, sample by sample at --speed times
    its pace, publishing as a live sensor would.

    The estimates are those of 'beaksense estimate FILE' (the same pipeline, sample by
    sample). At the end the node waits (up to 5 s per topic) until its subscribers have
    acknowledged every message, then exits.
    """
    args = _check_ros_args(ros_args)
    _require_ros2_or_exit()
    from beaksense.io.foxglove import ReplayPacer
    from beaksense.runner import estimate_file

    try:
        pacer = ReplayPacer(speed)
    except BeaksenseError as exc:
        raise click.ClickException(str(exc)) from exc
    resolve = _recording_config(file, force)
    node = _open_node(args, config_path=config_path, resolve=resolve, stamp=stamp)
    interrupted = False
    try:
        _sigterm_as_interrupt()
        _announce(node)
        _wait(node, wait_s)
        sink = node.sink()
        run = estimate_file(file, node.cfg, mode="streaming", sinks=[pacer, sink])
        for warning in run.warnings:
            _err(f"warning: {warning}")
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        node.close(ack_timeout_s=0.5 if interrupted else 5.0)
    _err(f"# published {sink.summary()}")
    click.echo(f"# {run.n_samples} samples replayed, {len(run.events)} contact event(s)")


@ros2_group.command("live", context_settings=_SETTINGS)
@click.option("--port", required=True, help="Serial device (e.g. /dev/ttyUSB0 or a pty link).")
@click.option(
    "--baud",
    type=click.IntRange(1, 100_000_000),
    default=115200,
    show_default=True,
    help="Baud rate, in [1, 1e8].",
)
@config_option(
    "Sensor configuration TOML (the node parameter config_path; its [calibration] converts "
    "raw readings; default: the paper's prototype)."
)
@click.option("--duration", type=POSITIVE, default=None, help="Stop after this many seconds (> 0).")
@click.option(
    "--exit-after-idle",
    type=POSITIVE,
    default=None,
    help="Stop after this many seconds without data (device gone or silent).",
)
@_wait_option
@_ros_options
def live_cmd(
    port: str,
    baud: int,
    config_path: Path | None,
    duration: float | None,
    exit_after_idle: float | None,
    wait_s: float,
    stamp: str,
    ros_args: tuple[str, ...],
) -> None:
    """Read the sensor board's line protocol on --port and publish what the estimator
    makes of each sample as it arrives (stamped with the node's clock by default).

    Stops at --duration, after --exit-after-idle, or on Ctrl-C / SIGTERM.
    """

    args = _check_ros_args(ros_args)
    _require_ros2_or_exit()
    require_extras_or_exit(("serial", "live (a serial port)"))
    from beaksense.io.live import echo_stdout, run_serial
    from beaksense.runner import LiveSession

    node = _open_node(args, config_path=config_path, stamp=stamp)
    stop = {"now": False}

    def _stop(_signum: int, _frame: object) -> None:
        stop["now"] = True

    try:
        signal.signal(signal.SIGTERM, _stop)
        signal.signal(signal.SIGINT, _stop)
        _announce(node)
        _wait(node, wait_s)
        sink = node.sink()
        session = LiveSession(node.cfg, None, echo_stdout, sinks=[sink])
        echo_stdout(f"# listening on {port} at {baud} baud")
        try:
            run_serial(
                session,
                port,
                baud,
                duration,
                exit_after_idle,
                should_stop=lambda: stop["now"],
            )
        finally:
            events = session.finish()
    finally:
        node.close(ack_timeout_s=0.5 if stop["now"] else 5.0)
    st = session.stats
    _err(f"# published {sink.summary()}")
    click.echo(
        f"# {st.received} samples received, {st.rejected_total} lines rejected, "
        f"{st.gaps} gap(s), {len(events)} contact event(s)"
    )
