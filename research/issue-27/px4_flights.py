"""The PX4 cascade's 20 s paper-b and paper-c flights, governed and not, on its three plants.

Run: PYTHONPATH=src python research/issue-27/px4_flights.py [design,nonlinear,rotorpy]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from refgov.flight.plants.px4_rigid import Px4NonlinearPlant, Px4RotorPyPlant
from refgov.flight.px4_flight import fly_px4
from refgov.quadrotor.config import read_config
from refgov.quadrotor.design import design_envelope
from refgov.quadrotor.px4_cascade import px4_loop
from refgov.quadrotor.scenarios import get_scenario

ROOT = Path(__file__).resolve().parents[2]
plants = sys.argv[1].split(",") if len(sys.argv) > 1 else ["design", "nonlinear", "rotorpy"]
for config_name in ("px4.toml", "px4-tuned.toml"):
    config = read_config(ROOT / "examples" / config_name)
    params, gains = config.params, config.controller
    design = design_envelope(params, "full", cache=True, loop=px4_loop(params, gains))
    for plant_name in plants:
        for name in ("paper-b", "paper-c"):
            scenario = get_scenario(name)
            for governed in (design, None):
                plant = {"design": lambda: None, "nonlinear": lambda: Px4NonlinearPlant(params, gains),
                         "rotorpy": lambda: Px4RotorPyPlant(params, gains)}[plant_name]()
                start = time.perf_counter()
                flight = fly_px4(params, gains, scenario.trajectory(), scenario.duration, design=governed,
                                 start_offset=scenario.start_offset, plant=plant)
                s = flight.summary()
                print(f"{config_name} {plant_name} {name} {s['governor']}: violating {s['violating_samples']}"
                      f"/{s['samples']}, excess {s['max_envelope_excess']:.4g} (between {s['max_inner_step_excess']:.4g}),"
                      f" max tilt {s['max_tilt_deg']:.2f} deg, saturated {s['saturated_samples']},"
                      f" min kappa {s['min_kappa']:.3f}, rms error {s['rms_tracking_error_m']:.3f} m,"
                      f" inadmissible {s['inadmissible_samples']}, {time.perf_counter() - start:.1f} s", flush=True)
