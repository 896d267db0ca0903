"""3-D references: the helix and climb schedules, 3-D waypoints and samples, the vertical
acceleration limits, the bad inputs, and the rigid-body plants following the altitude."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from refgov.base.errors import ConfigError
from refgov.cli import main
from refgov.flight.plants import make_plant
from refgov.flight.simulation import simulate
from refgov.io.results import GOVERNED_VERTICAL_COLUMNS, SUMMARY_KEYS, TIMESERIES_COLUMNS, VERTICAL_COLUMNS, read_csv
from refgov.jobs.runs import run_scenario, write_run
from refgov.quadrotor.config import ScenarioOverrides
from refgov.quadrotor.flat_output import is_spatial
from refgov.quadrotor.legs import PEAK_SPEED_FACTOR, RestToRestPath
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.paths import MinimumSnapPath, SplinePath
from refgov.quadrotor.trajectories import Circle, FailingReference
from refgov.quadrotor.trajectory_config import read_samples, trajectory_from_mapping
from refgov.quadrotor.vertical import (
    ClimbSchedule,
    WithAltitude,
    check_vertical,
    helix,
    vertical_acceleration_limits,
)

P = QuadrotorParameters()


def _finite_differences(values: np.ndarray, h: float) -> np.ndarray:
    """Central differences of samples spaced ``h`` apart (the interior points)."""
    return (values[2:] - values[:-2]) / (2.0 * h)


def _check_derivatives(vertical, t: np.ndarray, h: float = 1e-4) -> None:  # noqa: ANN001
    """Each derivative of ``z_c`` against the central difference of the one below it."""
    for tk in t:
        grid = tk + h * np.array([-1.0, 0.0, 1.0])
        v = vertical(grid).as_array()  # (5, 3)
        for k in range(4):
            fd = _finite_differences(v[k], h)[0]
            scale = max(1.0, abs(v[k + 1][1]))
            np.testing.assert_allclose(fd, v[k + 1][1], rtol=1e-5, atol=2e-5 * scale,
                                       err_msg=f"derivative {k + 1} at t = {tk}")


# ---------------------------------------------------------------------- the references
def test_climb_schedule_derivatives_match_finite_differences() -> None:
    sched = ClimbSchedule(1.5, (0.5, 4.0), (2.0, -1.0), 1.5)
    # inside both changes and between them, away from the ends where d2..d4 are one-sided
    _check_derivatives(sched.vertical, np.array([0.9, 1.3, 1.7, 2.5, 4.2, 4.8, 5.3, 7.0]))
    # the altitude is the integral of the climb rate: 1.5 + 2 (t - 0.5 - 0.75) past the first change
    z = sched.vertical(np.array([3.0, 10.0])).pos
    np.testing.assert_allclose(z[0], 1.5 + 2.0 * (3.0 - 0.5 - 0.75), rtol=0, atol=1e-12)
    np.testing.assert_allclose(z[1], z[0] + 2.0 * (4.0 - 3.0) + (2.0 + -1.0) / 2 * 1.5 + -1.0 * (10.0 - 5.5),
                               rtol=0, atol=1e-12)


def test_helix_is_the_circle_with_a_climb_and_its_derivatives_are_exact() -> None:
    h = helix(1.8, 1.5, 1.0, center=(0.5, -0.5), z0=2.0, phase=0.3, ramp_duration=2.0)
    assert is_spatial(h)
    t = np.linspace(2.5, 9.0, 7)  # past the ramp: the circle itself
    np.testing.assert_allclose(h.flat(t).as_array(), Circle(1.8, 1.5, (0.5, -0.5), 0.3 + 1.5 * 1.0).flat(t - 2.0).as_array(),
                               rtol=0, atol=1e-9)
    np.testing.assert_allclose(h.vertical(t).d1, 1.0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(h.vertical(t).pos, 2.0 + 1.0 * (t - 1.0), rtol=0, atol=1e-12)
    _check_derivatives(h.vertical, np.array([0.3, 0.8, 1.2, 1.9]))
    steady = helix(1.8, 1.5, -0.7)  # no ramp: a constant descent from t = 0
    np.testing.assert_allclose(steady.vertical(np.array([0.0, 3.0])).pos, [0.0, -2.1], rtol=0, atol=1e-12)
    assert not is_spatial(Circle(1.8, 1.5))


def test_peak_acceleration_of_a_change_is_exact() -> None:
    sched = ClimbSchedule(0.0, (1.0,), (3.0,), 2.0)
    (lo, _), (hi, t_hi) = sched.acceleration_range()
    a = sched.vertical(np.linspace(1.0, 3.0, 20001)).d2
    np.testing.assert_allclose(hi, a.max(), rtol=1e-9, atol=0)
    np.testing.assert_allclose(hi, PEAK_SPEED_FACTOR * 3.0 / 2.0, rtol=1e-15, atol=0)
    assert lo == 0.0 and t_hi == 2.0


def test_spatial_waypoints_keep_the_planar_path_and_add_z() -> None:
    planar = [[0, 0], [2, 0], [2, 2], [0, 3]]
    spatial = [[0, 0, 0], [2, 0, 1], [2, 2, 3], [0, 3, 1]]
    times = [0.0, 2.0, 4.0, 7.0]
    t = np.linspace(-0.5, 7.5, 161)
    a, b = MinimumSnapPath(planar, times), MinimumSnapPath(spatial, times)
    assert not is_spatial(a) and is_spatial(b) and b.dimension == 3
    np.testing.assert_allclose(b.flat(t).as_array(), a.flat(t).as_array(), rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.vertical(np.array(times)).pos, [0, 1, 3, 1], rtol=0, atol=1e-9)
    _check_derivatives(b.vertical, np.array([0.7, 2.9, 5.1]), h=1e-4)
    legs = RestToRestPath.from_limits(spatial, 2.0, 3.0)
    _check_derivatives(legs.vertical, np.array([0.4, 1.1]), h=1e-4)
    # in space the speed stays within the cruise speed
    tt = np.linspace(0.0, legs.end_time, 4001)
    speed = np.sqrt(np.sum(legs.flat(tt).d1 ** 2, axis=-1) + legs.vertical(tt).d1 ** 2)
    assert speed.max() <= 2.0 * (1 + 1e-9)
    with pytest.raises(ConfigError, match="planar"):
        a.vertical(0.0)


def test_failing_reference_fails_the_altitude_too_and_the_engine_holds_it() -> None:
    tr = FailingReference(helix(1.8, 1.0, 1.0, ramp_duration=1.0), 1.0)
    assert is_spatial(tr)
    assert np.isnan(tr.vertical(np.array([1.0, 2.0])).pos).all()
    s0 = np.zeros(8)
    s0[:2] = tr.flat(0.0).pos
    r = simulate(P, tr, s0, 1.5, plant=make_plant("nonlinear", P))
    k = int(round(1.0 / P.Ts))
    np.testing.assert_array_equal(r.vertical[k:, 0], r.vertical[k - 1, 0])
    np.testing.assert_array_equal(r.vertical[k:, 1:], 0.0)


# ---------------------------------------------------------------------- the limits
def test_the_limits_are_what_the_rigid_body_gets_from_its_rotors() -> None:
    a_down, a_up = vertical_acceleration_limits(P)
    plant = make_plant("nonlinear", P)
    level = np.zeros(12)
    np.testing.assert_allclose(plant.rhs(level, np.full(4, P.T_max))[5], a_up, rtol=1e-12, atol=0)
    np.testing.assert_allclose(plant.rhs(level, np.zeros(4))[5], a_down, rtol=1e-12, atol=0)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_a_climb_or_descent_just_past_the_limit_is_refused(sign: float) -> None:
    a_down, a_up = vertical_acceleration_limits(P)
    bound = a_up if sign > 0 else -a_down
    ramp = 1.0
    for factor, refused in ((0.99, False), (1.01, True)):
        rate = sign * factor * bound * ramp / PEAK_SPEED_FACTOR
        tr = WithAltitude(Circle(1.0, 1.0), ClimbSchedule(0.0, (0.5,), (rate,), ramp))
        if refused:
            with pytest.raises(ConfigError, match="T_max can lift" if sign > 0 else "thrust floor") as info:
                check_vertical(P, tr, 5.0)
            assert f"{rate:g}" in str(info.value) and "\n" not in str(info.value)
        else:
            check_vertical(P, tr, 5.0)
    # a change after the flight's end is not flown, so not refused
    check_vertical(P, WithAltitude(Circle(1.0, 1.0), ClimbSchedule(0.0, (9.0,), (sign * 100.0,), 0.5)), 5.0)


def test_sampled_paths_are_checked_too() -> None:
    a_down, a_up = vertical_acceleration_limits(P)
    pts = [[0, 0, 0], [0, 0, 2]]
    check_vertical(P, RestToRestPath.from_limits(pts, 50.0, 0.95 * -a_down), 10.0)
    with pytest.raises(ConfigError, match="thrust floor"):  # decelerating at the top of the step
        check_vertical(P, RestToRestPath.from_limits(pts, 50.0, 1.1 * -a_down), 10.0)


# ---------------------------------------------------------------------- config and CSV
def test_the_helix_kind_and_3d_waypoints(tmp_path: Path) -> None:
    h = trajectory_from_mapping({"kind": "helix", "radius": 1.8, "rate": 1.5, "climb_rate_mps": 1.0,
                                 "z0": 2.0, "ramp_duration": 2.0})
    t = np.linspace(0.0, 5.0, 51)
    ref = helix(1.8, 1.5, 1.0, z0=2.0, ramp_duration=2.0)
    np.testing.assert_array_equal(h.vertical(t).as_array(), ref.vertical(t).as_array())
    np.testing.assert_array_equal(h.flat(t).as_array(), ref.flat(t).as_array())
    w = trajectory_from_mapping({"kind": "waypoints", "points": [[0, 0, 0], [1, 0, 1], [1, 1, 2]],
                                 "cruise_speed_mps": 1.0, "stop_at_waypoints": True})
    assert is_spatial(w)
    with pytest.raises(ConfigError, match=r"'trajectory.points\[2\]'.*3 coordinates.*has 2"):
        trajectory_from_mapping({"kind": "waypoints", "points": [[0, 0], [1, 0], [1, 1, 2]], "speed": 1.0})
    with pytest.raises(ConfigError, match="trajectory.climb_rate_mps"):
        trajectory_from_mapping({"kind": "helix", "radius": 1.8, "rate": 1.5, "climb_rate_mps": "up"})


def _write_xyz(path: Path, n: int = 30, bad: str | None = None) -> np.ndarray:
    t = np.linspace(0.0, 6.0, n)
    xyz = np.c_[np.cos(0.4 * t), np.sin(0.4 * t), 0.5 * t]
    lines = ["t, x, y, z"] + [",".join(repr(float(v)) for v in (a, *row)) for a, row in zip(t, xyz)]
    if bad == "short":
        lines[7] = ",".join(lines[7].split(",")[:3])
    elif bad == "nan":
        lines[7] = ",".join(lines[7].split(",")[:3] + ["nan"])
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return np.c_[t, xyz]


def test_samples_with_a_z_column(tmp_path: Path) -> None:
    data = _write_xyz(tmp_path / "s.csv")
    t, xyz = read_samples(tmp_path / "s.csv")
    np.testing.assert_array_equal(xyz, data[:, 1:])
    path = trajectory_from_mapping({"kind": "samples", "file": "s.csv", "hold": "rest"}, tmp_path)
    assert isinstance(path, SplinePath) and is_spatial(path)
    np.testing.assert_allclose(path.vertical(t).pos, data[:, 3], rtol=0, atol=1e-12)
    _check_derivatives(path.vertical, np.array([1.3, 3.7]), h=1e-4)
    _write_xyz(tmp_path / "short.csv", bad="short")
    with pytest.raises(ConfigError, match="line 8: expected 4 columns"):
        read_samples(tmp_path / "short.csv")
    _write_xyz(tmp_path / "nan.csv", bad="nan")
    with pytest.raises(ConfigError, match="line 8: the values must be finite"):
        read_samples(tmp_path / "nan.csv")


# ---------------------------------------------------------------------- the command line
BAD_CONFIGS = {
    "mixed waypoints": ('[trajectory]\nkind = "waypoints"\npoints = [[0, 0, 0], [1, 0]]\nspeed = 1.0\n',
                        "trajectory.points[1]"),
    "z column short": ('[trajectory]\nkind = "samples"\nfile = "short.csv"\n', "expected 4 columns"),
    "z column nan": ('[trajectory]\nkind = "samples"\nfile = "nan.csv"\n', "must be finite"),
    "climb too hard": ('[trajectory]\nkind = "helix"\nradius = 1.8\nrate = 1.0\nclimb_rate_mps = 20\n'
                       'ramp_duration = 2.0\n', "a_z = 24.6"),
    "descent too hard": ('[trajectory]\nkind = "helix"\nradius = 1.8\nrate = 1.0\nclimb_rate_mps = -12\n'
                         'ramp_duration = 2.0\n', "a_z = -14.77"),
}


@pytest.mark.parametrize("case", list(BAD_CONFIGS))
def test_the_command_line_refuses_bad_3d_input_in_one_line(case: str, tmp_path: Path,
                                                           capsys: pytest.CaptureFixture[str]) -> None:
    text, needle = BAD_CONFIGS[case]
    _write_xyz(tmp_path / "short.csv", bad="short")
    _write_xyz(tmp_path / "nan.csv", bad="nan")
    config = tmp_path / "c.toml"
    config.write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    assert main(["simulate", "custom", "--config", str(config), "--plant", "nonlinear", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err
    assert not out.exists()


def test_a_3d_reference_on_the_planar_design_plant_is_refused() -> None:
    # (the command line flies it on the 3-D design plant: tests/test_three_dimensions_design.py)
    tr = helix(1.8, 1.5, 1.0)
    with pytest.raises(ConfigError, match="planar design plant has no altitude"):
        simulate(P, tr, np.r_[tr.flat(0.0).pos, np.zeros(6)], 0.1)


# ---------------------------------------------------------------------- flying them
@pytest.fixture(scope="module")
def climb_run():  # noqa: ANN201
    """The ``climb`` scenario's first 5 s (one step up, one down, ending at 4.78 s) on the nonlinear plant, ungoverned."""
    return run_scenario("climb", P, plant="nonlinear", governed=False,
                        overrides=ScenarioOverrides(duration=5.0))


def test_the_nonlinear_plant_follows_a_climb(climb_run) -> None:  # noqa: ANN001
    r = climb_run.result
    assert r.vertical is not None and r.altitude is not None
    err = np.abs(r.altitude[:, 0] - r.vertical[:, 0])
    top = float(np.max(np.abs(r.vertical[:, 1])))
    assert top > 3.0  # the steps are fast: 3 m in 1.9 s
    # The 3-D inner loop realises the vertical channel exactly (v_z' = g w): the rigid body's
    # altitude is the 3-D design plant's, and it follows z_c within 1.2 v_zc Ts / 2.
    from refgov.flight.plants.design_3d import DesignPlant3D

    model = simulate(P, r.trajectory, r.s[0], 5.0, plant=DesignPlant3D(P))
    np.testing.assert_allclose(r.altitude, model.s[:, [8, 9]], rtol=0, atol=1e-6)
    assert err.max() <= 1.2 * top * P.Ts / 2.0, (err.max(), top)
    s = climb_run.summary
    assert s["max_altitude_error_m"] == pytest.approx(err.max(), rel=1e-12)
    assert s["rms_altitude_error_m"] == pytest.approx(np.sqrt(np.mean(err**2)), rel=1e-12)
    assert s["min_rotor_thrust_N"] < 0.35 * P.hover_thrust  # the steps reach towards the floor
    assert s["violations"] == 0
    # the rigid body flies the 3-D design's inner loop (here ungoverned)
    assert s["design_dimension"] == 3 and s["altitude_governed"] is False and s["inner_loop"] == "3d"


def test_a_3d_flight_writes_its_columns_and_figures(climb_run, tmp_path: Path) -> None:  # noqa: ANN001
    write_run(climb_run, tmp_path / "o")
    table = read_csv(tmp_path / "o" / "timeseries.csv")
    assert tuple(table) == TIMESERIES_COLUMNS + VERTICAL_COLUMNS + GOVERNED_VERTICAL_COLUMNS  # v_zr, v_zr_nom
    np.testing.assert_allclose(table["z_c"], climb_run.result.vertical[:, 0], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(table["v_z"], climb_run.result.altitude[:, 1], rtol=1e-9, atol=1e-12)
    figures = {p.stem for p in (tmp_path / "o" / "figures").iterdir()}
    assert {"path", "constraints", "references", "path_3d", "altitude"} <= figures
    summary = json.loads((tmp_path / "o" / "summary.json").read_text(encoding="utf-8"))
    assert set(SUMMARY_KEYS) <= set(summary) and "max_altitude_error_m" in summary


def test_a_planar_flight_is_unchanged() -> None:
    run = run_scenario("paper-a", P, plant="nonlinear", governed=False,
                       overrides=ScenarioOverrides(duration=0.2))
    assert run.result.vertical is None and run.result.altitude is None
    assert "max_altitude_error_m" not in run.summary and "rms_altitude_error_m" not in run.summary
    from refgov.jobs.plotting import scenario_figures
    from refgov.jobs.runs import timeseries_columns

    assert timeseries_columns(run.result) == TIMESERIES_COLUMNS
    assert set(scenario_figures(run.result)) == {"path", "constraints", "references"}


def test_rotorpy_follows_the_altitude_too() -> None:
    pytest.importorskip("rotorpy")
    a_down, _ = vertical_acceleration_limits(P)
    tr = RestToRestPath.from_limits([(0.0, 0.0, 0.0), (0.0, 0.0, 3.0)], 4.0, 0.8 * -a_down)  # the climb's step
    r = simulate(P, tr, np.zeros(8), 0.6, plant=make_plant("rotorpy", P))
    err = np.abs(r.altitude[:, 0] - r.vertical[:, 0])
    top = float(np.max(np.abs(r.vertical[:, 1])))
    assert top > 1.5 and np.max(np.abs(r.vertical[:, 0])) > 0.3  # well into the step
    assert err.max() <= 1.5 * top * P.Ts / 2.0 + 1e-3, (err.max(), top)


def test_the_3d_scenarios_take_their_numbers_from_the_bounds() -> None:
    from refgov.quadrotor.scenarios import SCENARIOS, SPATIAL_SCENARIOS, get_scenario

    a_down, a_up = vertical_acceleration_limits(P)
    assert not set(SPATIAL_SCENARIOS) & set(SCENARIOS)
    for name in ("helix", "climb", "dive"):
        sc = get_scenario(name)
        assert is_spatial(sc.trajectory())
        check_vertical(P, sc.trajectory(), sc.duration)
    helix_ref = get_scenario("helix").trajectory()
    z = helix_ref.vertical(np.array([0.0, 9.0, 18.0, 20.0])).pos
    assert z[1] > 7.0  # climbed at 1 m/s for 8 s
    np.testing.assert_allclose(z[[2, 3]], 0.0, rtol=0, atol=1e-9)  # and came back down
    t = np.linspace(0.0, 10.0, 200001)
    climb_a = get_scenario("climb").trajectory().vertical(t).d2
    np.testing.assert_allclose(np.abs(climb_a).max(), 0.8 * min(a_up, -a_down), rtol=1e-4, atol=0)
    (lo, _), (hi, _) = get_scenario("dive").trajectory().acceleration_range()
    np.testing.assert_allclose([lo, hi], [0.9 * a_down, -0.9 * a_down], rtol=1e-12, atol=0)


def test_the_px4_cascade_refuses_a_3d_reference() -> None:
    from refgov.jobs.runs import run_px4_scenario

    with pytest.raises(ConfigError, match="PX4 cascade's flights hold one altitude"):
        run_px4_scenario("helix", P, None, governed=False)


def test_an_altitude_or_climb_rate_without_physical_sense_is_refused() -> None:
    with pytest.raises(ConfigError, match="altitude reaches 1e\\+300 m"):
        check_vertical(P, helix(1.0, 1.0, 0.0, z0=1e300), 1.0)
    with pytest.raises(ConfigError, match="climb rate reaches 500 m/s"):
        check_vertical(P, helix(1.0, 1.0, 500.0), 1.0)
