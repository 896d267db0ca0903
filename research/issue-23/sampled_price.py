"""The price of the sampled tilt designs: the largest rate tracked on R = 1.8 m from rest in
still air, flown by the compiled rigid body with the tilt loop sampled at the design's rate
(refgov.jobs.robustness's test of "tracked", on the compiled flight instead of solve_ivp, which
at 4 kHz integrates 40 pieces a sample).

Run: ``PYTHONPATH=src python research/issue-23/sampled_price.py [inner_rate_hz|none] [wind]``
(``none``: the continuous loop's design, flown continuous).
"""

from __future__ import annotations

import json
import sys

import numpy as np

from refgov.flight import compiled as fast
from refgov.flight.policies import make_policy
from refgov.jobs.robustness import TRACKED_TOLERANCE
from refgov.jobs.sweep.flight import flight_metrics as sweep_metrics
from refgov.jobs.sweep.spec import SweepPoint
from refgov.quadrotor.design import design_envelope
from refgov.quadrotor.disturbance import DisturbanceSpec
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.trajectories import Circle

FINAL_WINDOW_S = 5.0


def main() -> None:
    hz = float(sys.argv[1]) if len(sys.argv) > 1 and sys.argv[1] != "none" else None
    w = float(sys.argv[2]) if len(sys.argv) > 2 else 2.0
    p = QuadrotorParameters()
    spec = DisturbanceSpec(wind_max=(w, w), model_mismatch="nonlinear", inner_loop="tilt",
                           rate_max_deg_s=75.0, speed_max_mps=3.0,
                           **({} if hz is None else {"inner_rate_hz": hz}))
    design = design_envelope(p, disturbance=spec, cache=None)
    rows = []
    for rate in np.round(np.arange(0.6, 1.56, 0.1), 2):
        traj = Circle(1.8, float(rate))
        s0 = np.zeros(8)
        s0[0] = 1.8  # on the circle at rest (the robustness test's start)
        governed = fast.fly_nonlinear(p, traj, s0, 30.0, make_policy("rg", design, p, trajectory=traj),
                                      inner_loop="tilt", inner_rate_hz=hz)
        free = fast.fly_nonlinear(p, traj, s0, 30.0, None, inner_loop="tilt", inner_rate_hz=hz)
        point = SweepPoint(radius=1.8, rate=float(rate), offset=(0.0, 0.0), params=p, duration_s=30.0,
                           window_s=FINAL_WINDOW_S, kappa_method="exact", lifting="full")
        m = sweep_metrics(governed, point, TRACKED_TOLERANCE)
        f = sweep_metrics(free, point, TRACKED_TOLERANCE)
        tracked = (abs(m["rate_ratio"] - 1.0) <= TRACKED_TOLERANCE and abs(m["speed_ratio"] - 1.0) <= TRACKED_TOLERANCE
                   and m["rms_tracking_error_final_window_m"] <= f["rms_tracking_error_final_window_m"]
                   + TRACKED_TOLERANCE * 1.8)
        rows.append({"rate": float(rate), "tracked": bool(tracked), "violations": int(m["violations"]),
                     "rate_ratio": round(float(m["rate_ratio"]), 3)})
        print(rows[-1], flush=True)
    tracked = [r["rate"] for r in rows if r["tracked"]]
    print(json.dumps({"inner_rate_hz": hz, "wind": w, "largest_tracked_rate_rad_s": max(tracked) if tracked else None}))


if __name__ == "__main__":
    main()
