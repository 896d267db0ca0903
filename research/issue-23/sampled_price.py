"""The price of the sampled tilt designs: the largest rate tracked on R = 1.8 m from rest in
still air, flown by the compiled rigid body with the tilt loop sampled at the design's rate
(refgov.jobs.robustness's test of "tracked", on the compiled flight instead of solve_ivp, which
at 4 kHz integrates 40 pieces a sample).

Run: ``PYTHONPATH=src python research/issue-23/sampled_price.py [inner_rate_hz|none] [wind]
[gain_scale] [rate_max_deg_s] [first_rate] [rate_step]`` (``none``: the continuous loop's design,
flown continuous; ``gain_scale`` a: the velocity loop's poles times a, ``k3 a, k2 a^2, k1 a^3``;
defaults 1, 75 deg/s, rates from 0.6 in steps of 0.1 rad/s). The response rows also give the
final window's rms of the governed and the ungoverned flight.

:func:`largest_tracked` is the measurement itself (research/issue-23/pole_price.py sweeps it).
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from collections.abc import Callable, Sequence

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
RADIUS = 1.8


def tracked_row(p: QuadrotorParameters, design, rate: float, hz: float | None) -> dict:  # noqa: ANN001
    """Fly R = 1.8 m at ``rate`` from rest on the circle, governed by ``design`` and not; the
    robustness test's "tracked" (final rate and speed within the tolerance, final-window rms at
    most ``tolerance * R`` above the ungoverned flight's)."""
    traj = Circle(RADIUS, float(rate))
    s0 = np.zeros(8)
    s0[0] = RADIUS  # on the circle at rest (the robustness test's start)
    governed = fast.fly_nonlinear(p, traj, s0, 30.0, make_policy("rg", design, p, trajectory=traj),
                                  inner_loop="tilt", inner_rate_hz=hz)
    free = fast.fly_nonlinear(p, traj, s0, 30.0, None, inner_loop="tilt", inner_rate_hz=hz)
    point = SweepPoint(radius=RADIUS, rate=float(rate), offset=(0.0, 0.0), params=p, duration_s=30.0,
                       window_s=FINAL_WINDOW_S, kappa_method="exact", lifting="full")
    m = sweep_metrics(governed, point, TRACKED_TOLERANCE)
    f = sweep_metrics(free, point, TRACKED_TOLERANCE)
    tracked = (abs(m["rate_ratio"] - 1.0) <= TRACKED_TOLERANCE and abs(m["speed_ratio"] - 1.0) <= TRACKED_TOLERANCE
               and m["rms_tracking_error_final_window_m"] <= f["rms_tracking_error_final_window_m"]
               + TRACKED_TOLERANCE * RADIUS)
    return {"rate": float(rate), "tracked": bool(tracked), "violations": int(m["violations"]),
            "rms_m": round(float(m["rms_tracking_error_final_window_m"]), 3),
            "rms_ungoverned_m": round(float(f["rms_tracking_error_final_window_m"]), 3),
            "rate_ratio": round(float(m["rate_ratio"]), 3)}


def largest_tracked(p: QuadrotorParameters, spec: DisturbanceSpec, rates: Sequence[float], *,
                    stop_at_first_miss: bool = False,
                    report: Callable[[dict], None] | None = None) -> tuple[float | None, list[dict], object, float]:
    """Design for ``(p, spec)`` (no cache) and fly ``rates`` (ascending); the largest tracked.

    Returns ``(largest tracked rate or None, the rows, the design, its wall time in s)``. Raises what
    :func:`design_envelope` raises when no design exists (a DisturbanceTooLargeError says by
    how much). ``stop_at_first_miss`` skips the rates above the first one not tracked.
    """
    t0 = time.perf_counter()
    design = design_envelope(p, disturbance=spec, cache=None)
    design_s = time.perf_counter() - t0
    rows = []
    for rate in rates:
        rows.append(tracked_row(p, design, float(rate), spec.inner_rate_hz))
        if report is not None:
            report(rows[-1])
        if stop_at_first_miss and not rows[-1]["tracked"]:
            break
    tracked = [r["rate"] for r in rows if r["tracked"]]
    return (max(tracked) if tracked else None), rows, design, design_s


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
    best, _, _, _ = largest_tracked(p, spec, np.round(np.arange(first, 1.56, step), 2),
                                 report=lambda row: print(row, flush=True))
    print(json.dumps({"inner_rate_hz": hz, "wind": w, "gain_scale": a, "rate_max_deg_s": rate_max,
                      "largest_tracked_rate_rad_s": best}))


if __name__ == "__main__":
    main()
