"""Files that users load elsewhere: ``timeseries.csv``, ``summary.json``, figures, ``sets.npz``.

Every file is written atomically: to a temporary file in the same folder, then renamed over the
target, so that an interrupted run never leaves a half-written file behind. The column and key
names are the command-line contract of docs/design.md section 9; extend them, never rename them.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

#: Columns of ``timeseries.csv``, one row per sample, SI units, angles in rad (docs/design.md section 9).
TIMESERIES_COLUMNS: tuple[str, ...] = (
    "t", "x", "y", "x_c", "y_c", "v_x", "v_y", "theta", "phi", "q", "p",
    "v_lon", "v_lat", "v_lon_nom", "v_lat_nom", "kappa", "T1", "T2", "T3", "T4", "w_x", "w_y",
)

#: Keys of ``summary.json`` that every run fills (docs/design.md section 9); later issues add keys.
SUMMARY_KEYS: tuple[str, ...] = (
    "scenario", "governor", "duration_s", "samples", "governor_active_fraction",
    "min_rotor_thrust_N", "max_rotor_thrust_N", "max_abs_pitch_deg", "max_abs_roll_deg",
    "violations", "max_violation", "rms_tracking_error_m", "final_mean_radius_m",
    "wall_seconds", "rg_step_us_median",
)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it over ``path`` only on success.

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
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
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


def write_csv(path: str | os.PathLike[str], columns: Sequence[str], data: np.ndarray) -> Path:
    """Write a 2-D array with a header row as CSV, atomically.

    Parameters
    ----------
    path
        Target file.
    columns
        Header names, one per column of ``data``.
    data
        Array of shape (rows, len(columns)).
    """
    data = np.asarray(data, dtype=float)
    if data.ndim != 2 or data.shape[1] != len(columns):
        raise ValueError(f"data has shape {data.shape}, expected (rows, {len(columns)})")
    buffer = io.StringIO()
    np.savetxt(buffer, data, delimiter=",", header=",".join(columns), comments="", fmt="%.10g")
    return write_text_atomic(path, buffer.getvalue())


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
