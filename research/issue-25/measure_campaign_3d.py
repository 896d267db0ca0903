"""Issue 25: random 3-D campaigns, measured in one run.

Run from the repository root:

    PYTHONPATH=src MPLBACKEND=Agg python research/issue-25/measure_campaign_3d.py [COUNT [RIGID]]

Prints (docs/three-dimensions.md and research/issue-25/README.md quote the output,
measure_campaign_3d.txt):

1. COUNT (default 500) random 3-D cases (helix, climb, waypoints_3d at the spec's default
   ranges; seed 25, 10 s, default vehicle, minimal lifting, 2 workers) on the design plant in
   still air, governed by the nominal 3-D design: violating samples, errors, refused starts,
   flights/s;
2. the same cases (the same trajectories and starts: the wind is drawn after them) in wind within
   2 m/s per axis (constant, steps, turning sine), governed by the robust 3-D design for
   ``wind_max = [2, 2]`` and by the nominal 3-D design;
3. the first RIGID (default 100) of those cases on the nonlinear rigid body in still air, governed
   by the nominal 3-D design through its inner loop (what the campaign now flies), and the same
   flights with the planar design and the altitude ungoverned (what it flew before).

Every campaign is :func:`refgov.jobs.campaign.run_campaign`, except the planar comparison of 3,
which flies the same :class:`refgov.jobs.campaign.cases.Flight` objects with the 3-D selection
switched off (a process pool of 2). The set designs come from the per-user cache (computed once).
"""

from __future__ import annotations

import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from refgov.jobs.campaign import CampaignSpec, build_design, flight_row, run_campaign

KINDS = {"kinds": ["helix", "climb", "waypoints_3d"]}
BASE: dict[str, Any] = {"seed": 25, "duration_s": 10.0, "lifting": "minimal", "plants": ["design"],
                        "trajectory": KINDS}
WINDY = {"kinds": ["constant", "steps", "sine"], "constant": [0.0, 2.0], "steps": [0.0, 2.0],
         "sine": {"amplitude": [0.0, 2.0], "period": [2.0, 10.0]}}
ROBUST = {"wind_max": [2.0, 2.0]}


def _flown(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [r for r in rows if r["refused"] != 1.0 and not r["error"]]


def report(label: str, rows: list[dict[str, Any]]) -> None:
    flown = _flown(rows)
    v = np.array([r["violations"] for r in flown])
    between = np.array([r["max_intersample_excess"] for r in flown])
    alt = np.array([r["max_altitude_error_m"] for r in flown])
    excess = np.array([r["max_excess"] for r in flown])
    print(f"\n{label}: {len(rows)} flights, {len(flown)} flown, "
          f"{sum(r['refused'] == 1.0 for r in rows)} refused starts, {sum(bool(r['error']) for r in rows)} errors")
    print(f"  design flown: {sorted({r['design_flown'] for r in rows})}")
    print(f"  violating samples {int(v.sum())} on {int(np.count_nonzero(v > 0))} flights; "
          f"largest excess at the samples {excess.max():.3g}, between samples {between.max():.3g} (N or rad)")
    if any(r["design_flown"] != "none" for r in flown):
        print(f"  governor active on {sum(r['intervention_rate'] > 0 for r in flown)} flights "
              f"(mean intervention {np.mean([r['intervention_rate'] for r in flown]):.3f}); "
              f"samples outside the set {int(np.nansum([r['inadmissible_steps'] for r in flown]))}")
    print(f"  altitude error: median of the flights' largest {np.median(alt):.3g} m, largest {alt.max():.3g} m")
    by_kind: dict[str, list[float]] = {}
    for r in flown:
        by_kind.setdefault(r["trajectory"], []).append(r["violations"])
    print("  by kind: " + "; ".join(f"{k} {len(x)} flights, {int(np.count_nonzero(np.array(x) > 0))} "
                                   f"with violations ({int(np.sum(x))} samples)" for k, x in sorted(by_kind.items())))
    for e in sorted({r["error"][:160] for r in rows if r["error"]})[:3]:
        print(f"  error: {e}")


def campaign(mapping: dict[str, Any], folder: Path, label: str) -> list[dict[str, Any]]:
    spec = CampaignSpec.from_mapping(mapping)
    outcome = run_campaign(spec, folder, workers=2, progress=False, figures=False)
    for design in dict.fromkeys(r["design"] for r in outcome.rows):
        report(f"{label}, design {design}", [r for r in outcome.rows if r["design"] == design])
    s = outcome.summary
    print(f"  (the campaign: {s['flights']} flights, {s['flight_seconds']:.1f} s of flights, "
          f"{s['wall_seconds']:.1f} s wall, {s['flights_per_second']:.1f} flights/s on {s['workers']} workers)")
    return outcome.rows


_SPEC: list[Any] = []


def _planar_row(index: int) -> dict[str, Any]:
    """Flight ``index`` of the rigid-body campaign with the 3-D selection off: the planar design,
    the altitude followed ungoverned (what campaigns flew before)."""
    if not _SPEC:
        _SPEC.append(CampaignSpec.from_mapping(_SPEC_MAPPING[0]).flights())
    flight = _SPEC[0][index]
    flight.__dict__["dimension"] = 2  # the cached selection, before design_key reads it
    design = build_design(flight.case.vehicle, flight.lifting, None, cache=True, dimension=2)
    row = flight_row(flight, design)
    row["design_flown"] = "planar"
    return row


_SPEC_MAPPING: list[dict[str, Any]] = []


def main(count: int, rigid: int) -> None:
    out = Path(tempfile.mkdtemp(prefix="campaign-3d-"))
    print(f"seed {BASE['seed']}, {BASE['duration_s']} s flights, default vehicle, minimal lifting, "
          f"kinds {KINDS['kinds']} at the spec's default ranges")
    t = time.perf_counter()
    design = build_design(CampaignSpec.from_mapping(BASE).parameters, "minimal", None, cache=True, dimension=3)
    robust = build_design(design.params, "minimal", ROBUST, cache=True, dimension=3)
    print(f"designs: nominal 3-D Z {design.Z.rows} rows, robust 3-D (2 m/s) Z {robust.Z.rows} rows "
          f"({time.perf_counter() - t:.1f} s, from the cache when present)")

    campaign({**BASE, "count": count}, out / "still", "1. design plant, still air")
    campaign({**BASE, "count": count, "designs": ["none"]}, out / "free", "1b. the same, ungoverned")
    campaign({**BASE, "count": count, "designs": [ROBUST, "nominal"], "wind": WINDY}, out / "wind",
             "2. design plant, wind within 2 m/s")
    rigid_map = {**BASE, "count": rigid, "plants": ["nonlinear"]}
    campaign(rigid_map, out / "rigid", "3. nonlinear plant, still air, nominal 3-D design")
    _SPEC_MAPPING.append(rigid_map)
    t = time.perf_counter()
    with ProcessPoolExecutor(2, initializer=_SPEC_MAPPING.append, initargs=(rigid_map,)) as pool:
        rows = list(pool.map(_planar_row, range(rigid)))
    report("3. nonlinear plant, still air, planar design (altitude ungoverned)", rows)
    print(f"  {time.perf_counter() - t:.1f} s wall on 2 processes")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 500, int(sys.argv[2]) if len(sys.argv) > 2 else 100)
