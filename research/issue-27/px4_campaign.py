"""500 seeded flights of the PX4 cascade on its design plant, governed by its nominal sets.

The campaign machinery (refgov.jobs.campaign) flies the paper's controller only (its flights are
refgov.flight.simulation runs over the 8-state plant); this script draws the same kind of
flights for the cascade and flies them with refgov.flight.px4_flight.fly_px4:
circles of radius U(0.5, 3) m and rate U(0.5, 3) rad/s, a random phase, a start offset
U(-2, 2) m per axis, at rest, 10 s each; examples/px4-tuned.toml (PX4's defaults, MPC_XY_P 1.5,
MPC_XY_VEL_P_ACC 3.0, MPC_TILTMAX_AIR 25 deg, Ts 0.05 s), full lifting.

Run: PYTHONPATH=src python research/issue-27/px4_campaign.py [FLIGHTS] [SEED] [CONFIG]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from refgov.flight.px4_flight import fly_px4
from refgov.quadrotor.config import read_config
from refgov.quadrotor.design import design_envelope
from refgov.quadrotor.px4_cascade import px4_loop
from refgov.quadrotor.trajectories import Circle

ROOT = Path(__file__).resolve().parents[2]
flights = int(sys.argv[1]) if len(sys.argv) > 1 else 500
seed = int(sys.argv[2]) if len(sys.argv) > 2 else 27
config = read_config(Path(sys.argv[3]) if len(sys.argv) > 3 else ROOT / "examples" / "px4-tuned.toml")
params, gains = config.params, config.controller
design = design_envelope(params, "full", cache=True, loop=px4_loop(params, gains))
rng = np.random.default_rng(seed)
rows = []
start = time.perf_counter()
for i in range(flights):
    radius, rate, phase = rng.uniform(0.5, 3.0), rng.uniform(0.5, 3.0), rng.uniform(0, 2 * np.pi)
    offset = tuple(rng.uniform(-2.0, 2.0, size=2))
    traj = Circle(radius, rate, phase=phase)
    governed = fly_px4(params, gains, traj, 10.0, design=design, start_offset=offset)
    free = fly_px4(params, gains, traj, 10.0, start_offset=offset)
    rows.append((governed.violating_samples, governed.inadmissible, governed.summary()["max_envelope_excess"],
                 free.violating_samples, free.summary()["max_envelope_excess"],
                 governed.summary()["max_inner_step_excess"]))
rows = np.array(rows)
print(f"{flights} flights (seed {seed}), {time.perf_counter() - start:.0f} s")
print(f"governed: {int(rows[:, 0].sum())} violating samples in {int((rows[:, 0] > 0).sum())} flights, "
      f"{int(rows[:, 1].sum())} inadmissible samples, largest excess {rows[:, 2].max():.4g} at the "
      f"samples, {rows[:, 5].max():.4g} between them (10 points per interval; "
      f"{int((rows[:, 5] > 0).sum())} flights with an excess between samples)")
print(f"ungoverned: {int(rows[:, 3].sum())} violating samples in {int((rows[:, 3] > 0).sum())} flights, "
      f"largest excess {rows[:, 4].max():.4g}")
