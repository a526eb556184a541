"""Tracking subcommands of the ``armtrack`` CLI (track, orientation, summary)."""

from __future__ import annotations


def add_commands(sub) -> None:
    """Register the tracking subcommands on an argparse subparsers object."""
