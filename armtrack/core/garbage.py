"""The cyclic garbage collector in a process armtrack owns (its command line, its orientation
worker): the package's imports kept out of the collector's passes.

Importing numpy, pandas, scipy and the package makes a few hundred thousand objects that
live until the process ends.  The collector walks all of them on each full pass while they
are made, and again when the interpreter finalizes, and finds next to nothing to free:
``armtrack track`` of 1 h at 100 Hz spent 0.08 s in collections (gc callbacks) and 0.11 s
of its 0.18 s of finalization in them (perf samples), 2026-12-18.  So a process armtrack owns
collects nothing while it imports, then freezes what it imported (:func:`gc.freeze`: out of
every later pass, finalization's too) and collects what its command makes as usual: the
same command then took a median 3.62 s against 3.98 s (7 runs each, interleaved, on a
virtual machine whose speed varies by a quarter), the same output to the byte.

Only for whole processes: a library caller's objects are its own business, and frozen
objects that turn into garbage are never collected.
"""

from __future__ import annotations

import gc


def pause_while_importing() -> None:
    """No collections until :func:`exempt_imports` (call first thing in the process)."""
    gc.disable()


def exempt_imports() -> None:
    """Keep everything made so far (the imports) out of the collector's passes, and
    collect again."""
    gc.freeze()
    gc.enable()
