"""A progress bar for long flights: on a terminal only, and only once a flight takes a while.

:func:`refgov.flight.simulation.simulate` reports its progress to a callback every
:data:`PROGRESS_EVERY_SAMPLES` samples. :class:`FlightProgress` is that callback for the command
line: it stays silent for the first :data:`PROGRESS_AFTER_S` seconds of wall time (a 20 s
scenario is done by then and shows nothing), then draws a rich bar on stderr. It draws nothing
when stderr is not a terminal (piped, a log file, a test) or when disabled (``--json``).
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from typing import Any

__all__ = ["PROGRESS_AFTER_S", "PROGRESS_EVERY_SAMPLES", "FlightProgress", "flight_progress"]

#: A flight shows its bar once it has run this long, s of wall time.
PROGRESS_AFTER_S: float = 2.0
#: How often :func:`refgov.flight.simulation.simulate` calls its progress callback, samples.
PROGRESS_EVERY_SAMPLES: int = 250


class FlightProgress:
    """``progress(done, total)`` for :func:`refgov.flight.simulation.simulate`; see the module docstring.

    Parameters
    ----------
    label
        What the bar says (e.g. ``"paper-c, governed"``).
    enabled
        False draws nothing (``--json``).
    console
        The rich console to draw on (default: stderr); nothing is drawn unless it is a terminal.
    clock
        Wall clock, s (replaceable in tests).
    """

    def __init__(self, label: str, enabled: bool = True, console: Any = None,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        if enabled and console is None:
            from rich.console import Console

            console = Console(stderr=True)
        self.label = label
        self.console = console
        self.enabled = bool(enabled) and console is not None and bool(console.is_terminal)
        self.clock = clock
        self.started = clock()
        self.shown = False
        self._bar: Any = None
        self._task: Any = None

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled:
            return
        if self._bar is None:
            if self.clock() - self.started < PROGRESS_AFTER_S:
                return
            from rich.progress import (
                BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self._bar = Progress(TextColumn("[bold]flying[/bold] {task.description}"), BarColumn(),
                                 MofNCompleteColumn(), TimeElapsedColumn(), TimeRemainingColumn(),
                                 console=self.console, transient=True)
            self._task = self._bar.add_task(self.label, total=total, completed=done)
            self._bar.start()
            self.shown = True
        self._bar.update(self._task, completed=done, total=total)

    def close(self) -> None:
        """Remove the bar (it is transient: the terminal keeps only the command's own output)."""
        if self._bar is not None:
            self._bar.stop()
            self._bar = None


@contextlib.contextmanager
def flight_progress(label: str, enabled: bool = True, console: Any = None) -> Iterator[FlightProgress]:
    """A :class:`FlightProgress` closed at the end of the block (also on an error or Ctrl-C)."""
    bar = FlightProgress(label, enabled, console)
    try:
        yield bar
    finally:
        bar.close()
