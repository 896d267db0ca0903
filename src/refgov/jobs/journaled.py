"""Journaled runs: the skeleton that an envelope sweep and a verification campaign share.

A job is a list of *items* (sweep points, campaign flights), each with an ``id``. Each finished
item is one line ``{"id": ..., "row": {...}}`` of ``journal.jsonl`` (:class:`Journal`), written,
flushed and fsynced (once for a task's items) before the job moves on, so a crash (or a killed
run) loses at most the items being written. On reading, a torn last line (the crash happened mid-write) is ignored, and
repeated ids keep their first record: the table rebuilt from the journal holds every finished
item exactly once. The file is locked (``flock``) while a job writes to it, so two jobs cannot
share one output folder; the lock goes away with the process that held it.

:func:`run_journaled` is the run: it opens the journal, skips the items it already holds, flies
the rest as :mod:`refgov.jobs.batches` on a Dask cluster, and gives back the rows of every
finished item in the job's order (:class:`JournaledRun`); a run that fails or is interrupted
before anything was journaled leaves no folder behind. :func:`finish` draws the figures and
writes ``summary.json``. What a task is, how a row is judged and what else is written stay
with each job (:mod:`refgov.jobs.sweep.engine`, :mod:`refgov.jobs.campaign.engine`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import math
import os
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import AbstractContextManager
from pathlib import Path
from typing import Any, ClassVar, Protocol, TextIO

from refgov.base.errors import ConfigError
from refgov.io.inputs import read_text
from refgov.io.results import save_figure, write_json
from refgov.jobs.batches import Batch, BatchOutcome, check_int, remove_if_unused, run_batches

try:  # POSIX; without it the journal is still correct for one writer at a time
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

__all__ = [
    "JOURNAL_NAME", "SUMMARY_NAME", "Journal", "JournaledOutcome", "JournaledRun",
    "check_run_options", "finish",
    "journaled_points", "numbers_only", "read_journal", "run_journaled",
]

JOURNAL_NAME = "journal.jsonl"
SUMMARY_NAME = "summary.json"


def _plain(value: Any) -> Any:
    kind = type(value)
    if kind is float:  # most of a row: a plain float, a string, an int (fast paths, same answer)
        return value if math.isfinite(value) else None
    if kind is str or kind is int or value is None:
        return value
    if isinstance(value, float) and not math.isfinite(value):
        return None  # JSON has no NaN; read back as NaN by the table builder
    if hasattr(value, "item"):
        return _plain(value.item())
    return value


#: What a journal's row may hold: ``check(row)`` is True for a row its job wrote.
RowCheck = Callable[[Mapping[str, Any]], bool]


def numbers_only(row: Mapping[str, Any]) -> bool:
    """A sweep's row: numbers (NaN as null) besides its ``id``."""
    return all(k == "id" or v is None or (isinstance(v, (int, float)) and not isinstance(v, bool))
               for k, v in row.items())


def read_journal(path: str | os.PathLike[str], check: RowCheck = numbers_only
                 ) -> tuple[dict[str, dict[str, Any]], int]:
    """Rows of a journal file by id (first record of each id wins) and the count of bad lines.

    A missing file is an empty journal. Lines that are not a complete JSON record with an
    ``id`` and a ``row`` that passes ``check`` (a torn last line, an edited one) are counted and
    skipped: their points are flown again.
    """
    rows: dict[str, dict[str, Any]] = {}
    bad = 0
    p = Path(path)
    if not p.exists():
        return rows, 0
    # The one input boundary: a journal is ASCII JSON lines (json.dumps escapes the rest), so a
    # file that is not UTF-8 text is no refgov journal and is refused, not read as torn lines.
    text = read_text(p, "journal")
    for line in text.splitlines():
        line = line.strip()
        if not line:
            continue
        try:
            rec = json.loads(line)
            pid, row = rec["id"], rec["row"]
            if not isinstance(pid, str) or not isinstance(row, dict) or not check(row):
                raise TypeError  # not a record this job wrote
        except (ValueError, KeyError, TypeError, RecursionError):
            bad += 1
            continue
        rows.setdefault(pid, row)
    return rows, bad


def journaled_points(folder: str | os.PathLike[str], point_ids: Iterable[str],
                     check: RowCheck = numbers_only) -> int:
    """How many of ``point_ids`` the journal in ``folder`` holds (0 if it is missing or unreadable):
    what an interrupted sweep or campaign keeps (:func:`refgov.base.interrupts.resumable`)."""
    try:
        rows, _ = read_journal(Path(folder) / JOURNAL_NAME, check)
    except (ConfigError, OSError):
        return 0
    return sum(1 for pid in point_ids if pid in rows)


class Journal:
    """Append-only journal of finished items in ``folder/journal.jsonl``; use as a context manager.

    Parameters
    ----------
    folder
        The job's output folder (created if missing).
    job
        What writes it, for the error message (``"sweep"``, ``"campaign"``).
    check
        What a row of this job may hold (:func:`numbers_only` for a sweep); other lines are bad.

    Raises
    ------
    ConfigError
        If another process is writing to the same journal.
    """

    def __init__(self, folder: str | os.PathLike[str], job: str = "sweep",
                 check: RowCheck = numbers_only) -> None:
        self.folder = Path(folder)
        self.job = job
        self.check = check
        self.path = self.folder / JOURNAL_NAME
        self._file: TextIO | None = None
        self.rows: dict[str, dict[str, Any]] = {}
        self.bad_lines = 0

    def __enter__(self) -> Journal:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def open(self) -> None:
        """Lock the journal, read what it holds and make it ready for appending."""
        self.folder.mkdir(parents=True, exist_ok=True)
        f = open(self.path, "a+", encoding="utf-8")
        if fcntl is not None:
            try:
                fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                f.close()
                raise ConfigError(
                    f"Another {self.job} is writing to {self.folder}; wait for it or choose another --out."
                ) from None
        self._file = f
        self.rows, self.bad_lines = read_journal(self.path, self.check)
        # A torn last line must not swallow the next record: end the file with a newline.
        f.seek(0, os.SEEK_END)
        if f.tell() > 0:
            with open(self.path, "rb") as raw:
                raw.seek(-1, os.SEEK_END)
                if raw.read(1) != b"\n":
                    f.write("\n")
                    self._sync()

    def _sync(self) -> None:
        assert self._file is not None
        self._file.flush()
        os.fsync(self._file.fileno())

    def __contains__(self, point_id: str) -> bool:
        return point_id in self.rows

    def __len__(self) -> int:
        return len(self.rows)

    def append(self, point_id: str, row: Mapping[str, Any]) -> bool:
        """Record a finished item durably (flush + fsync). Returns False if it was already there."""
        return bool(self.append_many([(point_id, row)]))

    def append_many(self, records: Iterable[tuple[str, Mapping[str, Any]]]) -> list[str]:
        """Record the finished items of one task durably, with one flush + fsync for all of them.

        A crash mid-write loses at most these records (a torn last line is skipped on reading),
        which the next run flies again. Returns the ids recorded (those not already there).
        """
        if self._file is None:
            raise RuntimeError("journal is not open")
        new: dict[str, dict[str, Any]] = {}
        lines: list[str] = []
        for point_id, row in records:
            if point_id in self.rows or point_id in new:
                continue
            clean = new[point_id] = {str(k): _plain(v) for k, v in row.items()}
            lines.append(json.dumps({"id": point_id, "row": clean}, separators=(",", ":")) + "\n")
        if lines:  # an fsync per record cost ~4 ms each here: a campaign's main loop waited on them
            self._file.write("".join(lines))
            self._sync()
            self.rows.update(new)
        return list(new)

    def close(self) -> None:
        """Release the lock and close the file."""
        if self._file is not None:
            with contextlib.suppress(OSError):
                self._sync()
            self._file.close()  # closing drops the flock
            self._file = None

    def records(self) -> Iterator[tuple[str, dict[str, Any]]]:
        """(id, row) of every recorded item, in the order first recorded."""
        return iter(self.rows.items())


# ---------------------------------------------------------------------------- the run
class Item(Protocol):
    """What a job flies: anything with a journal ``id`` (a sweep point, a campaign flight)."""

    @property
    def id(self) -> str: ...


def check_run_options(what: str, workers: Any, chunk_size: Any, retries: Any, stop_after: Any, *,
                      chunk_size_optional: bool = False) -> tuple[int, int | None, int, int | None]:
    """``(workers, chunk_size, retries, stop_after)`` checked as integers (``stop_after`` may be
    None, ``chunk_size`` too when ``chunk_size_optional``), else ConfigError
    ``"<what> option '<name>' must be an integer >= ..."``."""
    workers = check_int("workers", workers, 1, what)
    if chunk_size is not None or not chunk_size_optional:
        chunk_size = check_int("chunk_size", chunk_size, 1, what)
    retries = check_int("retries", retries, 0, what)
    if stop_after is not None:
        stop_after = check_int("stop_after", stop_after, 1, what)
    return workers, chunk_size, retries, stop_after


@dataclasses.dataclass
class JournaledRun:
    """What :func:`run_journaled` did.

    Attributes
    ----------
    rows : list of dict
        ``row(journal row)`` of every finished item (journaled before or by this run), in the
        job's order.
    total : int
        Items of the job.
    finished_ids : list of str
        Ids of ``rows``.
    resumed : int
        Items the journal held before this run.
    stale : int
        Journal records of items that are not in the job.
    bad_lines : int
        Torn or foreign journal lines (skipped).
    address : str or None
        The scheduler (``"local"`` for an embedded cluster; None when nothing was left to fly).
    workers : int
        Workers of the cluster (0 when nothing was left to fly).
    batches : BatchOutcome or None
        What :func:`refgov.jobs.batches.run_batches` did (None when nothing was left to fly).
    """

    rows: list[dict[str, Any]]
    total: int
    finished_ids: list[str]
    resumed: int
    stale: int
    bad_lines: int
    address: str | None = None
    workers: int = 0
    batches: BatchOutcome | None = None

    @property
    def new_ids(self) -> list[str]:
        """Items journaled by this run."""
        return self.batches.new_ids if self.batches is not None else []

    @property
    def failures(self) -> list[tuple[str, str]]:
        """``(id, error)`` of the items whose task failed this run (not journaled)."""
        return self.batches.failures if self.batches is not None else []

    @property
    def seconds(self) -> float:
        """Wall time of the flights, s (0 when nothing was left to fly)."""
        return self.batches.seconds if self.batches is not None else 0.0

    @property
    def dependencies(self) -> dict[str, tuple[str, Any]]:
        """Per dependency (set design) key: ``(status, result or message)``."""
        return self.batches.dependencies if self.batches is not None else {}

    def counts(self, unit: str) -> dict[str, Any]:
        """``{unit, completed_<unit>, new_<unit>, resumed_<unit>, failed_<unit>,
        remaining_<unit>, errors}`` of the summary (``errors``: the first five distinct)."""
        failed = {i for i, _ in self.failures} - set(self.finished_ids)
        return {
            unit: self.total,
            f"completed_{unit}": len(self.rows),
            f"new_{unit}": len(self.new_ids),
            f"resumed_{unit}": self.resumed,
            f"failed_{unit}": len(failed),
            f"remaining_{unit}": self.total - len(self.rows),
            "errors": list(dict.fromkeys(msg for _, msg in self.failures))[:5],
        }

    def timing(self, flights_per_item: int = 1) -> dict[str, Any]:
        """``{flight_seconds, flights_per_second}`` of this run's flights."""
        flights = flights_per_item * len(self.new_ids)
        return {
            "flight_seconds": round(self.seconds, 3),
            "flights_per_second": (flights / self.seconds) if self.seconds > 0 else None,
        }

    def cluster(self) -> dict[str, Any]:
        """``{scheduler, workers}``."""
        return {"scheduler": self.address, "workers": self.workers}

    def journal_health(self) -> dict[str, int]:
        """``{stale_journal_records, torn_journal_lines}``."""
        return {"stale_journal_records": self.stale, "torn_journal_lines": self.bad_lines}


def run_journaled(
    items: Sequence[Item],
    out: Path,
    *,
    connect: Callable[[], AbstractContextManager[tuple[Any, str]]],
    plan: Callable[[list[Any]], tuple[list[Batch], dict[str, tuple[Callable[..., Any], tuple[Any, ...]]]]],
    row: Callable[[dict[str, Any]], dict[str, Any]],
    task: Callable[..., list[dict[str, Any]]],
    task_args: tuple[Any, ...] = (),
    job: str = "sweep",
    check: RowCheck = numbers_only,
    workers: int = 1,
    progress: bool = True,
    unit: str = "points",
    max_in_flight: int | None = None,
    retries: int = 2,
    stop_after: int | None = None,
    logger: logging.Logger | None = None,
) -> JournaledRun:
    """Fly the items of a job that ``out``'s journal does not hold yet; resumable.

    Opens (and locks) ``out/journal.jsonl``; if items are missing from it, connects
    (``connect()``, a context manager yielding ``(client, address)``), cuts them into batches and
    their dependencies (``plan(todo)``) and runs them (:func:`refgov.jobs.batches.run_batches`,
    the progress bar labelled ``job`` and counting ``unit``; ``max_in_flight`` None: 4 tasks per
    worker, at least 8), journaling each finished item. Then it closes the journal. On any error
    or interrupt the journal is closed and a folder this run created that holds only an empty
    journal is removed, so nothing is left behind; what was journaled stays for the next run.

    Parameters
    ----------
    items
        The job's items, in its order (each with an ``id``).
    row
        A journal row as the job's table row.
    job, check
        The journal's job name and row check (:class:`Journal`).
    workers
        The LocalCluster's workers, reported when the scheduler does not say how many it has.

    Raises
    ------
    ConfigError
        If another job is writing to ``out`` (or ``connect`` cannot reach its scheduler).
    """
    created = not out.exists()
    try:
        journal = Journal(out, job=job, check=check).__enter__()
    except BaseException:
        remove_if_unused(out, created, JOURNAL_NAME)
        raise
    try:
        ids = {item.id for item in items}
        stale = sum(1 for i in journal.rows if i not in ids)
        todo = [item for item in items if item.id not in journal]
        run = JournaledRun([], len(items), [], len(items) - len(todo), stale, 0)
        if todo:
            with connect() as (client, run.address):
                run.workers = len(client.scheduler_info().get("workers", {})) or workers
                batch_list, dependencies = plan(todo)
                run.batches = run_batches(
                    client, batch_list, journal, task=task, task_args=task_args,
                    dependencies=dependencies, progress=progress, label=job, unit=unit,
                    total=len(items), done=run.resumed,
                    max_in_flight=max_in_flight or max(8, 4 * run.workers), retries=retries,
                    stop_after=stop_after, logger=logger,
                )
        run.finished_ids = [item.id for item in items if item.id in journal]
        run.rows = [row(journal.rows[i]) for i in run.finished_ids]
        run.bad_lines = journal.bad_lines
    except BaseException:
        journal.close()
        remove_if_unused(out, created, JOURNAL_NAME)  # e.g. an unreachable scheduler: leave nothing behind
        raise
    journal.close()
    return run


@dataclasses.dataclass
class JournaledOutcome:
    """What a job produced; a job's outcome names its table (``table_name``) and its ``unit``.

    Attributes
    ----------
    spec
        The job's spec.
    out_dir : Path
    rows : list of dict
        One row per finished item, in the spec's order.
    summary : dict
        The ``summary.json`` mapping.
    failures : list of (str, str)
        ``(id, error)`` of the items whose task failed this run (not journaled; a rerun tries
        them again).
    new_ids : list of str
        Items flown by this run.
    """

    table_name: ClassVar[str] = ""
    unit: ClassVar[str] = "points"

    spec: Any
    out_dir: Path
    rows: list[dict[str, Any]]
    summary: dict[str, Any]
    failures: list[tuple[str, str]]
    new_ids: list[str]

    @property
    def table_path(self) -> Path:
        """``out_dir/<table_name>``."""
        return self.out_dir / self.table_name

    @property
    def complete(self) -> bool:
        """Every item of the spec is in the table."""
        return bool(self.summary[f"remaining_{self.unit}"] == 0)


def finish(out: Path, summary: dict[str, Any], t_start: float,
           figures: Callable[[], Mapping[str, Any]] | None = None) -> None:
    """Save ``figures()`` (``{stem: Figure}``, when given) as ``out/figures/<stem>.png``, then set
    the summary's ``wall_seconds`` (since ``t_start``, :func:`time.perf_counter`) and write it as
    ``out/summary.json``; all atomically."""
    if figures is not None:
        fig_dir = out / "figures"
        fig_dir.mkdir(exist_ok=True)
        for stem, fig in figures().items():
            save_figure(fig, fig_dir / f"{stem}.png")
    summary["wall_seconds"] = round(time.perf_counter() - t_start, 3)
    write_json(out / SUMMARY_NAME, summary)
