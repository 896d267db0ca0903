"""Verification campaigns: thousands of randomised flights on every plant, with compiled loops.

A guarantee is believed when it survives many flights nobody chose. A campaign (``refgov
campaign FILE``) draws random vehicles, trajectories, starts and winds from one seed, flies each
case on every plant with every design on Dask (the sweep's machinery: embedded LocalCluster or
``--scheduler``, a journal, resume, a progress bar), judges every flight against the true
envelope at the samples and between them, and writes ``flights.csv``, ``summary.json`` and
figures; ``refgov simulate --campaign DIR --flight ID`` flies any flight again, exactly.

Modules: :mod:`~refgov.jobs.campaign.spec` (the file, its draws, the flights),
:mod:`~refgov.jobs.campaign.distributions` and :mod:`~refgov.jobs.campaign.cases` (its parts),
:mod:`~refgov.jobs.campaign.designs` (the one function that builds a design),
:mod:`~refgov.flight.compiled` (the compiled flight loops), :mod:`~refgov.jobs.campaign.flight` (one
flight on a worker), :mod:`~refgov.jobs.campaign.engine` (the Dask driver),
:mod:`~refgov.jobs.campaign.outputs`, :mod:`~refgov.jobs.campaign.figures`,
:mod:`~refgov.jobs.campaign.replay`, :mod:`~refgov.jobs.campaign.demo`.
"""

from __future__ import annotations

from refgov.jobs.campaign.demo import demo_campaign
from refgov.jobs.campaign.designs import build_design
from refgov.jobs.campaign.engine import CampaignOutcome, print_summary, read_recorded_spec, run_campaign
from refgov.jobs.campaign.flight import TABLE_COLUMNS, flight_row
from refgov.jobs.campaign.outputs import read_flights, write_flights
from refgov.jobs.campaign.replay import find_flight, replay_flight
from refgov.jobs.campaign.cases import Case, DesignChoice, Flight
from refgov.jobs.campaign.distributions import Distribution
from refgov.jobs.campaign.spec import CampaignSpec, load_campaign

__all__ = [
    "TABLE_COLUMNS",
    "CampaignOutcome",
    "CampaignSpec",
    "Case",
    "DesignChoice",
    "Distribution",
    "Flight",
    "build_design",
    "demo_campaign",
    "find_flight",
    "flight_row",
    "load_campaign",
    "print_summary",
    "read_flights",
    "read_recorded_spec",
    "replay_flight",
    "run_campaign",
    "write_flights",
]
