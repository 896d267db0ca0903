"""The Crazyflie on crazyflow: designs, the scaled paper scenarios, crazyflow's own controller,
and the size of its rotor lag (docs/crazyflow.md). Needs the extra ``refgov[crazyflow]``.

Run: ``python benchmarks/crazyflow_flights.py`` (prints one JSON object; about 3 minutes).

For the vehicle of ``examples/crazyflie.toml`` it designs the nominal sets and the robust tilt
design (:data:`ROBUST`, the campaign's), then flies paper-b, paper-c and the lemniscate as
scaled in ``examples/crazyflie-*.toml`` (20 s each): governed with each design on crazyflow (and
the robust one on the rigid body too), our controller ungoverned, and crazyflow's own controller
(its Mellinger cascade) on the same reference. Each flight is judged at the samples and between
them (crazyflow's 500 Hz steps).

The lag (what a motor-dynamics bound would need): crazyflow's rotor speed follows its command
with ``w' = a1 (c - w) + a2 (c^2 - w^2)`` spinning up and ``d1, d2`` spinning down; at hover
speed that is a time constant ``1 / (a1 + 2 a2 w)`` up and ``1 / (d1 + 2 d2 w)`` down. On the
governed flights it measures the thrust shift per rotor (commanded minus the thrust of the rotor
speed, at the samples), the largest commanded thrust rate per rotor and the commanded roll/pitch
torque rate (over crazyflow's steps), and the first-order estimate ``tau max |T'|``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from refgov.flight.crazyflie import ROBUST, rotor_time_constants
from refgov.flight.plants import make_plant
from refgov.flight.plants.crazyflow_plant import fly_crazyflow_controller
from refgov.jobs.runs import design_sets, run_scenario
from refgov.quadrotor.config import read_config
from refgov.quadrotor.disturbance import DisturbanceSpec
from refgov.quadrotor.scenarios import CUSTOM
from refgov.quadrotor.thrust import mixing_matrix

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SCENARIOS = ("paper-b", "paper-c", "lemniscate")
KEYS = ("violations", "max_angle_violation_deg", "max_thrust_violation_N", "max_intersample_violation",
        "max_tilt_deg", "rms_tracking_error_m", "inadmissible_steps", "wall_seconds")


def lag_measures(result, params, taus: tuple[float, float]) -> dict:  # noqa: ANN001
    """The lag's size on one crazyflow flight (module docstring)."""
    rec = result.record
    shift = rec.thrusts - rec.applied  # commanded minus the thrust of the rotor speed, N
    n = len(rec.substeps[1]) // len(rec.thrusts) + 1  # crazyflow's steps per sample
    steps = np.empty((len(rec.thrusts) * n, 4))
    steps[::n] = rec.thrusts
    for j in range(1, n):
        steps[j::n] = rec.substeps[1][j - 1 :: n - 1]
    dt = params.Ts / n
    rate = np.abs(np.diff(steps, axis=0)) / dt
    torque_rate = np.abs(np.diff(steps @ mixing_matrix(params)[1:3].T, axis=0)) / dt
    return {
        "thrust_shift_up_N": float(max(shift.max(), 0.0)), "thrust_shift_down_N": float(max(-shift.min(), 0.0)),
        "thrust_rate_max_N_s": float(rate.max()), "thrust_rate_p99_N_s": float(np.percentile(rate, 99)),
        "torque_rate_max_Nm_s": float(torque_rate.max()),
        "first_order_shift_N": float(max(taus) * rate.max()),
    }  # fmt: skip


def main() -> dict:
    """Every number of docs/crazyflow.md's tables."""
    out: dict = {"designs": {}, "flights": {}, "lag": {}}
    base = read_config(EXAMPLES / "crazyflie.toml").params
    robust = DisturbanceSpec.from_mapping(ROBUST)
    designs = {}
    for label, dist in (("nominal", None), ("robust", robust)):
        t0 = time.perf_counter()
        d = design_sets(base, cache=False, disturbance=dist)
        designs[label] = d
        out["designs"][label] = {"Z_t_star": int(d.Z.t_star), "Z_rows": int(d.Z.H.shape[0]),
                                 "Z1_t_star": int(d.Z1.t_star), "Z1_rows": int(d.Z1.H.shape[0]),
                                 "seconds": round(time.perf_counter() - t0, 2)}
    cf = make_plant("crazyflow", base).crazyflow_params
    taus = rotor_time_constants(cf, base.hover_thrust)
    out["lag"]["time_constants_s"] = {"up": taus[0], "down": taus[1]}
    for sc in SCENARIOS:
        cfg = read_config(EXAMPLES / f"crazyflie-{sc}.toml")
        rows = {}
        for label, plant, governed in (("nominal", "crazyflow", True), ("ungoverned", "crazyflow", False),
                                       ("robust", "crazyflow", True), ("robust", "nonlinear", True)):
            run = run_scenario(CUSTOM, cfg.params, governed=governed, overrides=cfg.overrides, plant=plant,
                               design=designs[label] if governed else None, with_ungoverned=False)
            summary = run.summary
            rows[f"{label} {plant}"] = {k: summary.get(k) for k in KEYS}
            if plant == "crazyflow" and governed:
                out["lag"][f"{sc} {label}"] = lag_measures(run.result, cfg.params, taus)
        traj = cfg.overrides.trajectory
        s0 = np.zeros(8)
        s0[:2] = np.asarray(traj.flat(0.0).pos) + np.asarray(cfg.overrides.start_offset)
        rows["crazyflow's controller"] = fly_crazyflow_controller(cfg.params, traj, s0, cfg.overrides.duration)
        out["flights"][sc] = rows
    return out


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.parse_args()
    print(json.dumps(main(), indent=1, default=float))
