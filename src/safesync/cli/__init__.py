"""Command-line interface: ``safesync inspect | run | check | bench``."""

from safesync.cli.app import main

__all__ = ["main"]
