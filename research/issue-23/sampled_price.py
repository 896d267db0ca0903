"""The price of the sampled tilt designs: the largest rate tracked on R = 1.8 m from rest in
still air, flown by the compiled rigid body with the tilt loop sampled at the design's rate
(refgov.jobs.robustness's test of "tracked", on the compiled flight instead of solve_ivp, which
at 4 kHz integrates 40 pieces a sample).

Run: ``PYTHONPATH=src python research/issue-23/sampled_price.py [inner_rate_hz|none] [wind]
[gain_scale] [rate_max_deg_s] [first_rate] [rate_step]`` (``none``: the continuous loop's design,
flown continuous; ``gain_scale`` a: the velocity loop's poles times a, ``k3 a, k2 a^2, k1 a^3``;
defaults 1, 75 deg/s, rates from 0.6 in steps of 0.1 rad/s). The response rows also give the
final window's rms of the governed and the ungoverned flight.
"""

from __future__ import annotations

import dataclasses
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
    a = float(sys.argv[3]) if len(sys.argv) > 3 else 1.0
    rate_max = float(sys.argv[4]) if len(sys.argv) > 4 else 75.0
    first = float(sys.argv[5]) if len(sys.argv) > 5 else 0.6
    step = float(sys.argv[6]) if len(sys.argv) > 6 else 0.1
    base = QuadrotorParameters()
    p = dataclasses.replace(base, k1=base.k1 * a**3, k2=base.k2 * a**2, k3=base.k3 * a)
    spec = DisturbanceSpec(wind_max=(w, w), model_mismatch="nonlinear", inner_loop="tilt",
                           rate_max_deg_s=rate_max, speed_max_mps=3.0,
                           **({} if hz is None else {"inner_rate_hz": hz}))
    design = design_envelope(p, disturbance=spec, cache=None)
    rows = []
    for rate in np.round(np.arange(first, 1.56, step), 2):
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
                     "rms_m": round(float(m["rms_tracking_error_final_window_m"]), 3),
                     "rms_ungoverned_m": round(float(f["rms_tracking_error_final_window_m"]), 3),
                     "rate_ratio": round(float(m["rate_ratio"]), 3)})
        print(rows[-1], flush=True)
    tracked = [r["rate"] for r in rows if r["tracked"]]
    print(json.dumps({"inner_rate_hz": hz, "wind": w, "gain_scale": a, "rate_max_deg_s": rate_max,
                      "largest_tracked_rate_rad_s": max(tracked) if tracked else None}))


if __name__ == "__main__":
    main()
