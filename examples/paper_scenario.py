"""The library behind `refgov simulate`: design the sets, fly paper-c governed, save a figure.

Run: python examples/paper_scenario.py [OUT_DIR]
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import refgov
from refgov.jobs.plotting import plot_path
from refgov.io.results import save_figure

params = refgov.QuadrotorParameters(T_max=4.5, theta_max=0.436, phi_max=0.436)
design = refgov.design_envelope(params, cache=True)  # cached on disk (~/.cache/refgov) after the first call
run = refgov.run_scenario("paper-c", params, design=design)
s = run.summary
print(f"paper-c governed: {s['violations']} violations, governor active "
      f"{100 * s['governor_active_fraction']:.0f}% of the time, final radius "
      f"{s['final_mean_radius_m']:.2f} m at {s['final_angular_rate_rad_s']:.2f} rad/s")
out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp())
out.mkdir(parents=True, exist_ok=True)
print("figure:", save_figure(plot_path(run.result, run.ungoverned), out / "paper-c-path.png"))
