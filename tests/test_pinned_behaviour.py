"""Refactors change no behaviour: fixed flights against values stored before the consolidation.

``tests/data/pinned_before_consolidation.json`` was written by
``tests/data/make_pinned_before_consolidation.py`` on the commit before the consolidation (one
source per equation, one plant interface, one metrics module). The same flights, flown by the
code as it is now, must give the same summaries: to 1e-12 on the design plant (the exact linear
loop), and to what an adaptive ODE solver can promise on the nonlinear plant and RotorPy, whose
step-size control makes their results depend on rounding at the level of their tolerances.
Timings are left out, and so are the sweep fields whose meaning the consolidation changed on
purpose (one name, one meaning: ``refgov.flight.metrics``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from refgov.quadrotor.design import design_envelope
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.jobs.runs import run_scenario
from refgov.jobs.sweep.flight import fly_point
from refgov.jobs.sweep.spec import SweepSpec
from refgov.jobs.validation import flight_row, fly

PINNED = json.loads((Path(__file__).parent / "data" / "pinned_before_consolidation.json").read_text())
TIMING = {"wall_seconds", "rg_step_us_median"}
#: Design plant: the exact linear loop.
DESIGN_RTOL = 1e-12
#: ... and, for governed flights, an absolute allowance: their first reference is an SLSQP answer
#: (the start-up), the same optimum to ~1e-11 whichever path the solver takes (the screened,
#: certified start-up of ``refgov.core.governors._start`` moved it by 4e-11), which moves values
#: near zero (a violation of 1e-15, an inter-sample excess of 1e-5) by ~1e-14.
GOVERNED_ATOL = 1e-12
#: Plants integrated by an adaptive solver (solve_ivp rtol 1e-8): a last-bit change of the
#: right-hand side can move its accepted steps (measured: 2e-12 relative on one summary value).
ODE_RTOL, ODE_ATOL = 1e-9, 1e-12
#: Sweep columns renamed or redefined by the consolidation (refgov.flight.metrics): not compared.
SWEEP_CHANGED = {"max_tilt_rad", "max_violation", "intersample_max_violation"}


#: Keys renamed since (issue 24: numbers named by what they measure): old name -> new name. The
#: old ``rms_tracking_error_m`` was the last 5 s; ``max_violation`` (N or rad) is now the larger
#: of ``max_thrust_violation_N`` and ``max_angle_violation_deg`` in rad (checked in
#: tests/test_simulation.py); ``final_mean_radius_m`` is null off a circle.
RENAMED = {"rms_tracking_error_m": "rms_tracking_error_last_5s_m",
           "gov_rms_tracking_error_m": "gov_rms_tracking_error_final_window_m",
           "ungov_rms_tracking_error_m": "ungov_rms_tracking_error_final_window_m"}
DROPPED = {"max_violation", "gov_max_violation", "ungov_max_violation"}


def _compare(now: dict, before: dict, rtol: float, atol: float, where: str) -> None:
    for key, value in before.items():
        if key in TIMING or key in DROPPED:
            continue
        if key == "final_mean_radius_m" and now.get(key, 0.0) is None:  # not a circle
            continue
        key = RENAMED.get(key, key) if RENAMED.get(key) in now else key
        assert key in now, f"{where}: {key} missing"
        if isinstance(value, (int, float)) and not isinstance(value, bool) and value is not None:
            assert now[key] == pytest.approx(value, rel=rtol, abs=atol), f"{where}: {key}"
        else:
            assert now[key] == value, f"{where}: {key}"


@pytest.fixture(scope="module")
def design():
    return design_envelope(QuadrotorParameters(), "full", cache=False)


@pytest.mark.parametrize("lifting", ["full", "minimal"])
def test_sets_unchanged(lifting: str) -> None:
    d = design_envelope(QuadrotorParameters(), lifting, cache=False)
    before = PINNED["sets"][lifting]
    assert (d.Z1.rows, d.Z.rows, d.Z1.t_star, d.Z.t_star) == (
        before["Z1_rows"], before["Z_rows"], before["Z1_t_star"], before["Z_t_star"])
    assert float(np.abs(d.Z.H).sum()) == pytest.approx(before["Z_H_sum"], rel=1e-12)
    assert float(d.Z.h.sum()) == pytest.approx(before["Z_h_sum"], rel=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("key", sorted(PINNED["summaries"]))
def test_design_plant_summaries_unchanged(key: str, design) -> None:
    scenario, gov, kappa = key.split("|")
    governed = gov == "rg"
    run = run_scenario(scenario, QuadrotorParameters(), governed=governed, kappa_method=kappa,
                       design=design if governed else None, with_ungoverned=False)
    _compare(run.summary, PINNED["summaries"][key], DESIGN_RTOL, GOVERNED_ATOL if governed else 0.0, key)


@pytest.mark.parametrize("key", sorted(PINNED["rows"]))
def test_plant_rows_unchanged(key: str, design) -> None:
    scenario, plant, gov, duration = key.split("|")
    result, _ = fly(QuadrotorParameters(), scenario, plant,
                    design=design if gov == "rg" else None, duration=float(duration))
    _compare(flight_row(result), PINNED["rows"][key], ODE_RTOL, ODE_ATOL, key)


def test_sweep_rows_unchanged(design) -> None:
    spec = SweepSpec(radius=(1.8,), rate=(1.0, 2.0), duration_s=6.0)
    for point in spec.points(QuadrotorParameters()):
        before = PINNED["sweep"][point.id] if point.id in PINNED["sweep"] else None
        row = fly_point(point, design)
        if before is None:  # the point's id includes SWEEP_VERSION: match by the point's values
            before = next(v for v in PINNED["sweep"].values()
                          if v["rate_rad_s"] == row["rate_rad_s"] and v["radius_m"] == row["radius_m"])
        kept = {k: v for k, v in before.items()
                if k != "id" and k.split("_", 1)[-1] not in SWEEP_CHANGED}
        _compare(row, kept, DESIGN_RTOL, 0.0, point.id)
