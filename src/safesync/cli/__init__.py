"""Command-line interface: ``safesync inspect | run | check | bench``."""

from safesync.cli.main import main

__all__ = ["main"]
