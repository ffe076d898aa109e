"""Domain exceptions, all of them. Each subclasses a built-in so callers can catch broadly."""

from __future__ import annotations


class BeaksenseError(Exception):
    """Base class of every error raised on purpose by beaksense."""


class ConfigError(BeaksenseError, ValueError):
    """A sensor configuration file or value is wrong; the message names key and file."""


class LogFormatError(BeaksenseError, ValueError):
    """A recording is malformed.

    Read from a file, the message names the file, line (or row, message) and column; built
    from arrays, it names the column and the source.
    """


class ModelError(BeaksenseError, ValueError):
    """A model or filter function was asked for something outside its domain."""


class SimulationError(ModelError):
    """The simulator was asked for something it cannot do (bad scenario, step, mesh)."""


class UsageError(BeaksenseError, ValueError):
    """A function or command was called with an argument it does not take (an unknown
    mode, fault kind or format, the wrong number of values); the message says which."""


class WorkSizeError(UsageError):
    """A command's planned work (tasks, runs, simulation steps, map cells), counted before
    any of it is planned, exceeds its stated limit (:mod:`beaksense.worksize`); the message
    gives the planned size and the limit, and ``--force`` runs it anyway."""


class BeaksenseWarning(UserWarning):
    """Base class of every warning issued on purpose by beaksense."""


class ConfigWarning(BeaksenseWarning):
    """A configuration is accepted but probably not what was meant (the message says why),
    or a ``--config`` disagrees with a recording's own configuration and ``--force`` was
    given."""


class IgnoredKeysWarning(ConfigWarning):
    """A configuration gives keys (other than at their defaults) that the configured
    estimator does not read (``[estimator] method = "paper"`` with an auto-zero key, ...);
    the message names the keys and the method."""


class MissingExtraError(BeaksenseError, ImportError):
    """An optional dependency is not installed; the message names the pip extra to add."""


class OutputError(BeaksenseError, ValueError):
    """An output cannot be written as asked (wrong extension, it is an input, it exists
    without ``--force``, its directory is missing or read-only); the message names the
    option and the path."""


class DeviceTimeoutError(BeaksenseError, TimeoutError):
    """A serial device or its peer did not answer in time; the message names the device."""


__all__ = [
    "BeaksenseError",
    "BeaksenseWarning",
    "ConfigError",
    "ConfigWarning",
    "DeviceTimeoutError",
    "IgnoredKeysWarning",
    "LogFormatError",
    "MissingExtraError",
    "ModelError",
    "OutputError",
    "SimulationError",
    "UsageError",
    "WorkSizeError",
]
