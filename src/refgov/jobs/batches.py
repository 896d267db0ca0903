"""Journaled batches of tasks on ``dask.distributed``: what the sweep and the campaigns share.

A job (an envelope sweep, a verification campaign) is a list of *batches*: each a few items
(points, flights) flown by one task that may depend on another task's result (the set design of
its vehicle). :func:`run_batches` submits the dependencies once, then the batches, at most
``max_in_flight`` at a time (``retries`` each, so a lost worker's tasks run again elsewhere),
collects them with ``as_completed`` and appends every finished item to the job's
:class:`refgov.jobs.journaled.Journal` (flushed and fsynced) as it arrives, under a rich progress
bar. :func:`connect` gives the client: an embedded :class:`distributed.LocalCluster` of
``workers`` processes with one thread each, or the scheduler at ``scheduler``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from refgov.base.errors import ConfigError

__all__ = [
    "LOOPBACK", "SCHEDULER_TIMEOUT_S", "Batch", "BatchOutcome", "check_int", "connect", "progress_bar",
    "remove_if_unused", "run_batches",
]

#: The only interface the embedded cluster listens on.
LOOPBACK: str = "127.0.0.1"

#: How long to wait for an existing scheduler (``--scheduler``) before giving up, s.
SCHEDULER_TIMEOUT_S: float = 20.0


@contextlib.contextmanager
def connect(scheduler: str | None, workers: int, client: Any, *,
            timeout: float = SCHEDULER_TIMEOUT_S, what: str = "A sweep") -> Iterator[tuple[Any, str]]:
    """A Dask client: the given one (left open), one for ``scheduler``, or one on a new LocalCluster.

    Yields ``(client, address)``; ``address`` is ``"local"`` for the embedded cluster.

    Raises
    ------
    ConfigError
        If the scheduler cannot be reached within ``timeout`` seconds, or distributed is missing
        (the message names ``what`` and the extra).
    """
    if client is not None:
        yield client, str(getattr(client, "scheduler", None) and client.scheduler.address)
        return
    from refgov.base.extras import require

    require("distributed", "sweep", what)
    from dask.distributed import Client, LocalCluster

    if scheduler:
        try:
            c = Client(scheduler, timeout=f"{timeout}s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise ConfigError(f"Cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        try:
            yield c, scheduler
        finally:
            c.close()
        return
    import multiprocessing.resource_tracker

    import dask

    from refgov.base.interrupts import interrupts_blocked

    # The cluster's event-loop thread and the worker processes it starts (and restarts) begin
    # with SIGINT blocked: a terminal's Ctrl-C reaches the whole process group, and a worker
    # would print a KeyboardInterrupt traceback; this process alone handles it. (SIGTERM stays
    # open: the nanny stops its workers by SIGTERM.) The resource tracker is started first:
    # starting it unblocks SIGINT in the thread that does (CPython 3.11's ensure_running ends
    # with SIG_UNBLOCK, not the previous mask), which would be the event-loop thread.
    multiprocessing.resource_tracker.ensure_running()
    # Nothing listens beyond the loopback. The scheduler always starts an HTTP server (Dask has
    # no switch for it); here it binds to 127.0.0.1 on a free port (not 8787, where another
    # cluster on the machine gives a "Port 8787 is already in use" warning; ":0" alone would
    # mean every interface) and serves the health check only: no dashboard, none of the
    # /info pages (workers, logs, call stacks, exceptions) nor /eventstream. The scheduler and
    # the workers (their own HTTP servers too) listen on ``host``.
    with interrupts_blocked(), \
            dask.config.set({"distributed.scheduler.http.routes": ["distributed.http.health"]}):
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host=LOOPBACK,
            dashboard_address=None,
            scheduler_kwargs={"dashboard_address": f"{LOOPBACK}:0"},
            # A task's failure comes back as its future's exception (reported in one line), a
            # dead worker's tasks are retried: the workers' own log lines only ever add noise on
            # stderr, e.g. "Failed to communicate with scheduler" tracebacks when the job is
            # interrupted.
            silence_logs=logging.CRITICAL,
        )
    # silence_logs quiets the cluster's handler while it runs, but an interrupted job's client
    # still logs its closed comms ("Batched Comm Closed", a CommClosedError traceback) on the
    # way out: this process's distributed loggers stay quiet until the job has closed cleanly.
    quiet = logging.getLogger("distributed")
    level = quiet.level
    quiet.setLevel(logging.CRITICAL)
    closed = False
    try:
        c = Client(cluster)
        c.register_plugin(QuietWarnings(), name="refgov-quiet-warnings")
        try:
            yield c, "local"
        finally:
            c.close()
        closed = True
    finally:
        cluster.close()
        if closed:
            quiet.setLevel(level)


try:  # the class must live at module level for the workers to unpickle it
    from distributed.diagnostics.plugin import WorkerPlugin as _WorkerPlugin
except ImportError:  # the sweep extra is missing: connect() says so before it is needed
    _WorkerPlugin = object


class QuietWarnings(_WorkerPlugin):  # type: ignore[misc, valid-type]
    """A Dask worker plugin: the embedded cluster's workers drop refgov's own warnings (a model
    out of its depth, said once by the job's own process for each vehicle), which would reach
    the terminal as Python's two-line warnings from every worker."""

    def setup(self, worker: Any) -> None:
        """Run on each worker as it starts (restarted ones too)."""
        import warnings

        from refgov.base.errors import RefgovWarning

        del worker
        warnings.simplefilter("ignore", RefgovWarning)


def progress_bar(enabled: bool, total: int, done: int, label: str = "sweep",
                 unit: str = "points") -> tuple[Any, Any]:
    """A rich progress bar on stderr (``label`` in bold, ``unit`` as its description) and its
    task; plain lines when stderr is not a terminal (:func:`refgov.base.progress.job_progress`)."""
    from rich.progress import (
        BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn,
    )

    from refgov.base.progress import job_progress

    progress = job_progress(  # a plain line every 10 s when stderr is not a terminal
        enabled, label, unit,
        TextColumn(f"[bold]{label}[/bold] {{task.description}}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        transient=False,
    )
    task = progress.add_task("" if not hasattr(progress, "columns") else unit, total=total,
                             completed=done)
    return progress, task


def check_int(name: str, value: Any, minimum: int, what: str = "Sweep") -> int:
    """``value`` as an int ``>= minimum``, else ConfigError ``"<what> option '<name>' ..."``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ConfigError(f"{what} option '{name}' must be an integer >= {minimum}, got {value!r}.")
    return int(value)


def remove_if_unused(out: Path, created: bool, journal_name: str) -> None:
    """Remove ``out`` if this run created it and it holds only an empty journal."""
    if not created or not out.is_dir():
        return
    entries = list(out.iterdir())
    if all(e.name == journal_name and e.stat().st_size == 0 for e in entries):
        for e in entries:
            e.unlink()
        out.rmdir()


@dataclasses.dataclass
class Batch:
    """Items flown by one task: ``task(payload, dependency_result, *task_args)`` returns one row
    per id, in order.

    Attributes
    ----------
    ids : list of str
        The journal ids of the items.
    payload : Any
        The task's first argument (picklable).
    dependency : str or None
        Key of the dependency task whose result is the task's second argument (None: None).
    """

    ids: list[str]
    payload: Any
    dependency: str | None = None


@dataclasses.dataclass
class BatchOutcome:
    """What :func:`run_batches` did.

    Attributes
    ----------
    new_ids : list of str
        Items journaled by this run.
    failures : list of (str, str)
        ``(id, error)`` of the items whose task failed (not journaled; a rerun tries again).
    seconds : float
        Wall time from the first submission to the last result.
    dependencies : dict
        Per dependency key: ``("finished", result)``, ``("error", message)`` or ``(status, None)``.
    """

    new_ids: list[str]
    failures: list[tuple[str, str]]
    seconds: float
    dependencies: dict[str, tuple[str, Any]]


def run_batches(
    client: Any,
    batches: Sequence[Batch],
    journal: Any,
    *,
    task: Callable[..., list[dict[str, Any]]],
    task_args: tuple[Any, ...] = (),
    dependencies: Mapping[str, tuple[Callable[..., Any], tuple[Any, ...]]] | None = None,
    progress: bool = True,
    label: str = "sweep",
    unit: str = "points",
    total: int = 0,
    done: int = 0,
    max_in_flight: int = 8,
    retries: int = 2,
    stop_after: int | None = None,
    logger: logging.Logger | None = None,
) -> BatchOutcome:
    """Submit the dependencies and the batches, journal every finished item; see the module docstring.

    Parameters
    ----------
    client
        A :class:`distributed.Client`.
    batches
        What to fly, in submission order.
    journal
        An open journal (``append_many([(id, row), ...]) -> recorded ids``).
    task, task_args
        The batch task and its extra arguments.
    dependencies
        ``{key: (function, args)}``: submitted once each (when a batch needs it); their futures
        stay on the cluster and the batch tasks depend on them.
    progress, label, unit, total, done
        The progress bar: shown when ``progress``, ``done`` of ``total`` items already finished.
    max_in_flight, retries
        Tasks submitted at a time; Dask retries of each task.
    stop_after
        Stop after this many new items (the rest are cancelled): an interrupted run, on purpose.
    logger
        Where failed tasks are reported (warning).
    """
    from dask.distributed import as_completed

    log = logger or logging.getLogger(__name__)
    dependencies = dependencies or {}
    t0 = time.perf_counter()
    futures: dict[str, Any] = {}
    for batch in batches:
        key = batch.dependency
        if key is not None and key not in futures:
            function, args = dependencies[key]
            futures[key] = client.submit(function, *args, retries=retries, pure=False)
    queue = iter(batches)
    pending: dict[str, tuple[Any, Batch]] = {}
    ac = as_completed()
    new_ids: list[str] = []
    failures: list[tuple[str, str]] = []

    def submit_next() -> bool:
        batch = next(queue, None)
        if batch is None:
            return False
        dep = futures.get(batch.dependency) if batch.dependency is not None else None
        fut = client.submit(task, batch.payload, dep, *task_args, retries=retries, pure=False)
        pending[fut.key] = (fut, batch)
        ac.add(fut)
        return True

    bar, bar_task = progress_bar(progress, total, done, label, unit)
    stopped = False
    with bar:
        for _ in range(max_in_flight):
            if not submit_next():
                break
        for fut in ac:
            _, batch = pending.pop(fut.key)
            try:
                rows = fut.result()
            except Exception as exc:  # a failed dependency or task: report, do not journal
                message = f"{type(exc).__name__}: {exc}".strip()
                failures.extend((i, message) for i in batch.ids)
                log.warning("%s: %d %s failed: %s", label, len(batch.ids), unit, message)
            else:
                new_ids.extend(journal.append_many(zip(batch.ids, rows)))  # one fsync per task
            fut.release()
            bar.advance(bar_task, len(batch.ids))
            if stop_after is not None and len(new_ids) >= stop_after:
                stopped = True
                break
            submit_next()
        if stopped:
            for f, _ in pending.values():
                f.cancel()
            pending.clear()
    seconds = time.perf_counter() - t0
    results: dict[str, tuple[str, Any]] = {}
    for key, fut in futures.items():
        if fut.status == "finished":
            results[key] = ("finished", fut.result())
        elif fut.status == "error":
            results[key] = ("error", f"{type(fut.exception()).__name__}: {fut.exception()}")
        else:
            results[key] = (str(fut.status), None)
        fut.release()
    return BatchOutcome(new_ids, failures, seconds, results)
