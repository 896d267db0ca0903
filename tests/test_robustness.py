"""The robustness study: physics in wind, wind recipes, tables, random flights, the command."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from refgov.jobs import robustness as rb
from refgov.cli import main
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.jobs.sweep.physics import feasible_rate, required_tilt

PARAMS = QuadrotorParameters()


def test_feasible_rate_in_wind_solves_the_tilt_balance() -> None:
    """In still air it is the sweep's boundary; in a steady wind the rate at which the circle's
    tilt amplitude plus the wind's constant tilt ``d w / g`` reaches the limit (rtol 1e-9)."""
    assert rb.feasible_rate_in_wind(1.8, PARAMS, 0.0) == pytest.approx(feasible_rate(1.8, PARAMS), rel=1e-12)
    previous = math.inf
    for w in (0.5, 1.0, 2.0, 3.0):
        rate = rb.feasible_rate_in_wind(1.8, PARAMS, w)
        pitch, roll = required_tilt(1.8, rate, PARAMS)
        used = max(float(pitch) + PARAMS.d_x * w / PARAMS.g, float(roll) + PARAMS.d_y * w / PARAMS.g)
        assert used == pytest.approx(PARAMS.theta_max, rel=1e-9)
        assert rate < previous
        previous = rate
    assert rb.feasible_rate_in_wind(1.8, PARAMS, 1e3) == 0.0


@pytest.mark.parametrize("kind", rb.WIND_KINDS)
def test_study_winds_stay_within_their_strength(kind: str) -> None:
    recipe = rb.study_wind(kind, 1.5, seed=4)
    assert recipe.kind == kind and recipe.strength == 1.5
    wind = recipe.build(20.0, PARAMS.Ts)
    t = np.arange(0.0, 20.0, PARAMS.Ts / 3)
    w = np.array([wind.velocity(float(x)) for x in t])
    assert np.max(np.abs(w)) <= 1.5 + 1e-12
    assert np.max(np.abs(w)) >= (1.5 if kind in ("constant", "sine") else 0.3) - 1e-9
    assert rb.study_wind(kind, 0.0).build(20.0, PARAMS.Ts) is None


def test_wind_table_robust_holds_where_nominal_breaks(default_design, cache_dir) -> None:  # noqa: ANN001
    cases = rb.study_cases(PARAMS, ("design",))
    rows = rb.wind_table(cases, ["paper-c"], ("constant",), (0.0, 2.0), workers=1, cache=cache_dir)
    by = {(r["design"], r["strength_mps"]): r for r in rows}
    assert set(by) == {("nominal", 0.0), ("nominal", 2.0), ("robust", 0.0), ("robust", 2.0)}
    assert by[("robust", 2.0)]["violations"] == 0 and by[("robust", 2.0)]["inadmissible_steps"] == 0
    assert by[("robust", 2.0)]["max_excess"] < 0.0
    assert by[("nominal", 2.0)]["violations"] > 0
    assert by[("nominal", 0.0)]["kind"] == "none" and by[("robust", 2.0)]["kind"] == "constant"
    text = rb.wind_markdown(rows)
    assert "| design | robust | 2 |" in text


def test_random_flights_are_seeded_and_kept_in_the_envelope(cache_dir) -> None:  # noqa: ANN001
    case = rb.study_cases(PARAMS, ("design",))[1]
    assert case.label == "robust"
    rows = rb.random_flights(case, 3, seed=11, workers=1, cache=cache_dir)
    again = rb.random_flights(case, 3, seed=11, workers=1, cache=cache_dir)
    keys = ("trajectory", "radius_m", "rate_rad_s", "offset_m", "velocity_mps", "wind_kind")
    assert [[r[k] for k in keys] for r in rows] == [[r[k] for k in keys] for r in again]
    for r in rows:
        assert r["flown"]
        assert r["violations"] == 0 and r["inadmissible_steps"] == 0
        assert r["max_wind_mps"] <= 2.0 + 1e-12
        assert max(abs(x) for x in r["offset_m"]) <= 1.0


def test_robust_command_refuses_unknown_plants(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["robust", "--plants", "design,windtunnel", "--flights", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "windtunnel" in err[0]


@pytest.mark.slow
def test_robust_command_writes_the_study(tmp_path: Path, cache_dir: Path) -> None:  # noqa: ARG001
    out = tmp_path / "robust"
    assert main(["robust", "--plants", "design", "--flights", "2", "--no-price", "--quick",
                 "--out", str(out), "--json"]) == 0
    for name in ("robust.md", "wind_table.csv", "random_flights.csv", "summary.json",
                 "figures/robust_violations.png"):
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    within = summary["wind_table"]["robust_within_bound"]
    assert within["flights"] > 0 and within["violations"] == 0
    assert summary["wind_table"]["nominal_with_wind"]["violations"] > 0
    assert summary["random_flights"]["robust on design"]["violations"] == 0
