"""The flight-envelope map: sweeps of governed and ungoverned flights on ``dask.distributed``.

Where is the envelope? For a grid (or random sample) of circles (radius, rate), vehicles (mass,
drag) and start offsets, every point is flown twice on the design model, with the reference
governor and without, and reduced to one row of ``sweep.csv``: tracking error, commanded and
achieved speed and rate, governor activity, rotor-thrust and tilt extremes, violations. The
flights run on a Dask cluster (an embedded LocalCluster by default), the sets are designed once
per vehicle, finished points are journaled so that an interrupted sweep resumes, and the maps
set the result against the physical tilt boundary (:func:`feasible_rate`).

Modules: :mod:`~refgov.jobs.sweep.spec` (what to fly), :mod:`~refgov.jobs.sweep.physics` (the boundary),
:mod:`~refgov.jobs.sweep.flight` (one point, on a worker), :mod:`~refgov.jobs.sweep.engine` (the Dask
driver, on :mod:`refgov.jobs.journaled`: the durable record and the run shared with the campaigns),
:mod:`~refgov.jobs.sweep.figures`.
"""

from __future__ import annotations

from refgov.jobs.sweep.engine import (
    SweepOutcome,
    envelope_summary,
    print_summary,
    read_table,
    run_sweep,
    write_table,
)
from refgov.jobs.sweep.flight import FLIGHT_METRICS, TABLE_COLUMNS, fly_point
from refgov.jobs.journaled import Journal, read_journal
from refgov.jobs.sweep.physics import feasible_rate, required_tilt
from refgov.jobs.sweep.spec import (
    DEFAULT_RADII,
    DEFAULT_RATES,
    RandomSample,
    SweepPoint,
    SweepSpec,
    load_spec,
)

__all__ = [
    "DEFAULT_RADII",
    "DEFAULT_RATES",
    "FLIGHT_METRICS",
    "Journal",
    "RandomSample",
    "SweepOutcome",
    "SweepPoint",
    "SweepSpec",
    "TABLE_COLUMNS",
    "envelope_summary",
    "feasible_rate",
    "fly_point",
    "load_spec",
    "print_summary",
    "read_journal",
    "read_table",
    "required_tilt",
    "run_sweep",
    "write_table",
]
