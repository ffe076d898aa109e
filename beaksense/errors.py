"""Domain exceptions. Each subclasses a built-in so callers can catch broadly."""

from __future__ import annotations


class BeaksenseError(Exception):
    """Base class of every error raised on purpose by beaksense."""


class ConfigError(BeaksenseError, ValueError):
    """A sensor configuration file or value is wrong; the message names key and file."""


class LogFormatError(BeaksenseError, ValueError):
    """A recording is malformed; the message names the file, line and column."""


class ModelError(BeaksenseError, ValueError):
    """A model function was asked for something outside its domain."""
