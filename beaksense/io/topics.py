"""Which topic of an MCAP file or a rosbag2 directory holds the samples.

One rule for both formats (:func:`resolve_samples_topic`):

* ``topic=None`` (the default): ``/beaksense/samples`` when the recording has it; else, when
  exactly one topic ends in ``/beaksense/samples`` (a namespaced node, such as
  ``/robot1/beaksense/samples``), that one, with a warning naming it; several such topics
  are an error naming them, and so is none.
* ``topic`` given: that topic when the recording has it; else, read as a namespace,
  ``topic + "/beaksense/samples"`` (``/robot1`` reads ``/robot1/beaksense/samples``). A
  name without a leading ``/`` gets one (``robot1`` is ``/robot1``); ``/`` is the root
  namespace (``/beaksense/samples``, exactly). Neither present is an error naming the
  candidates.

The topics that go with the samples (the extra columns of an MCAP) are their siblings in
the same namespace (:func:`sibling_topic`): ``/robot1/beaksense/sample_extras`` beside
``/robot1/beaksense/samples``.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from pathlib import Path

from beaksense.errors import BeaksenseWarning, LogFormatError

#: The samples topic of a beaksense node outside any namespace (docs/formats.md).
DEFAULT_SAMPLES_TOPIC = "/beaksense/samples"


def normalized_topic(topic: str) -> str:
    """``topic`` as a fully qualified ROS 2 name: a leading ``/``, no trailing ``/``
    (``robot1/`` → ``/robot1``; ``/`` stays ``/``)."""
    return "/" + topic.strip().strip("/")


def sibling_topic(samples_topic: str, name: str) -> str:
    """The topic ``name`` in the namespace of ``samples_topic``:
    ``sibling_topic("/robot1/beaksense/samples", "sample_extras")`` is
    ``/robot1/beaksense/sample_extras``."""
    parent = samples_topic.rstrip("/").rpartition("/")[0]
    return f"{parent}/{name}"


def _listed(names: Iterable[str]) -> str:
    return ", ".join(sorted(set(names))) or "none"


def resolve_samples_topic(path: str | Path, topics: Iterable[str], topic: str | None = None) -> str:
    """The samples topic of a recording whose topics are ``topics`` (rule of this module).

    Parameters
    ----------
    path : path
        The recording, for the messages.
    topics : iterable of str
        Every topic the recording has.
    topic : str, optional
        The topic asked for, or its namespace; None for the default.

    Returns
    -------
    str
        The topic to read.

    Raises
    ------
    LogFormatError
        The topic asked for is not there (neither as a topic nor as a namespace), an empty
        name, or, by default, no ``/beaksense/samples`` and no single namespaced one: the
        message names the candidates.
    """
    names = set(topics)
    namespaced = sorted(n for n in names if n.endswith(DEFAULT_SAMPLES_TOPIC))
    if topic is None:
        if DEFAULT_SAMPLES_TOPIC in names:
            return DEFAULT_SAMPLES_TOPIC
        if len(namespaced) == 1:
            warnings.warn(
                f"{path}: no {DEFAULT_SAMPLES_TOPIC} topic; reading {namespaced[0]}, the only "
                f"topic ending in {DEFAULT_SAMPLES_TOPIC} (--topic chooses a topic)",
                BeaksenseWarning,
                stacklevel=3,
            )
            return namespaced[0]
        if namespaced:
            raise LogFormatError(
                f"{path}: no {DEFAULT_SAMPLES_TOPIC} topic, and {len(namespaced)} topics end "
                f"in {DEFAULT_SAMPLES_TOPIC}: {', '.join(namespaced)}; choose one with "
                f"--topic (topic= in Python), as a topic or its namespace (--topic "
                f"{namespaced[0][: -len(DEFAULT_SAMPLES_TOPIC)]})"
            )
        raise LogFormatError(f"{path}: no {DEFAULT_SAMPLES_TOPIC} topic (topics: {_listed(names)})")
    if not topic.strip():
        raise LogFormatError(f"{path}: topic {topic!r} is not a topic name")
    wanted = normalized_topic(topic)
    if wanted in names:
        return wanted
    under = wanted.rstrip("/") + DEFAULT_SAMPLES_TOPIC  # "/": the root namespace
    if under in names:
        return under
    hint = f"topics ending in {DEFAULT_SAMPLES_TOPIC}: {_listed(namespaced)}; "
    raise LogFormatError(
        f"{path}: no topic {wanted} nor {under} ({hint if namespaced else ''}topics: "
        f"{_listed(names)})"
    )
