"""Command-line interface: ``beaksense SUBCOMMAND`` (click)."""

from beaksense.cli.main import cli, main

__all__ = ["cli", "main"]
