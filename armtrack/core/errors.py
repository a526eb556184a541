"""Errors that armtrack reports to users as one line, without a traceback."""

from __future__ import annotations

from pathlib import Path


class ArmtrackError(Exception):
    """A problem with the user's input or request; the CLI prints it and exits with 2.

    Parameters
    ----------
    source : str or Path or None
        The file (or other input) at fault; named first in the message.
    problem : str
        What is wrong, in one line.
    """

    def __init__(self, source: str | Path | None, problem: str):
        self.source = None if source is None else str(source)
        self.problem = problem
        super().__init__(problem if source is None else f"{source}: {problem}")


class ArmtrackWarning(UserWarning):
    """Something questionable in the input that armtrack can work around."""


def quietly(function, *args, **kwargs):
    """Call ``function`` with :class:`ArmtrackWarning` silenced (batch jobs that tabulate)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ArmtrackWarning)
        return function(*args, **kwargs)
