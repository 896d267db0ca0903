"""Running a campaign on ``dask.distributed``: designs as tasks, flights in chunks, a journal.

:func:`run_campaign` expands the spec into its flights, skips those its journal already holds,
and, for the rest, uses the sweep's machinery (:func:`refgov.jobs.journaled.run_journaled` on
:mod:`refgov.jobs.batches`): an embedded LocalCluster by default or the scheduler at
``scheduler``; one design task per distinct design (vehicle, lifting, disturbance) that the
flight tasks depend on; chunks of flights of one plant and one design (:func:`_plan`), the
workers having loaded the compiled loops first (:func:`_warmed`); every chunk's flights appended
to ``journal.jsonl`` as it arrives (one fsync a chunk); a progress bar. Then
it rebuilds ``flights.csv`` from the journal (each flight once, in the spec's order), writes
``summary.json`` and the figures, all atomically. ``campaign.json`` records the spec, so that
``refgov simulate --campaign DIR --flight ID`` can fly any flight again.

An interrupted campaign (Ctrl-C, a crash, a killed process) resumes when run again with the same
folder: only the flights missing from the journal are flown.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import math
import os
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any, ClassVar

from refgov.quadrotor.wind_spec import short_wind
from refgov.base.constants import VIOLATION_TOL
from refgov.base.formatting import format_cell
from refgov.flight.compiled import loops_are_cold
from refgov.jobs import batches
from refgov.jobs.batches import Batch
from refgov.jobs.campaign.designs import build_design
from refgov.jobs.campaign.flight import TABLE_COLUMNS, fly_flights, warm_worker
from refgov.jobs.campaign.outputs import is_campaign_row, row_from_journal, summarise, write_flights
from refgov.jobs.campaign.cases import CAMPAIGN_VERSION, Flight
from refgov.jobs.campaign.spec import CampaignSpec
from refgov.base.errors import ConfigError
from refgov.io.inputs import read_text
from refgov.base.resources import DEFAULT_MAX_SAMPLES, check_samples, flight_samples
from refgov.io.results import write_json
from refgov.jobs.journaled import (
    SUMMARY_NAME, JournaledOutcome, check_run_options, finish, run_journaled,
)

__all__ = [
    "CHUNK_SIZES", "FLIGHTS_NAME", "SPEC_NAME", "SUMMARY_NAME", "CampaignOutcome",
    "read_recorded_spec", "run_campaign",
]

FLIGHTS_NAME = "flights.csv"
SPEC_NAME = "campaign.json"

#: Flights per task by plant (a task should take a few hundred ms: per-task overhead is ~ms).
CHUNK_SIZES: dict[str, int] = {"design": 16, "nonlinear": 8, "rotorpy": 1, "crazyflow": 1}

log = logging.getLogger(__name__)


@dataclasses.dataclass
class CampaignOutcome(JournaledOutcome):
    """What a campaign produced (:class:`refgov.jobs.journaled.JournaledOutcome`): its ``rows``
    have the keys :data:`refgov.jobs.campaign.flight.TABLE_COLUMNS`, ``table_path`` is
    ``out_dir/flights.csv``, ``complete`` when every flight of the spec is in the table. A flight
    that fails on its own (e.g. tips over) is a row with ``error``, not a failure."""

    table_name: ClassVar[str] = FLIGHTS_NAME
    unit: ClassVar[str] = "flights"

    spec: CampaignSpec


def _chunks(flights: list[Flight], chunk_size: int | None, workers: int | None = None) -> list[list[Flight]]:
    """Chunks of one plant and one design, interleaved so that every group makes progress.

    With the default sizes (``chunk_size`` None) and ``workers`` given, a group's last chunks
    shrink: each holds at most ``ceil(remaining / (2 workers))`` of its flights still to plan, so
    the tasks at the end are short and the workers finish together (one worker is not left
    flying a whole chunk while the other waits). A given ``chunk_size`` is kept exactly.
    """
    groups: dict[tuple[str | None, str], list[Flight]] = {}
    for f in flights:
        groups.setdefault((f.design_key, f.plant), []).append(f)
    per_group = []
    for (_, plant), fs in groups.items():
        size = chunk_size or CHUNK_SIZES.get(plant, 1)
        if chunk_size is not None or workers is None:
            per_group.append([fs[i:i + size] for i in range(0, len(fs), size)])
            continue
        chunks, i = [], 0
        while i < len(fs):
            n = min(size, max(1, math.ceil((len(fs) - i) / (2 * workers))))
            chunks.append(fs[i:i + n])
            i += n
        per_group.append(chunks)
    out = []
    for i in range(max((len(g) for g in per_group), default=0)):
        out.extend(g[i] for g in per_group if i < len(g))
    return out


def read_recorded_spec(out_dir: str | os.PathLike[str]) -> CampaignSpec:
    """The spec a campaign folder recorded (``campaign.json``).

    Raises
    ------
    ConfigError
        If the folder has no readable ``campaign.json`` or it does not hold a valid spec.
    """
    path = Path(out_dir) / SPEC_NAME
    text = read_text(path, "campaign record")  # one ConfigError for a missing or binary file
    try:
        data = json.loads(text)
    except ValueError as exc:
        raise ConfigError(f"Cannot read the campaign record {path}: {exc}.") from None
    if not isinstance(data, dict) or data.get("campaign_version") != CAMPAIGN_VERSION or "spec" not in data:
        raise ConfigError(f"{path} is not a campaign record of this refgov (campaign version {CAMPAIGN_VERSION}).")
    return CampaignSpec.from_mapping(data["spec"])


def run_campaign(
    spec: CampaignSpec,
    out_dir: str | os.PathLike[str] = "results/campaign",
    *,
    scheduler: str | None = None,
    workers: int = 2,
    client: Any = None,
    progress: bool = True,
    chunk_size: int | None = None,
    max_in_flight: int | None = None,
    retries: int = 2,
    stop_after: int | None = None,
    cache_dir: str | os.PathLike[str] | None = None,
    figures: bool = True,
    max_samples: int | None = DEFAULT_MAX_SAMPLES,
) -> CampaignOutcome:
    """Fly every flight of ``spec`` on a Dask cluster; resumable.

    Parameters
    ----------
    spec
        The campaign.
    out_dir
        Output folder: ``campaign.json``, ``journal.jsonl``, ``flights.csv``, ``summary.json``,
        ``figures/*.png``. Running again with the same folder resumes.
    scheduler
        Address of an existing Dask scheduler (``tcp://host:port``; its workers need refgov);
        default: a new LocalCluster of ``workers`` processes with one thread each.
    workers
        Worker processes of the LocalCluster (ignored with ``scheduler`` or ``client``).
    client
        An existing :class:`distributed.Client` (left open).
    progress
        Show a rich progress bar on stderr.
    chunk_size
        Flights per task (default :data:`CHUNK_SIZES` by plant, the last tasks of each plant
        and design smaller, so that the ``workers`` finish together).
    max_in_flight
        Tasks submitted at a time (default 4 per worker, at least 8).
    retries
        Dask retries of each task (a task whose worker died is run again).
    stop_after
        Stop after this many new flights (the rest are cancelled): an interrupted run, on purpose.
    cache_dir
        Cache folder of the set designs (default: the per-user cache; a remote cluster's workers
        use their own default).
    figures
        Draw the figures.
    max_samples
        Refuse a campaign whose flights have more samples than this
        (:func:`refgov.base.resources.check_samples`, costed on its slowest plant); None: no cap.

    Returns
    -------
    CampaignOutcome

    Raises
    ------
    ConfigError
        On bad options, a folder another campaign is writing to, or an unreachable scheduler.
    refgov.base.errors.ResourceLimitError
        When each flight would have more than ``max_samples`` samples.
    """
    t_start = time.perf_counter()
    if not isinstance(spec, CampaignSpec):
        raise ConfigError(f"run_campaign needs a CampaignSpec, got {type(spec).__name__}.")
    workers, chunk_size, retries, stop_after = check_run_options(
        "Campaign", workers, chunk_size, retries, stop_after, chunk_size_optional=True)
    slowest = max(spec.plants, key=("design", "nonlinear", "crazyflow", "rotorpy").index)
    check_samples(flight_samples(spec.duration_s, spec.parameters.Ts), max_samples=max_samples,
                  plant=slowest, what="Each campaign flight")
    flights = spec.flights()
    out = Path(out_dir)
    cache: Any = True if cache_dir is None else str(cache_dir)
    compiled = sorted({f.plant for f in flights if f.implementation in ("compiled", "compiled-c")}
                      & {"design", "nonlinear"})
    run = run_journaled(
        flights, out,
        connect=lambda: _warmed(batches.connect(scheduler, workers, client, what="A campaign"),
                                compiled),
        plan=lambda todo: _plan(todo, chunk_size, cache, workers), row=row_from_journal, task=fly_flights,
        job="campaign", check=is_campaign_row, workers=workers, progress=progress,
        unit="flights", max_in_flight=max_in_flight, retries=retries, stop_after=stop_after,
        logger=log,
    )

    # The record, table, summary and figures come together at the end (all of them, or none when
    # the run is interrupted: only the journal keeps what was flown).
    _record_spec(out, spec)
    write_flights(out / FLIGHTS_NAME, run.rows)
    counts = run.counts("flights")
    summary: dict[str, Any] = {
        "campaign_version": CAMPAIGN_VERSION,
        "flights": counts.pop("flights"),
        "cases": spec.count,
        **counts,
        **run.timing(),
        **run.cluster(),
        **run.journal_health(),
    }
    summary.update(summarise(run.rows))
    summary["designs"] = _design_info(run.dependencies)
    summary["spec"] = spec.to_dict()
    summary["columns"] = list(TABLE_COLUMNS)
    finish(out, summary, t_start,
           (lambda: _figures(run.rows)) if figures and run.rows else None)
    return CampaignOutcome(spec, out, run.rows, summary, run.failures, run.new_ids)


@contextlib.contextmanager
def _warmed(connection: Any, plants: list[str]) -> Iterator[tuple[Any, str]]:
    """``connection`` (:func:`refgov.jobs.batches.connect`), its workers having loaded the
    compiled loops of ``plants`` (:func:`refgov.jobs.campaign.flight.warm_worker`) before the
    first flight is submitted: a worker's imports and cache loads are not in its first task.

    On a fresh numba cache (as the first worker finds it) that worker compiles the loops into the
    cache first, saying so in one line, and the others then load them, instead of every worker
    compiling the same code at once (the same CPU time again on each) and each saying so."""
    with connection as (client, address):
        if plants:
            workers = sorted(client.scheduler_info().get("workers", {}))
            first, rest = workers[:1], workers[1:]
            if rest and any(client.run(loops_are_cold, workers=first).values()):
                client.run(warm_worker, plants, workers=first)
                client.run(warm_worker, plants, workers=rest)
            else:
                client.run(warm_worker, plants)
        yield client, address


def _plan(todo: list[Flight], chunk_size: int | None, cache: Any, workers: int | None = None
          ) -> tuple[list[Batch], dict[str, tuple[Any, tuple[Any, ...]]]]:
    """The flight batches (:func:`_chunks`, shrinking at the end for ``workers``) and one design
    task per design they fly."""
    chunks = _chunks(todo, chunk_size, workers)
    designs: dict[str, tuple[Any, tuple[Any, ...]]] = {}
    for chunk in chunks:
        f = chunk[0]
        if f.design_key is not None:
            designs.setdefault(f.design_key, (build_design, (
                f.case.vehicle, f.lifting, f.design.disturbance_mapping(), cache, f.dimension)))
    return [Batch([f.id for f in ch], ch, ch[0].design_key) for ch in chunks], designs


def _figures(rows: list[dict[str, Any]]) -> dict[str, Any]:
    from refgov.jobs.campaign.figures import campaign_figures

    return campaign_figures(rows)


def _record_spec(out: Path, spec: CampaignSpec) -> None:
    write_json(out / SPEC_NAME, {"campaign_version": CAMPAIGN_VERSION, "spec": spec.to_dict()})


def _design_info(dependencies: dict[str, tuple[str, Any]]) -> list[dict[str, Any]]:
    info = []
    for key, (status, value) in dependencies.items():
        entry: dict[str, Any] = {"design_key": key}
        if status == "finished":
            entry.update(mass_kg=value.params.m, d_x_per_s=value.params.d_x,
                         d_y_per_s=value.params.d_y, lifting=value.lifting,
                         from_cache=value.from_cache, Z=value.Z.summary())
        else:
            entry[status] = value
        info.append(entry)
    return info


def print_summary(outcome: CampaignOutcome, console: Any | None = None) -> None:
    """A short table of the campaign by plant and design, and where the files went (rich)."""
    from rich.console import Console
    from rich.table import Table

    console = console or Console()
    s = outcome.summary
    fps = s["flights_per_second"]
    console.print(
        f"campaign: {s['completed_flights']}/{s['flights']} flights ({s['new_flights']} new, "
        f"{s['resumed_flights']} resumed, {s['failed_flights']} failed) in {s['flight_seconds']:.1f} s"
        + (f" ({fps:.1f} flights/s on {s['workers']} workers)" if fps else "")
    )
    table = Table(title="flights by plant and design")
    for col in ("plant / design", "flights", "refused", "errors", "with violations",
                "worst thrust margin (N)", "worst angle margin (deg)"):
        table.add_column(col, justify="right")
    # margins within the violation tolerance of 0 are round-off at the boundary: shown as 0
    for name, g in s["by_plant_and_design"].items():
        table.add_row(name, str(g["flights"]), str(g["refused"]), str(g["errors"]),
                      str(g["with_violations"]),
                      format_cell(g["worst_thrust_margin_N"], zero_within=VIOLATION_TOL),
                      format_cell(g["worst_angle_margin_deg"], zero_within=math.degrees(VIOLATION_TOL)))
    console.print(table)
    flown = s.get("by_plant_and_design_flown", {})
    if any("3-D" in name for name in flown):  # which design governed the 3-D cases
        console.print("design flown: " + "; ".join(
            f"{name} {g['flights']} ({g['with_violations']} with violations, {g['errors']} errors)"
            for name, g in flown.items()), soft_wrap=True)
    if s["worst_flights"] and s["worst_flights"][0]["violations"] > 0:
        w = s["worst_flights"][0]
        console.print(f"worst flight {w['flight_id']} ({w['plant']}, {w['design']}, {w['trajectory']}, "
                      f"wind {short_wind(w['wind'])}): {int(w['violations'])} violating samples; "
                      f"replay: refgov simulate --campaign {outcome.out_dir} --flight {w['flight_id']}")
    console.print(f"written to {outcome.out_dir}/")
