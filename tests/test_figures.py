"""What the figures show, read from their artists (limits, markers, legend texts), not pixels."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from refgov.flight.simulation import simulate  # noqa: E402
from refgov.jobs.campaign.figures import worst_margin_figure  # noqa: E402
from refgov.jobs.comparison import flights_table  # noqa: E402
from refgov.jobs.plotting import plot_constraints, plot_path, plot_references  # noqa: E402
from refgov.jobs.sweep.figures import envelope_map  # noqa: E402
from refgov.quadrotor.governor import EnvelopeGovernor  # noqa: E402
from refgov.quadrotor.legs import RestToRestPath  # noqa: E402
from refgov.quadrotor.parameters import QuadrotorParameters  # noqa: E402
from refgov.quadrotor.scenarios import get_scenario  # noqa: E402

P = QuadrotorParameters()


def _legend(ax) -> list[str]:  # noqa: ANN001
    return [t.get_text() for t in ax.get_legend().get_texts()]


@pytest.fixture(scope="module")
def stop_runs(default_design):  # noqa: ANN001, ANN201
    sc = get_scenario("stop")
    kw = {"scenario": "stop"}
    governed = simulate(P, sc.trajectory(), sc.initial_state(P), sc.duration, EnvelopeGovernor(default_design), **kw)
    ungoverned = simulate(P, sc.trajectory(), sc.initial_state(P), sc.duration, None, **kw)
    return governed, ungoverned


def test_the_stop_path_is_scaled_to_the_governed_flight_with_the_failure_marked(stop_runs) -> None:  # noqa: ANN001
    governed, ungoverned = stop_runs
    assert ungoverned.s[:, 0].min() < -20.0  # the fly-away the figure must not scale to
    ax = plot_path(governed, ungoverned).axes[0]
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    xy = governed.s[:, :2]
    assert x0 <= xy[:, 0].min() and xy[:, 0].max() <= x1 and y0 <= xy[:, 1].min() and xy[:, 1].max() <= y1
    assert x1 - x0 < 6.0 and y1 - y0 < 6.0  # the governed flight spans about 3.6 m
    labels = _legend(ax)
    assert any(t.startswith("no governor (clipped: it reaches x = -") for t in labels)
    assert "reference stream fails (t = 8 s)" in labels
    crosses = [ln for ln in ax.get_lines() if ln.get_marker() == "X"]
    assert len(crosses) == 2  # where each drone was when the stream failed
    k = int(np.searchsorted(governed.t, 8.0))
    np.testing.assert_allclose(np.ravel(crosses[0].get_data()), governed.s[k, :2], rtol=0, atol=0)
    np.testing.assert_allclose(np.ravel(crosses[1].get_data()), ungoverned.s[k, :2], rtol=0, atol=0)


def test_a_path_that_fits_is_drawn_whole_and_nothing_marks_a_failure(default_design) -> None:  # noqa: ANN001
    sc = get_scenario("paper-b")
    governed = simulate(P, sc.trajectory(), sc.initial_state(P), 5.0, EnvelopeGovernor(default_design))
    ungoverned = simulate(P, sc.trajectory(), sc.initial_state(P), 5.0, None)
    ax = plot_path(governed, ungoverned).axes[0]
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    u = ungoverned.s[:, :2]
    assert x0 <= u[:, 0].min() and u[:, 0].max() <= x1 and y0 <= u[:, 1].min() and u[:, 1].max() <= y1
    assert "no governor" in _legend(ax)
    assert not [ln for ln in ax.get_lines() if ln.get_marker() in ("X", "s")]


def test_the_path_figure_marks_the_waypoints(default_design) -> None:  # noqa: ANN001
    corners = [[0, 0], [4, 0], [4, 4], [0, 4], [0, 0]]
    path = RestToRestPath.from_limits(corners, 2.0, 2.0)
    run = simulate(P, path, np.zeros(8), 2.0, EnvelopeGovernor(default_design))
    ax = plot_path(run).axes[0]
    marks = [ln for ln in ax.get_lines() if ln.get_label() == "waypoints"]
    assert len(marks) == 1 and marks[0].get_marker() == "s"
    np.testing.assert_array_equal(np.column_stack(marks[0].get_data()), corners)


def test_reference_legends_are_words(default_design) -> None:  # noqa: ANN001
    sc = get_scenario("paper-b")
    run = simulate(P, sc.trajectory(), sc.initial_state(P), 1.0, EnvelopeGovernor(default_design))
    fig = plot_references(run)
    texts = [t for ax in fig.axes if ax.get_legend() for t in _legend(ax)]
    assert texts.count("nominal reference") == 2 and texts.count("governed reference") == 2
    assert not [t for t in texts if "r2/k1" in t or "r1/k1" in t]
    bare = simulate(P, sc.trajectory(), sc.initial_state(P), 1.0, None)
    assert "applied reference" in _legend(plot_references(bare).axes[2])


def test_the_constraints_figure_draws_the_tilt_against_its_limit(tmp_path, cache_dir) -> None:  # noqa: ANN001
    from refgov.quadrotor.design import design_envelope
    from refgov.quadrotor.thrust import tilt_angle

    sc = get_scenario("paper-b")
    plain = simulate(P, sc.trajectory(), sc.initial_state(P), 0.5, None)
    assert len([ax for ax in plot_constraints(plain).axes if ax.get_visible()]) == 6
    p = P.replace(tilt_max_deg=25.0)
    run = simulate(p, sc.trajectory(), sc.initial_state(p), 1.0,
                   EnvelopeGovernor(design_envelope(p, cache=cache_dir)))
    ax = plot_constraints(run).axes[6]
    assert ax.get_visible() and ax.get_ylabel().startswith("tilt")
    limit = [ln for ln in ax.get_lines() if ln.get_linestyle() == "--"]
    assert len(limit) == 1 and limit[0].get_ydata()[0] == pytest.approx(25.0, rel=1e-12)
    np.testing.assert_allclose(ax.get_lines()[0].get_ydata(), np.degrees(tilt_angle(run.s[:, 3], run.s[:, 6])),
                               rtol=1e-12, atol=0)


def _sweep_row(R: float, w: float) -> dict:
    return {"radius_m": R, "rate_rad_s": w, "gov_rms_tracking_error_final_window_m": 0.01 * R * w,
            "gov_speed_ratio": 1.0, "ungov_violations": int(w > 1.2), "gov_tracked": 1.0,
            "mass_kg": 0.61, "d_x_per_s": 0.544, "d_y_per_s": 0.236, "offset_x_m": 0.0, "offset_y_m": 0.0}


def test_the_envelope_map_colours_only_the_cells_flown() -> None:
    radii, rates = (1.0, 1.8, 2.5), np.round(np.arange(0.5, 2.01, 0.25), 6)
    fig = envelope_map([_sweep_row(R, w) for R in radii for w in rates], P)
    ax = fig.axes[0]
    mesh = ax.collections[0]
    coords = mesh.get_coordinates()  # (ny + 1, nx + 1, 2)
    values = mesh.get_array()
    shown = ~np.ma.getmaskarray(values).reshape(coords.shape[0] - 1, coords.shape[1] - 1)
    y_lo, y_hi = coords[:-1, 0, 1], coords[1:, 0, 1]
    for i in np.flatnonzero(shown.any(axis=1)):  # each coloured band holds one radius flown
        inside = [R for R in radii if y_lo[i] <= R <= y_hi[i]]
        assert len(inside) == 1 and y_hi[i] - y_lo[i] <= 0.2 * (2.5 - 1.0) + 1e-12
    assert shown.any(axis=1).sum() == 3
    for y in (1.4, 2.15, 0.7, 2.8):  # between and beyond the radii: blank (the old bands' edges)
        rows = (y_lo <= y) & (y <= y_hi)
        assert not shown[rows].any(), y
    # the dense rate axis: its cells touch (each column of the band is coloured)
    x_lo, x_hi = coords[0, :-1, 0], coords[0, 1:, 0]
    coloured = shown[np.flatnonzero(shown.any(axis=1))[0]]
    assert np.all(x_hi[~coloured] - x_lo[~coloured] <= 1e-12)  # the gap columns are zero wide


def _campaign_row(design: str, wind: str, margin: float, violations: int) -> dict:
    return {"refused": 0.0, "error": "", "plant": "design", "design": design, "wind_kind": wind,
            "worst_thrust_margin_N": margin, "worst_angle_margin_deg": margin, "violations": violations}


def test_campaign_histograms_split_still_air_from_wind() -> None:
    rows = ([_campaign_row("nominal", "none", 0.2 + 0.01 * i, 0) for i in range(6)]
            + [_campaign_row("nominal", "constant", -0.1 + 0.01 * i, 3) for i in range(4)])
    fig = worst_margin_figure(rows)
    titles = [ax.get_title() for ax in fig.axes]
    assert titles[0].startswith("still air:") and titles[2].startswith("in wind:")
    assert _legend(fig.axes[0]) == ["design / nominal (6 flights, 0 with violations)"]
    assert _legend(fig.axes[2]) == ["design / nominal (4 flights, 4 with violations)"]
    still_only = worst_margin_figure(rows[:6])
    assert len(still_only.axes) == 2 and still_only.axes[0].get_title().startswith("still air:")


def test_the_flights_table_notes_steps_longer_than_the_period() -> None:
    base = {"plant": "design", "scenario": "paper-c", "violations": 0, "rms_tracking_error_m": 0.1,
            "final_mean_radius_m": 1.2, "governor_active_fraction": 1.0, "step_us_median": 20.0,
            "step_us_p99": 90.0, "max_tilt_deg": 34.8, "saturated_samples": 0, "period_us": 10_000.0}
    slow = {**base, "name": "rg", "step_us_max": 14_400.0}
    fast = {**base, "name": "cg", "step_us_max": 9_999.0}
    text = flights_table([slow, fast], "design")
    assert "14400 (!)" in text and "9999 (!)" not in text
    notes = [line for line in text.splitlines() if line.startswith("(!)")]
    assert notes == ["(!) paper-c, rg: the worst step, 14.4 ms, is longer than the 10 ms sample "
                     "period (wall clock on this machine, its preemptions included; a flight "
                     "controller must meet the period on every step)."]
