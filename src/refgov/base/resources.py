"""What a flight will cost, known before it is allocated, and the cap that refuses a runaway.

A flight of ``N = round(duration / Ts)`` samples holds its logs (states, references, thrusts) and,
for the summary's ``max_intersample_violation``, the plant's dense output at
:data:`refgov.flight.metrics.INTERSAMPLE_POINTS` points per interval; a governed run flies its
ungoverned twin as well. Memory and time are linear in ``N``, with a slope per plant that was
measured (:data:`RUN_COSTS`). :func:`check_samples` refuses a flight beyond
:data:`DEFAULT_MAX_SAMPLES` (or the caller's cap) with one sentence giving both estimates and the
option that raises the cap, before a single array of it exists: ``[scenario] duration = 1e8``
would otherwise ask NumPy for 74.5 GiB.
"""

from __future__ import annotations

import dataclasses
import math

from refgov.base.errors import ResourceLimitError

__all__ = [
    "DEFAULT_MAX_SAMPLES",
    "RUN_COSTS",
    "RunCost",
    "check_samples",
    "estimate_run",
    "flight_samples",
    "format_bytes",
    "format_seconds",
]

#: Samples a flight may have unless the caller raises the cap (``--max-samples``): 1,000 s of
#: flight at the default Ts = 10 ms, about 0.4 GB on the design plant.
DEFAULT_MAX_SAMPLES: int = 100_000


@dataclasses.dataclass(frozen=True)
class RunCost:
    """Cost of one sample of a run (a governed run includes its ungoverned twin).

    Attributes
    ----------
    bytes_per_sample : float
        Peak memory per sample: the logs of both flights, the dense output of the metrics and the
        timeseries written, B.
    seconds_per_sample : float
        Wall time per sample: the flights, the metrics, the files and the figures, s.
    """

    bytes_per_sample: float
    seconds_per_sample: float


#: Cost per sample by ``(plant, governed)``. Measured on the project's 2-core machine (loaded by
#: other jobs), from ``refgov simulate paper-c`` at two durations (20 s and 200 s; RotorPy 20 s
#: and 100 s), as the slope between them: time from the wall clock, memory from the peak that
#: ``tracemalloc`` saw in the run (the larger of it and the resident-set slope), rounded up.
#: Memory re-measured once the campaign and robust work had landed (tracemalloc slopes
#: between 3 s and 12 s flights, RotorPy 1 s and 4 s: design 3.1 / 2.9 kB, nonlinear 11.4 / 6.9 kB,
#: RotorPy 3.3 / 3.5 kB per sample, governed / not). The test suite checks the design plant's
#: memory slope against a fresh measurement.
RUN_COSTS: dict[tuple[str, bool], RunCost] = {
    ("design", True): RunCost(4_000.0, 1.5e-4),
    ("design", False): RunCost(4_000.0, 1.4e-4),
    ("nonlinear", True): RunCost(14_000.0, 3.0e-3),
    ("nonlinear", False): RunCost(8_000.0, 1.5e-3),
    ("rotorpy", True): RunCost(6_000.0, 3.0e-2),
    ("rotorpy", False): RunCost(4_000.0, 1.0e-2),
    # crazyflow: time from 20 s governed flights of the Crazyflie (2.0 ms per sample, its process
    # started, machine loaded); memory taken as RotorPy's (the same per-interval records).
    ("crazyflow", True): RunCost(6_000.0, 3.0e-3),
    ("crazyflow", False): RunCost(4_000.0, 2.5e-3),
}


def flight_samples(duration: float, Ts: float) -> int | float:
    """``round(duration / Ts)``, the samples of a flight; ``inf`` when the ratio overflows."""
    ratio = float(duration) / float(Ts)
    return int(round(ratio)) if math.isfinite(ratio) else math.inf


def estimate_run(samples: float, plant: str = "design", governed: bool = True) -> tuple[float, float]:
    """``(bytes, seconds)`` a run of ``samples`` samples will take (:data:`RUN_COSTS`; a plant
    not in the table is costed as the slowest and largest one)."""
    cost = RUN_COSTS.get((plant, bool(governed)))
    if cost is None:
        cost = RunCost(max(c.bytes_per_sample for c in RUN_COSTS.values()),
                       max(c.seconds_per_sample for c in RUN_COSTS.values()))
    return samples * cost.bytes_per_sample, samples * cost.seconds_per_sample


def format_bytes(n: float) -> str:
    """``"1.2 GB"``-style text (decimal units)."""
    if not math.isfinite(n):
        return "unbounded memory"
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} B"


def format_seconds(s: float) -> str:
    """``"3.2 h"``-style text."""
    if not math.isfinite(s):
        return "forever"
    for unit, size in (("years", 365.25 * 86400.0), ("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if s >= size:
            return f"{s / size:.3g} {unit}"
    return f"{s:.2g} s"


def check_samples(
    samples: float,
    *,
    max_samples: int | None = DEFAULT_MAX_SAMPLES,
    plant: str = "design",
    governed: bool = True,
    what: str = "The flight",
) -> None:
    """Refuse a run of more than ``max_samples`` samples (None: no cap).

    Raises
    ------
    ResourceLimitError
        One sentence: the samples, the estimated memory and time on ``plant``, the cap, and that
        ``--max-samples`` raises it.
    """
    if max_samples is None or samples <= max_samples:
        return
    size, seconds = estimate_run(samples, plant, governed)
    count = f"{samples:,}" if isinstance(samples, int) else "too many"
    raise ResourceLimitError(
        f"{what} needs {count} samples, about {format_bytes(size)} of memory and "
        f"{format_seconds(seconds)} on the {plant} plant, beyond the cap of {max_samples:,} "
        "samples; raise it with --max-samples (max_samples= in Python) if this is meant.")
