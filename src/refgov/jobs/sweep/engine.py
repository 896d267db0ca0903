"""Running a sweep on ``dask.distributed``: designs per vehicle, flights in batches, a journal.

:func:`run_sweep` expands the spec, skips the points its journal already holds, and, for the
rest:

1. connects to a Dask cluster: an embedded :class:`distributed.LocalCluster` (``workers``
   processes, one thread each) by default, or the scheduler at ``scheduler`` (nothing else
   changes; the workers there need refgov installed);
2. submits one design task per distinct vehicle (grouped by ``params.fingerprint()``, through
   the disk cache of :func:`refgov.quadrotor.design.design_envelope`); the designs stay on the
   cluster as futures and the flight tasks depend on them, so each worker receives a design once
   and no flight recomputes it;
3. submits the flights in chunks of ``chunk_size`` points, at most ``max_in_flight`` tasks at a
   time (``retries`` each, so a lost worker's tasks run again elsewhere), and collects them with
   ``as_completed``; every finished point is appended to the journal (flushed and fsynced) as it
   arrives;
4. rebuilds ``sweep.csv`` from the journal (each point once, in the spec's order), writes
   ``summary.json`` and the figures, all atomically.

Steps 1, 3 and the journal are :func:`refgov.jobs.journaled.run_journaled`, shared with the
campaigns; what is the sweep's own is here: its batches and designs (:func:`_plan`), its table
and its summary.

An interrupted sweep (Ctrl-C, a crash, a killed process) is resumed by running it again with
the same output folder: only the missing points are flown.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import logging
import math
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from refgov.base.formatting import format_cell
from refgov.jobs import batches
from refgov.jobs.batches import Batch
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.base.resources import DEFAULT_MAX_SAMPLES, check_samples, flight_samples
from refgov.io.results import write_text_atomic
from refgov.jobs.sweep.flight import TABLE_COLUMNS, design_task, fly_points
from refgov.jobs.journaled import (
    JournaledOutcome, JournaledRun, check_run_options, finish, run_journaled,
)
from refgov.jobs.sweep.physics import feasible_rate
from refgov.jobs.sweep.spec import SWEEP_VERSION, SweepPoint, SweepSpec

__all__ = [
    "SweepOutcome", "run_sweep", "read_table", "write_table", "envelope_summary", "print_summary",
    "TABLE_NAME",
]

TABLE_NAME = "sweep.csv"

log = logging.getLogger(__name__)


@dataclasses.dataclass
class SweepOutcome(JournaledOutcome):
    """What a sweep produced (:class:`refgov.jobs.journaled.JournaledOutcome`): its ``rows`` have
    the keys :data:`refgov.jobs.sweep.TABLE_COLUMNS`, ``table_path`` is ``out_dir/sweep.csv``,
    ``complete`` when every point of the spec is in the table."""

    table_name: ClassVar[str] = TABLE_NAME
    unit: ClassVar[str] = "points"

    spec: SweepSpec


# ---------------------------------------------------------------------------- table files
def _format(value: Any) -> str:
    if value is None:
        return "nan"
    if isinstance(value, str):
        return value
    v = float(value)
    if math.isnan(v):
        return "nan"
    return f"{v:.10g}"


def write_table(path: str | os.PathLike[str], rows: Sequence[dict[str, Any]]) -> Path:
    """Write rows as CSV with the :data:`TABLE_COLUMNS` header, atomically (NaN as ``nan``)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(TABLE_COLUMNS)
    for row in rows:
        writer.writerow([_format(row.get(c)) for c in TABLE_COLUMNS])
    return write_text_atomic(path, buffer.getvalue())


def read_table(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """Read ``sweep.csv`` back: ``id`` as text, every other column as float."""
    with open(path, encoding="utf-8", newline="") as f:
        return [
            {k: (v if k == "id" else float(v)) for k, v in row.items()}
            for row in csv.DictReader(f)
        ]


def _row_from_journal(row: dict[str, Any]) -> dict[str, Any]:
    return {k: (row.get(k) if k == "id" else (np.nan if row.get(k) is None else float(row[k])))
            for k in TABLE_COLUMNS}


# ---------------------------------------------------------------------------- cluster
#: How long to wait for an existing scheduler (``--scheduler``) before giving up, s.
SCHEDULER_TIMEOUT_S: float = batches.SCHEDULER_TIMEOUT_S


def _connect(scheduler: str | None, workers: int, client: Any) -> Any:
    """A Dask client (:func:`refgov.jobs.batches.connect`, with this module's scheduler timeout)."""
    return batches.connect(scheduler, workers, client, timeout=SCHEDULER_TIMEOUT_S, what="A sweep")


def _chunks(points: Sequence[SweepPoint], size: int) -> list[list[SweepPoint]]:
    groups: dict[str, list[SweepPoint]] = {}
    for p in points:
        groups.setdefault(p.vehicle_key, []).append(p)
    out = []
    for pts in groups.values():
        out.extend(pts[i:i + size] for i in range(0, len(pts), size))
    return out


# ---------------------------------------------------------------------------- the sweep
def run_sweep(
    spec: SweepSpec | None = None,
    params: QuadrotorParameters | None = None,
    out_dir: str | os.PathLike[str] = "results/sweep",
    *,
    scheduler: str | None = None,
    workers: int = 2,
    client: Any = None,
    progress: bool = True,
    chunk_size: int = 1,
    max_in_flight: int | None = None,
    retries: int = 2,
    stop_after: int | None = None,
    governed: bool = True,
    cache_dir: str | os.PathLike[str] | None = None,
    figures: bool = True,
    max_samples: int | None = DEFAULT_MAX_SAMPLES,
) -> SweepOutcome:
    """Fly every point of ``spec`` (governed and ungoverned) on a Dask cluster; resumable.

    Parameters
    ----------
    spec
        The sweep (default: :class:`SweepSpec()`, the built-in grid).
    params
        The base vehicle that the spec's axes modify (default :class:`QuadrotorParameters()`).
    out_dir
        Output folder: ``journal.jsonl``, ``sweep.csv``, ``summary.json``, ``figures/*.png``.
        Running again with the same folder resumes: finished points are not flown again.
    scheduler
        Address of an existing Dask scheduler (``tcp://host:port``); default: a new
        LocalCluster of ``workers`` processes with one thread each, closed at the end.
    workers
        Worker processes of the LocalCluster (ignored with ``scheduler`` or ``client``).
    client
        An existing :class:`distributed.Client` to use (left open).
    progress
        Show a rich progress bar on stderr.
    chunk_size
        Points per task.
    max_in_flight
        Tasks submitted at a time (default 4 per worker, at least 8).
    retries
        Dask retries of each task (a task whose worker died is run again).
    stop_after
        Stop after this many new points (the rest are cancelled): an interrupted run, on purpose.
    governed
        Fly the governed flight too (False: ungoverned only, no set design).
    cache_dir
        Cache folder of the set designs (default :func:`refgov.quadrotor.design.default_cache_dir`;
        with a remote cluster the workers' own default).
    figures
        Draw the figures.
    max_samples
        Refuse a sweep whose flights have more samples (:func:`refgov.base.resources.check_samples`);
        None for no cap.

    Returns
    -------
    SweepOutcome

    Raises
    ------
    ConfigError
        On bad options, a folder another sweep is writing to, or an unreachable scheduler.
    refgov.base.errors.ResourceLimitError
        When a flight of the spec has more than ``max_samples`` samples.
    """
    t_start = time.perf_counter()
    spec = SweepSpec() if spec is None else spec
    params = QuadrotorParameters() if params is None else params
    workers, chunk_size, retries, stop_after = check_run_options(
        "Sweep", workers, chunk_size, retries, stop_after)
    points = spec.points(params)  # validates the vehicles before anything is written
    check_samples(flight_samples(spec.duration_s, params.Ts), max_samples=max_samples,
                  plant="design", governed=governed, what="Each sweep flight")
    out = Path(out_dir)
    cache = None if cache_dir is None else str(cache_dir)
    run = run_journaled(
        points, out, connect=lambda: _connect(scheduler, workers, client),
        plan=lambda todo: _plan(spec, todo, chunk_size, governed, cache), row=_row_from_journal,
        task=fly_points, task_args=(spec.tracked_tolerance,), job="sweep", workers=workers,
        progress=progress, unit="points", max_in_flight=max_in_flight, retries=retries,
        stop_after=stop_after, logger=log,
    )
    write_table(out / TABLE_NAME, run.rows)
    summary = _summary(spec, params, run, chunk_size=chunk_size,
                       flights_per_point=2 if governed else 1, wall=time.perf_counter() - t_start)
    finish(out, summary, t_start,
           (lambda: _figures(run.rows, params, spec)) if figures and run.rows else None)
    return SweepOutcome(spec, out, run.rows, summary, run.failures, run.new_ids)


def _plan(spec: SweepSpec, todo: list[SweepPoint], chunk_size: int, governed: bool,
          cache_dir: str | None) -> tuple[list[Batch], dict[str, tuple[Any, tuple[Any, ...]]]]:
    """The flight batches (chunks of one vehicle) and, when governed, one design task per vehicle."""
    chunks = _chunks(todo, chunk_size)
    designs: dict[str, tuple[Any, tuple[Any, ...]]] = {}
    if governed:
        for chunk in chunks:
            designs.setdefault(chunk[0].vehicle_key,
                               (design_task, (chunk[0].params, spec.lifting, cache_dir)))
    return [Batch([p.id for p in c], c, c[0].vehicle_key if governed else None) for c in chunks], designs


def _figures(rows: Sequence[dict[str, Any]], params: QuadrotorParameters,
             spec: SweepSpec) -> dict[str, Any]:
    from refgov.jobs.sweep.figures import sweep_figures

    return sweep_figures(rows, params, spec)


def _design_info(dependencies: dict[str, tuple[str, Any]]) -> list[dict[str, Any]]:
    info = []
    for key, (status, value) in dependencies.items():
        entry: dict[str, Any] = {"vehicle": key[:16]}
        if status == "finished":
            d = value
            entry.update(
                mass_kg=d.params.m, d_x_per_s=d.params.d_x, d_y_per_s=d.params.d_y,
                lifting=d.lifting, from_cache=d.from_cache, Z1=d.Z1.summary(), Z=d.Z.summary(),
            )
        elif status == "error":
            entry["error"] = value
        else:
            entry["status"] = status
        info.append(entry)
    return info


# ---------------------------------------------------------------------------- summary
def envelope_summary(rows: Sequence[dict[str, Any]], params: QuadrotorParameters,
                     spec: SweepSpec) -> list[dict[str, Any]]:
    """Per vehicle, start offset and radius: the largest rate the governed drone tracks, and physics.

    ``largest_tracked_rate_rad_s`` is the largest commanded rate whose governed flight tracked
    (rate and speed within ``tracked_tolerance``); ``largest_achieved_rate_rad_s`` the largest
    final angular rate among the governed flights that also kept their speed. Both are set
    against ``physical_max_rate_rad_s`` (:func:`refgov.jobs.sweep.physics.feasible_rate`). Grid sweeps
    only (a random sample has no common radii): empty otherwise.
    """
    if spec.random is not None:
        return []
    groups: dict[tuple[float, ...], list[dict[str, Any]]] = {}
    for r in rows:
        key = (r["mass_kg"], r["d_x_per_s"], r["d_y_per_s"], r["offset_x_m"], r["offset_y_m"],
               r["radius_m"])
        groups.setdefault(key, []).append(r)
    out = []
    for (m, dx, dy, ox, oy, R), rs in groups.items():
        vehicle = params.replace(m=m, d_x=dx, d_y=dy)
        w_max = feasible_rate(R, vehicle)
        rs = sorted(rs, key=lambda r: r["rate_rad_s"])
        tracked = [r["rate_rad_s"] for r in rs if r["gov_tracked"] == 1.0]
        breaks = [r["rate_rad_s"] for r in rs if r["ungov_violations"] > 0]
        # Contiguous from the slowest rate: every rate up to this one was tracked.
        upto = None
        for r in rs:
            if r["gov_tracked"] != 1.0:
                break
            upto = r["rate_rad_s"]
        kept_speed = [r["gov_achieved_rate_rad_s"] for r in rs
                      if abs(r["gov_speed_ratio"] / r["gov_rate_ratio"] - 1.0) <= spec.tracked_tolerance
                      and np.isfinite(r["gov_achieved_rate_rad_s"])] if rs else []
        largest = max(tracked) if tracked else None
        achieved = max(kept_speed) if kept_speed else None
        out.append({
            "radius_m": R, "mass_kg": m, "d_x_per_s": dx, "d_y_per_s": dy, "offset_m": [ox, oy],
            "rates_flown": len(rs),
            "physical_max_rate_rad_s": w_max,
            "largest_tracked_rate_rad_s": largest,
            "tracked_over_physical": None if largest is None else largest / w_max,
            "tracked_up_to_rate_rad_s": upto,
            "largest_achieved_rate_rad_s": achieved,
            "achieved_over_physical": None if achieved is None else achieved / w_max,
            "slowest_rate_breaking_ungoverned_rad_s": min(breaks) if breaks else None,
        })
    return out


def _summary(spec: SweepSpec, params: QuadrotorParameters, run: JournaledRun, *,
             chunk_size: int, flights_per_point: int, wall: float) -> dict[str, Any]:
    rows = run.rows

    def col(name: str) -> np.ndarray:
        return np.array([r[name] for r in rows], dtype=float)

    governed: dict[str, Any] = {}
    ungoverned: dict[str, Any] = {}
    if rows:
        gv = col("gov_violations")
        if np.all(np.isnan(gv)):
            governed = {"flown": False}
        else:
            governed = {
                "violations_max": int(np.nanmax(gv)),
                "violations_total": int(np.nansum(gv)),
                "points_with_violations": int(np.count_nonzero(gv > 0)),
                "max_thrust_violation_N": float(np.nanmax(col("gov_max_thrust_violation_N"))),
                "max_angle_violation_deg": float(np.degrees(np.nanmax(col("gov_max_angle_violation_rad")))),
                "max_excess": float(np.nanmax(col("gov_max_excess"))),
                "max_intersample_violation": float(np.nanmax(col("gov_max_intersample_violation"))),
                "inadmissible_steps_total": int(np.nansum(col("gov_inadmissible_steps"))),
                "points_tracked": int(np.nansum(col("gov_tracked"))),
                "min_rotor_thrust_N": float(np.nanmin(col("gov_min_rotor_thrust_N"))),
                "max_rotor_thrust_N": float(np.nanmax(col("gov_max_rotor_thrust_N"))),
                "max_angle_deg": float(np.degrees(np.nanmax(col("gov_max_angle_rad")))),
                "max_tilt_deg": float(np.degrees(np.nanmax(col("gov_max_tilt_rad")))),
            }
        uv = col("ungov_violations")
        ungoverned = {
            "points_breaking_limits": int(np.count_nonzero(uv > 0)),
            "violations_max": int(np.max(uv)),
            "max_thrust_violation_N": float(np.max(col("ungov_max_thrust_violation_N"))),
            "max_angle_violation_deg": float(np.degrees(np.max(col("ungov_max_angle_violation_rad")))),
            "max_excess": float(np.max(col("ungov_max_excess"))),
            "points_tracked": int(np.sum(col("ungov_tracked"))),
        }
    return {
        "sweep_version": SWEEP_VERSION,
        **run.counts("points"),
        "flights": flights_per_point * len(rows),
        "flights_this_run": flights_per_point * len(run.new_ids),
        **run.timing(flights_per_point),
        "wall_seconds": round(wall, 3),
        **run.cluster(),
        "chunk_size": chunk_size,
        **run.journal_health(),
        "governed": governed,
        "ungoverned": ungoverned,
        "envelope": envelope_summary(rows, params, spec),
        "designs": _design_info(run.dependencies),
        "spec": spec.to_dict(),
        "vehicle_fingerprint": params.fingerprint(),
        "columns": list(TABLE_COLUMNS),
    }


def print_summary(outcome: SweepOutcome, console: Any | None = None) -> None:
    """A short table of the sweep and its envelope, and where the files went (rich)."""
    from rich.console import Console
    from rich.table import Table

    console = console or Console()
    s = outcome.summary
    fps = s["flights_per_second"]
    console.print(
        f"sweep: {s['completed_points']}/{s['points']} points ({s['new_points']} new, "
        f"{s['resumed_points']} resumed, {s['failed_points']} failed), {s['flights_this_run']} "
        f"flights in {s['flight_seconds']:.1f} s"
        + (f" ({fps:.2f} flights/s on {s['workers']} workers)" if fps else "")
    )
    if s["governed"].get("violations_max") is not None:
        console.print(f"governed: worst violation count {s['governed']['violations_max']}, "
                      f"{s['governed']['points_tracked']} points tracked; ungoverned breaks the "
                      f"limits at {s['ungoverned']['points_breaking_limits']} points")
    if s["envelope"]:
        table = Table(title="largest rate tracked by the governed drone vs physics")
        for col in ("R (m)", "mass (kg)", "offset (m)", "tracked w (rad/s)",
                    "physical w_max (rad/s)", "ratio", "ungoverned breaks from"):
            table.add_column(col, justify="right")
        fmt = format_cell
        for e in s["envelope"]:
            table.add_row(f"{e['radius_m']:g}", f"{e['mass_kg']:g}",
                          f"({e['offset_m'][0]:g}, {e['offset_m'][1]:g})",
                          fmt(e["largest_tracked_rate_rad_s"]), fmt(e["physical_max_rate_rad_s"]),
                          fmt(e["tracked_over_physical"]),
                          fmt(e["slowest_rate_breaking_ungoverned_rad_s"]))
        console.print(table)
    console.print(f"written to {outcome.out_dir}/")
