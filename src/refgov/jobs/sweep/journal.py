"""The durable record of finished points: an append-only file of JSON lines.

Each finished point is one line ``{"id": ..., "row": {...}}``, written, flushed and fsynced
before the sweep moves on, so a crash (or a killed run) loses at most the point being written.
On reading, a torn last line (the crash happened mid-write) is ignored, and repeated ids keep
their first record: the table rebuilt from the journal holds every finished point exactly once.
The file is locked (``flock``) while a sweep writes to it, so two sweeps cannot share one
output folder; the lock goes away with the process that held it.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
from collections.abc import Callable, Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any, TextIO

from refgov.base.errors import ConfigError
from refgov.io.inputs import read_text

try:  # POSIX; without it the journal is still correct for one writer at a time
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

__all__ = ["Journal", "journaled_points", "numbers_only", "read_journal"]

JOURNAL_NAME = "journal.jsonl"


def _plain(value: Any) -> Any:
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
    """Append-only journal of finished points in ``folder/journal.jsonl``; use as a context manager.

    Parameters
    ----------
    folder
        The sweep's output folder (created if missing).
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
        """Record a finished point durably (flush + fsync). Returns False if it was already there."""
        if self._file is None:
            raise RuntimeError("journal is not open")
        if point_id in self.rows:
            return False
        clean = {str(k): _plain(v) for k, v in row.items()}
        self._file.write(json.dumps({"id": point_id, "row": clean}, separators=(",", ":")) + "\n")
        self._sync()
        self.rows[point_id] = clean
        return True

    def close(self) -> None:
        """Release the lock and close the file."""
        if self._file is not None:
            with contextlib.suppress(OSError):
                self._sync()
            self._file.close()  # closing drops the flock
            self._file = None

    def records(self) -> Iterator[tuple[str, dict[str, Any]]]:
        """(id, row) of every recorded point, in the order first recorded."""
        return iter(self.rows.items())
