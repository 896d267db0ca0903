"""Fly one campaign flight again, exactly: ``refgov simulate --campaign DIR --flight ID``.

The campaign folder records its spec (``campaign.json``); the flight is rebuilt from it (same
case draw, plant, design and implementation), its set design is loaded through the design
cache, and it is flown and judged as in the campaign. :func:`replay_flight` returns it as a
:class:`refgov.jobs.runs.ScenarioRun`, so it is written like any ``refgov simulate`` run: full
``timeseries.csv``, ``summary.json`` and figures (with its ungoverned twin on the path figure).
Its summary equals the campaign's row: to round-off on the design plant, exactly with the same
implementation elsewhere, and to the solver's tolerance when flown with the other one.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from refgov.quadrotor.wind_spec import short_wind
from refgov.jobs.campaign.designs import build_design
from refgov.jobs.campaign.engine import read_recorded_spec
from refgov.jobs.campaign.flight import flight_summary, fly, scenario_name
from refgov.jobs.campaign.cases import Flight
from refgov.jobs.campaign.spec import IMPLEMENTATIONS
from refgov.base.errors import ConfigError
from refgov.jobs.runs import ScenarioRun
from refgov.quadrotor.scenarios import Scenario

__all__ = ["find_flight", "replay_flight"]


def find_flight(out_dir: str | os.PathLike[str], flight_id: str) -> Flight:
    """The flight ``flight_id`` of the campaign recorded in ``out_dir``.

    Raises
    ------
    ConfigError
        If the folder holds no campaign record, or the campaign has no such flight.
    """
    spec = read_recorded_spec(out_dir)
    flights = {f.id: f for f in spec.flights()}
    if flight_id not in flights:
        raise ConfigError(
            f"The campaign in {out_dir} has no flight {flight_id!r} (its flights.csv lists the "
            f"{len(flights)} ids in the column flight_id)."
        )
    return flights[flight_id]


def replay_flight(
    out_dir: str | os.PathLike[str],
    flight_id: str,
    *,
    implementation: str | None = None,
    cache: Any = True,
    with_ungoverned: bool = True,
) -> ScenarioRun:
    """Fly a campaign flight again and return it as a run with its summary.

    Parameters
    ----------
    out_dir
        The campaign's output folder.
    flight_id
        The ``flight_id`` of its row.
    implementation
        ``"compiled"`` or ``"reference"`` to fly it with another implementation than the
        campaign's (default: the campaign's own).
    cache
        Cache of the set designs (as :func:`refgov.quadrotor.design.design_envelope`).
    with_ungoverned
        Also fly the flight without a governor, for the path figure.

    Raises
    ------
    ConfigError
        On a missing campaign or flight, or an unknown implementation.
    """
    import dataclasses

    flight = find_flight(out_dir, flight_id)
    if implementation is not None:
        if implementation not in IMPLEMENTATIONS:
            raise ConfigError(f"'implementation' must be one of {', '.join(IMPLEMENTATIONS)}; got {implementation!r}.")
        if flight.plant not in ("rotorpy", "crazyflow"):  # they fly through simulate only
            flight = dataclasses.replace(flight, implementation=implementation, id=flight.id)
    design = None
    if flight.design.governed:
        design = build_design(flight.case.vehicle, flight.lifting, flight.design.disturbance_mapping(),
                              cache=cache, dimension=flight.dimension)
    result, policy = fly(flight, design)
    summary = flight_summary(result, policy, design)
    ungoverned = None
    if with_ungoverned and flight.design.governed:
        from refgov.jobs.campaign.cases import DesignChoice

        try:
            ungoverned, _ = fly(dataclasses.replace(flight, design=DesignChoice("none"), id=flight.id), None)
        except Exception:  # noqa: BLE001 - the twin is only drawn; the flight itself stands
            ungoverned = None
    case = flight.case
    scenario = Scenario(
        scenario_name(flight),
        f"Campaign flight {flight.id}: case {case.index}, {case.trajectory_kind}, {flight.plant} "
        f"plant, design {flight.design.label}, wind {short_wind(case.wind_spec)}.",
        case.build_trajectory, case.offset, flight.duration_s,
    )
    return ScenarioRun(scenario, result, ungoverned, design, summary)


def replay_command(campaign: Path, flight_id: str | None, out: Path | None, json_out: bool,
                   figures: bool = True) -> None:
    """What ``refgov simulate --campaign DIR --flight ID`` does: fly, write (with ``figures``),
    print."""
    import sys

    from refgov.jobs import runs

    if flight_id is None:
        raise ConfigError("--campaign needs --flight ID (a flight_id of the campaign's flights.csv).")
    run = replay_flight(campaign, flight_id)
    out_dir = out if out is not None else Path(campaign) / "flights" / flight_id
    runs.write_run(run, out_dir, figures=figures)
    if json_out:
        sys.stdout.write(runs.summary_json(run))
    else:
        runs.print_run(run, out_dir)
