"""Summaries of fixed flights, computed on main before the consolidation (issue 10).

Run on that commit (6aca3cb, the API of the time): python tests/data/make_pinned_before_consolidation.py
"""
import json
from pathlib import Path
import numpy as np
from refgov.quadrotor.design import design_envelope
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.jobs.runs import run_scenario
from refgov.flight.plants.validation import fly, flight_row
from refgov.jobs.sweep.spec import SweepSpec
from refgov.jobs.sweep.flight import fly_point

TIMING = {"wall_seconds", "rg_step_us_median"}
def clean(d):
    return {k: v for k, v in d.items() if k not in TIMING}

p = QuadrotorParameters()
out = {"summaries": {}, "rows": {}, "sweep": {}, "sets": {}}
for lifting in ("full", "minimal"):
    d = design_envelope(p, lifting, use_cache=False)
    out["sets"][lifting] = {"Z1_rows": d.Z1.rows, "Z_rows": d.Z.rows, "Z1_t_star": d.Z1.t_star, "Z_t_star": d.Z.t_star,
                            "Z_H_sum": float(np.abs(d.Z.H).sum()), "Z_h_sum": float(d.Z.h.sum())}
design = design_envelope(p, "full", use_cache=False)
for sc in ("paper-a", "paper-b", "paper-c", "ramp"):
    for gov in (True, False):
        for kappa in (("exact", "bisection") if gov else ("exact",)):
            run = run_scenario(sc, p, governed=gov, kappa_method=kappa, design=design if gov else None, with_ungoverned=False)
            out["summaries"][f"{sc}|{'rg' if gov else 'none'}|{kappa}"] = clean(run.summary)
for sc, plant, dur in (("paper-b", "nonlinear", 3.0), ("paper-c", "nonlinear", 2.0), ("paper-c", "rotorpy", 0.5)):
    for gov in (True, False):
        r, pol = fly(p, sc, plant, design=design if gov else None, duration=dur)
        out["rows"][f"{sc}|{plant}|{'rg' if gov else 'none'}|{dur}"] = clean(flight_row(r))
spec = SweepSpec(radius=(1.8,), rate=(1.0, 2.0), duration_s=6.0)
for pt in spec.points(p):
    out["sweep"][pt.id] = {k: v for k, v in fly_point(pt, design).items() if "wall" not in k and "step_us" not in k}
with open(Path(__file__).with_name("pinned_before_consolidation.json"), "w") as handle:
    json.dump(out, handle, indent=1, sort_keys=True, default=float)
print("ok", len(out["summaries"]), len(out["rows"]), len(out["sweep"]))
