"""The demo report's sentence for each scenario fits its path: circles, other paths, a stop."""

from __future__ import annotations

import pytest

from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.jobs.report import scenario_section, scenario_sentence
from refgov.jobs.runs import ScenarioRun, run_scenario

PARAMS = QuadrotorParameters()


@pytest.fixture(scope="module")
def pairs(default_design):  # noqa: ANN001, ANN201
    """(governed, ungoverned) ScenarioRuns, as run_demo builds them."""
    out = {}
    for name in ("paper-a", "lemniscate", "stop"):
        governed = run_scenario(name, PARAMS, design=default_design)
        free = governed.ungoverned
        out[name] = (governed, ScenarioRun(governed.scenario, free, None, None, free.summary_metrics()))
    return out


def test_a_circle_gets_its_radius_and_rate(pairs) -> None:  # noqa: ANN001
    governed, ungoverned = pairs["paper-a"]
    g = governed.summary
    text = scenario_sentence("paper-a", governed, ungoverned)
    assert text.startswith("the governor never activates;")
    assert f"mean radius of {g['final_mean_radius_m']:.3f} m at {g['final_angular_rate_rad_s']:.3f} rad/s" in text
    assert "rest" not in text and "fails" not in text


def test_another_path_gets_its_tracking_error_and_no_radius(pairs) -> None:  # noqa: ANN001
    governed, ungoverned = pairs["lemniscate"]
    g, u = governed.summary, ungoverned.summary
    text = scenario_sentence("lemniscate", governed, ungoverned)
    assert "radius" not in text and "rad/s" not in text and "rest" not in text
    assert (f"rms tracking error over the last 5 s: {g['rms_tracking_error_last_5s_m']:.3f} m governed, "
            f"{u['rms_tracking_error_last_5s_m']:.3f} m without governor") in text
    assert f"without governor: {u['violations']} " in text and u["violations"] > 0


def test_the_stop_gets_its_stop_time_and_distance(pairs) -> None:  # noqa: ANN001
    governed, ungoverned = pairs["stop"]
    g, u = governed.summary, ungoverned.summary
    text = scenario_sentence("stop", governed, ungoverned)
    assert "the reference stream fails at t = 8.00 s" in text
    assert (f"the governed drone comes to rest (below 0.05 m/s) {g['stop_time_s']:.2f} s later, "
            f"after {g['stop_distance_m']:.2f} m") in text
    assert u["stop_time_s"] is None
    assert (f"without governor the drone does not come to rest (mean speed "
            f"{u['final_mean_speed_mps']:.2f} m/s over the last 5 s)") in text
    assert "radius" not in text and "governed: 0 violating samples" in text


@pytest.mark.parametrize("name", ["paper-a", "lemniscate", "stop"])
def test_each_section_puts_the_scenario_beside_its_ungoverned_twin(pairs, name: str) -> None:  # noqa: ANN001
    governed, ungoverned = pairs[name]
    section = scenario_section(name, governed, ungoverned)
    assert section.startswith(f"## {name}\n")
    assert f"**Measured:** {scenario_sentence(name, governed, ungoverned)}" in section
    assert "| | no governor | governed |" in section
    assert f"| samples violating the envelope | {ungoverned.summary['violations']} | 0 |" in section
