"""A progress bar for long flights: on a terminal only, and only once a flight takes a while.

:func:`refgov.flight.simulation.simulate` reports its progress to a callback every
:data:`PROGRESS_EVERY_SAMPLES` samples. :class:`FlightProgress` is that callback for the command
line: it stays silent for the first :data:`PROGRESS_AFTER_S` seconds of wall time (a 20 s
scenario is done by then and shows nothing), then draws a rich bar on stderr. When stderr is
not a terminal (piped, a log file, CI) it writes instead one plain line every
:data:`PLAIN_EVERY_S` seconds (:class:`PlainProgress`); nothing when disabled (``--json``).
The jobs' bars (the demo, a sweep, a campaign) do the same through :func:`job_progress`.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from typing import Any

__all__ = [
    "PLAIN_EVERY_S", "PROGRESS_AFTER_S", "PROGRESS_EVERY_SAMPLES", "FlightProgress", "PlainProgress",
    "flight_progress", "job_progress",
]

#: A flight shows its bar once it has run this long, s of wall time.
PROGRESS_AFTER_S: float = 2.0
#: How often :func:`refgov.flight.simulation.simulate` calls its progress callback, samples.
PROGRESS_EVERY_SAMPLES: int = 250
#: Seconds between two plain progress lines when stderr is not a terminal.
PLAIN_EVERY_S: float = 10.0


class PlainProgress:
    """The part of :class:`rich.progress.Progress` the jobs use, as one plain line on stderr
    every :data:`PLAIN_EVERY_S` seconds at most: ``refgov: <label> <description>: 700 of 2000
    <unit> (35 %), 12 s``. For output that is not a terminal, where a bar would be noise.

    Parameters
    ----------
    label
        The job (``"sweep"``, ``"campaign"``, ``"demo"``, ``"flying"``).
    unit
        What is counted (``"points"``, ``"flights"``, ``"samples"``, ``"steps"``).
    stream
        Where the lines go (default: stderr at the time of writing).
    clock
        Wall clock, s (replaceable in tests).
    every
        Seconds between lines.
    """

    def __init__(self, label: str, unit: str = "steps", stream: Any = None,
                 clock: Callable[[], float] = time.perf_counter, every: float = PLAIN_EVERY_S) -> None:
        self.label, self.unit, self.stream, self.clock, self.every = label, unit, stream, clock, every
        self.started = self.last = clock()
        self.tasks: dict[int, dict[str, Any]] = {}

    def __enter__(self) -> PlainProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def start(self) -> None:
        """Nothing to start (rich's API)."""

    def stop(self) -> None:
        """Nothing to remove (rich's API)."""

    def add_task(self, description: str, total: float | None = None, completed: float = 0,
                 **_: Any) -> int:
        """A new task; returns its id."""
        task = len(self.tasks)
        self.tasks[task] = {"description": description, "total": total, "completed": completed}
        return task

    def advance(self, task: int, advance: float = 1) -> None:
        """``advance`` more done."""
        self.update(task, advance=advance)

    def update(self, task: int, *, description: str | None = None, completed: float | None = None,
               total: float | None = None, advance: float | None = None, **_: Any) -> None:
        """Change a task; a line when :data:`PLAIN_EVERY_S` have passed since the last."""
        t = self.tasks[task]
        if description is not None:
            t["description"] = description
        if total is not None:
            t["total"] = total
        if completed is not None:
            t["completed"] = completed
        if advance is not None:
            t["completed"] += advance
        now = self.clock()
        if now - self.last >= self.every:
            self.last = now
            self._line(t, now)

    def _line(self, t: dict[str, Any], now: float) -> None:
        import sys

        done, total = t["completed"], t["total"]
        count = f"{done:g} of {total:g} {self.unit}" if total else f"{done:g} {self.unit}"
        share = f" ({100 * done / total:.0f} %)" if total else ""
        text = " ".join(x for x in (self.label, t["description"]) if x)
        stream = self.stream if self.stream is not None else sys.stderr
        stream.write(f"refgov: {text}: {count}{share}, {now - self.started:.0f} s\n")
        stream.flush()


def job_progress(enabled: bool, label: str, unit: str, *columns: Any, console: Any = None,
                 **options: Any) -> Any:
    """A job's progress display: a rich :class:`~rich.progress.Progress` (``columns``, ``options``)
    on a terminal, a :class:`PlainProgress` otherwise, a disabled rich one when not ``enabled``.

    Parameters
    ----------
    enabled
        False shows nothing (``--json``).
    label, unit
        For the plain lines.
    *columns, console, **options
        For the rich bar (console: stderr by default).
    """
    from rich.console import Console
    from rich.progress import Progress

    console = console or Console(stderr=True)
    if enabled and not console.is_terminal:
        return PlainProgress(label, unit)
    return Progress(*columns, console=console, disable=not enabled, **options)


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
        terminal = console is not None and bool(console.is_terminal)
        self.enabled = bool(enabled) and terminal
        # not a terminal: a plain line every PLAIN_EVERY_S instead of the bar
        self._plain = PlainProgress("flying", "samples", clock=clock) if enabled and not terminal else None
        self._plain_task = None if self._plain is None else self._plain.add_task(label)
        self.clock = clock
        self.started = clock()
        self.shown = False
        self._bar: Any = None
        self._task: Any = None

    def __call__(self, done: int, total: int) -> None:
        if self._plain is not None:
            self._plain.update(self._plain_task, completed=done, total=total)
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
