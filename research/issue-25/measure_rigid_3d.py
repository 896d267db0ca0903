"""Issue 25: the robust 3-D design for the rigid body, flown (docs/design-3d.md section 8).

Run from the repository root:

    PYTHONPATH=src MPLBACKEND=Agg python research/issue-25/measure_rigid_3d.py [RATE [COUNT [WIND]]]

With ``[disturbance] model_mismatch = "nonlinear"``, ``rate_max_deg_s = RATE`` (default 60) and
``wind_max = [WIND, WIND]`` (default 0), the default envelope rows
(:class:`refgov.quadrotor.robust_rigid_3d.Envelope3D`), default vehicle, minimal lifting:

1. the design (from the per-user cache when present): rows, t*, seconds, the bounds;
2. ``helix``, ``climb`` and ``dive`` on the nonlinear rigid body under the 3-D inner loop (its
   rate yaw law), governed by it and ungoverned (the same loop), in still air and, with WIND, in
   ``steps:WIND`` (seed 3): violating samples, the largest excess (samples, between samples),
   samples outside the set, the altitude errors;
3. COUNT (default 100) random 3-D campaign cases (seed 25, 10 s, helix, climb, waypoints_3d at the
   spec's default ranges) on the nonlinear plant with that design (:func:`run_campaign`, 2 workers).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from refgov.jobs.campaign import CampaignSpec, build_design, run_campaign
from refgov.jobs.runs import run_scenario
from refgov.quadrotor.disturbance import DisturbanceSpec
from refgov.quadrotor.parameters import QuadrotorParameters


def _flight(label: str, result: Any) -> None:
    s = result.summary_metrics()
    print(f"  {label}: violating {s['violations']}, worst excess thrust {s['max_thrust_violation_N']:.3g} N, "
          f"angle {s['max_angle_violation_deg']:.3g} deg, between samples {s.get('max_intersample_violation', 0.0):.3g}; "
          f"rotors {s['min_rotor_thrust_N']:.3f}-{s['max_rotor_thrust_N']:.3f} N, tilt <= {s['max_tilt_deg']:.1f} deg; "
          f"altitude error max {s['max_altitude_error_m']:.3g} m, rms {s['rms_altitude_error_m']:.3g} m; "
          f"tracking rms {s['rms_tracking_error_m']:.3g} m")


def main(rate: float, count: int, wind: float) -> None:
    params = QuadrotorParameters()
    table = {"model_mismatch": "nonlinear", "rate_max_deg_s": rate, "wind_max": [wind, wind]}
    spec = DisturbanceSpec.from_mapping(table)
    t = time.perf_counter()
    design = build_design(params, "minimal", table, cache=True, dimension=3)
    info = design.robust.margins
    rb = info["rigid_body"]
    print(f"1. design {spec.describe()}: O_inf,Z1 t* {design.Z1.t_star}, {design.Z1.rows} rows; O_inf,Z t* "
          f"{design.Z.t_star}, {design.Z.rows} rows; {info['seconds']:.1f} s to compute "
          f"({time.perf_counter() - t:.1f} s now, cached when present); worst margins "
          f"{design.robust.worst_margin_Z1:.3g}, {design.robust.worst_margin_Z:.3g}")
    print(f"   psi_bar {rb['psi_bar_rad']:.3g} rad, body rate {rb['body_rate_rad_s']:.3g} rad/s, velocity residuals "
          f"{np.round(rb['velocity_residual_mps2'], 3).tolist()} m/s^2, eta {np.round(rb['eta_N'], 3).tolist()} N, "
          f"eta beyond the vertex gains {np.round(rb['eta_rest_N'], 3).tolist()} N (collective drag "
          f"{rb['collective_N']:.3g} N), envelope w {rb['w_max']}, w' {rb['w_rate_max']}, speed {rb['speed_max_mps']}")
    winds = [None] + ([f"steps:{wind:g}"] if wind > 0 else [])
    print("2. scenarios on the nonlinear rigid body (3-D inner loop, rate yaw law)")
    for flown in winds:
        for name in ("helix", "climb", "dive"):
            t = time.perf_counter()
            run = run_scenario(name, params, plant="nonlinear", lifting="minimal", design=design,
                               disturbance=spec, wind=flown, seed=3, cache=True)
            print(f" {name}, wind {flown or 'none'} ({time.perf_counter() - t:.0f} s; samples outside the set "
                  f"{run.summary.get('inadmissible_steps')}, inner loop {run.summary.get('inner_loop')}, "
                  f"design {run.summary.get('design')})")
            _flight("governed", run.result)
            _flight("ungoverned", run.ungoverned)
    if count <= 0:
        return
    out = Path(tempfile.mkdtemp(prefix="rigid-3d-"))
    mapping = {"seed": 25, "duration_s": 10.0, "lifting": "minimal", "plants": ["nonlinear"], "count": count,
               "trajectory": {"kinds": ["helix", "climb", "waypoints_3d"]}, "designs": [table]}
    outcome = run_campaign(CampaignSpec.from_mapping(mapping), out, workers=2, progress=False, figures=False)
    rows = outcome.rows
    flown = [r for r in rows if r["refused"] != 1.0 and not r["error"]]
    v = np.array([r["violations"] for r in flown])
    print(f"3. campaign: {len(rows)} flights, {len(flown)} flown, {sum(r['refused'] == 1.0 for r in rows)} refused "
          f"starts, {sum(bool(r['error']) for r in rows)} errors; design flown {sorted({r['design_flown'] for r in rows})}")
    if flown:
        print(f"  violating samples {int(v.sum())} on {int(np.count_nonzero(v))} flights; largest excess at the samples "
              f"{max(r['max_excess'] for r in flown):.3g}, between samples "
              f"{max(r['max_intersample_excess'] for r in flown):.3g}; samples outside the set "
              f"{int(np.nansum([r['inadmissible_steps'] for r in flown]))}; altitude error largest "
              f"{max(r['max_altitude_error_m'] for r in flown):.3g} m")
    for e in sorted({r["error"][:200] for r in rows if r["error"]})[:3]:
        print(f"  error: {e}")
    s = outcome.summary
    print(f"  ({s['flights']} flights, {s['wall_seconds']:.1f} s wall on {s['workers']} workers)")


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 60.0, int(sys.argv[2]) if len(sys.argv) > 2 else 100,
         float(sys.argv[3]) if len(sys.argv) > 3 else 0.0)
