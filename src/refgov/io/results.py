"""Files that users load elsewhere: ``timeseries.csv``, ``summary.json``, figures, ``sets.npz``.

Every file is written atomically: to a temporary file in the same folder, then renamed over the
target, so that an interrupted run never leaves a half-written file behind. Inside
:func:`staged_outputs` the renames wait for the end of the block and happen together (or, if the
block fails or is interrupted, not at all), so a job leaves all of its files or none. The column
and key names are the command-line contract of docs/design.md section 9; extend them, never
rename them.
"""

from __future__ import annotations

import contextlib
import contextvars
import errno
import json
import math
import os
import tempfile
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from refgov.base.errors import OutputError
from refgov.base.interrupts import deferred, note_published

#: Columns of ``timeseries.csv``, one row per sample, SI units, angles in rad (docs/design.md section 9).
TIMESERIES_COLUMNS: tuple[str, ...] = (
    "t", "x", "y", "x_c", "y_c", "v_x", "v_y", "theta", "phi", "q", "p",
    "v_lon", "v_lat", "v_lon_nom", "v_lat_nom", "kappa", "T1", "T2", "T3", "T4", "w_x", "w_y",
)

#: Columns appended to ``timeseries.csv`` after :data:`TIMESERIES_COLUMNS` when the flight had a
#: vertical reference (a 3-D trajectory; absent on planar flights): the altitude flown and its
#: reference, the vertical speed and its reference, m and m/s (up).
VERTICAL_COLUMNS: tuple[str, ...] = ("z", "z_c", "v_z", "v_z_c")
#: Appended after :data:`VERTICAL_COLUMNS` when the altitude was governed (the 3-D design plant):
#: the vertical velocity reference applied and its nominal value, m/s. There ``theta`` and ``phi``
#: are the 3-D design's chain coordinates ``mu_x / g`` and ``-mu_y / g`` (docs/design-3d.md).
GOVERNED_VERTICAL_COLUMNS: tuple[str, ...] = ("v_zr", "v_zr_nom")

#: Keys of ``summary.json`` that every run fills (docs/design.md section 9); later issues add keys.
SUMMARY_KEYS: tuple[str, ...] = (
    "scenario", "governor", "duration_s", "samples", "governor_active_fraction",
    "min_rotor_thrust_N", "max_rotor_thrust_N", "max_abs_pitch_deg", "max_abs_roll_deg",
    "violations", "max_thrust_violation_N", "max_angle_violation_deg", "rms_tracking_error_m",
    "rms_tracking_error_last_5s_m", "final_mean_radius_m", "wall_seconds", "rg_step_us_median",
)


class _Stage:
    """The files written under some folders during a :func:`staged_outputs` block."""

    def __init__(self, folders: Sequence[Path]) -> None:
        self.roots = [Path(os.path.abspath(f)) for f in folders]
        self.pending: dict[Path, Path] = {}  # target -> its complete temporary file
        # Folders that existed at the start (the rest are removed again if the block fails):
        # each root's nearest existing ancestor, and everything below the roots that exist.
        self.existing: set[Path] = set()
        for root in self.roots:
            for ancestor in (root, *root.parents):
                if ancestor.is_dir():
                    self.existing.add(ancestor)
                    break
            if root.is_dir():
                for dirpath, _, _ in os.walk(root):
                    self.existing.add(Path(dirpath))

    def covers(self, target: Path) -> bool:
        target = Path(os.path.abspath(target))
        return any(target == r or r in target.parents for r in self.roots)

    def add(self, target: Path, tmp: Path) -> None:
        key = Path(os.path.abspath(target))
        old = self.pending.pop(key, None)
        if old is not None:  # the same file written twice: the last version wins
            with contextlib.suppress(FileNotFoundError):
                old.unlink()
        self.pending[key] = tmp

    def commit(self) -> None:
        with deferred():  # every rename happens, or the signal waits for them
            for target, tmp in self.pending.items():
                os.replace(tmp, target)
            self.pending.clear()

    def discard(self) -> None:
        for tmp in self.pending.values():
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
        self.pending.clear()
        created: set[Path] = set()
        for root in self.roots:
            if root.is_dir():
                created.update(Path(d) for d, _, _ in os.walk(root) if Path(d) not in self.existing)
            for ancestor in (root, *root.parents):
                if ancestor in self.existing:
                    break
                created.add(ancestor)
        for folder in sorted(created, key=lambda p: len(p.parts), reverse=True):
            with contextlib.suppress(OSError):  # not empty: something else wrote there; keep it
                folder.rmdir()


#: The process's umask, read once at import (reading it means setting it, so not per file).
_UMASK = os.umask(0o022)
os.umask(_UMASK)

_STAGE: contextvars.ContextVar[_Stage | None] = contextvars.ContextVar("refgov_stage", default=None)

#: ``errno`` values that mean "this output cannot be written here" (full disk, file too large for
#: the process's limit, read-only file system, no permission, a file where a folder must be, a
#: name too long, quota).
_WRITE_ERRNOS: frozenset[int] = frozenset(
    e for e in (errno.ENOSPC, errno.EFBIG, errno.EROFS, errno.EACCES, errno.EPERM, errno.ENOTDIR,
                errno.EEXIST, errno.EISDIR, errno.ENAMETOOLONG, getattr(errno, "EDQUOT", None))
    if e is not None
)


@contextlib.contextmanager
def staged_outputs(*folders: str | os.PathLike[str]) -> Iterator[None]:
    """All or nothing: the files written atomically under ``folders`` during the block appear
    together at its end; if the block raises (an error, a full disk, an interruption) none does,
    and the folders the block created are removed again (when nothing else was put in them).

    Files written elsewhere (the set cache) are published as usual, at once. A block may be
    nested in another; the inner one publishes into the outer one's stage, which publishes.

    Raises
    ------
    refgov.base.errors.OutputError
        When a file cannot be written (no space, over the file-size limit, a read-only folder, no
        permission): one sentence naming the folder; nothing was written.
    """
    outer = _STAGE.get()
    stage = _Stage([Path(f) for f in folders])
    token = _STAGE.set(stage)
    try:
        yield
    except BaseException as exc:
        _STAGE.reset(token)
        stage.discard()
        if isinstance(exc, OSError) and exc.errno in _WRITE_ERRNOS:
            where = ", ".join(str(f) for f in folders) or "the output folder"
            raise OutputError(f"Cannot write the outputs to {where}: {exc.strerror}"
                              f"{f' ({exc.filename})' if exc.filename else ''}; nothing was "
                              "written.") from None
        raise
    _STAGE.reset(token)
    if outer is not None:  # published by the enclosing stage, with its own files
        for target, tmp in stage.pending.items():
            outer.add(target, tmp)
        stage.pending.clear()
        return
    try:
        stage.commit()
    except BaseException:
        stage.discard()
        raise
    note_published(folders)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it over ``path`` only on success.

    Inside :func:`staged_outputs` (for a ``path`` under its folders) the rename waits for the
    end of that block.

    Parameters
    ----------
    path
        The final file. Its folder must exist.

    Yields
    ------
    pathlib.Path
        Where to write. Removed if the block raises.
    """
    target = Path(path)
    with deferred():  # a signal between creating the file and knowing its name would leak it
        fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
        try:  # mkstemp makes it private (0600); an output gets the mode open() would give it
            os.fchmod(fd, 0o666 & ~_UMASK)
        finally:
            os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        stage = _STAGE.get()
        if stage is not None and stage.covers(target):
            stage.add(target, tmp)
        else:
            os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def write_text_atomic(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` to ``path`` atomically and return the path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def _json_ready(value: Any) -> Any:
    """Turn numpy scalars/arrays and non-finite floats into plain JSON values."""
    if isinstance(value, Mapping):
        return {str(k): _json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_ready(v) for v in value]
    if isinstance(value, np.ndarray):
        return _json_ready(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def to_json(obj: Mapping[str, Any]) -> str:
    """Serialise a summary to JSON text (numpy values converted, NaN/inf as null)."""
    return json.dumps(_json_ready(obj), indent=2, sort_keys=False) + "\n"


def write_json(path: str | os.PathLike[str], obj: Mapping[str, Any]) -> Path:
    """Write a mapping as JSON, atomically."""
    return write_text_atomic(path, to_json(obj))


#: Rows formatted at a time when a CSV is written (:func:`write_csv`): a long timeseries is never
#: held whole as text.
CSV_CHUNK_ROWS: int = 10_000


def write_csv(
    path: str | os.PathLike[str], columns: Sequence[str], data: np.ndarray | Iterator[np.ndarray]
) -> Path:
    """Write a 2-D array with a header row as CSV, atomically, :data:`CSV_CHUNK_ROWS` rows at a time.

    Parameters
    ----------
    path
        Target file.
    columns
        Header names, one per column of ``data``.
    data
        Array of shape (rows, len(columns)), or an iterator of such blocks (written in order,
        so that the whole table need never exist at once).
    """
    blocks: Iterable[Any] = data if isinstance(data, Iterator) else [data]
    with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8", newline="\n") as f:
        f.write(",".join(columns) + "\n")
        for block in blocks:
            block = np.asarray(block, dtype=float)
            if block.ndim != 2 or block.shape[1] != len(columns):
                raise ValueError(f"data has shape {block.shape}, expected (rows, {len(columns)})")
            for start in range(0, block.shape[0], CSV_CHUNK_ROWS):
                np.savetxt(f, block[start:start + CSV_CHUNK_ROWS], delimiter=",", fmt="%.10g")
    return Path(path)


def read_csv(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """Read a CSV written by :func:`write_csv` into a dict of columns."""
    with open(path, encoding="utf-8") as f:
        header = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {name: data[:, i] for i, name in enumerate(header)}


def save_figure(fig: Any, path: str | os.PathLike[str], dpi: int = 120) -> Path:
    """Save a matplotlib figure as PNG, atomically."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    return Path(path)


def save_npz(path: str | os.PathLike[str], arrays: Mapping[str, np.ndarray]) -> Path:
    """Save arrays to an ``.npz`` file, atomically (never pickled objects)."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            np.savez(f, **{k: np.asarray(v) for k, v in arrays.items()})
    return Path(path)
