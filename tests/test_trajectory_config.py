"""The [trajectory] table: every kind, every bad input, and the path flown by ``custom``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from refgov.cli import main
from refgov.quadrotor.config import ScenarioOverrides, load_config
from refgov.base.errors import ConfigError
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.jobs.runs import run_scenario
from refgov.quadrotor.trajectories import Circle, Lemniscate, MinimumSnapPath, RampedCircle, SplinePath
from refgov.quadrotor.trajectory_config import read_samples, trajectory_from_mapping

T = np.linspace(-1.0, 30.0, 311)


def _same_path(a, b) -> None:  # noqa: ANN001
    np.testing.assert_allclose(a.flat(T).as_array(), b.flat(T).as_array(), rtol=0, atol=1e-12)


def _write_samples(path: Path, n: int = 40, header: bool = True) -> np.ndarray:
    t = np.linspace(0.0, 8.0, n)
    xy = np.c_[np.cos(0.4 * t), np.sin(0.8 * t)]
    lines = (["t, x, y"] if header else []) + [f"{float(a)!r},{float(b)!r},{float(c)!r}" for a, (b, c) in zip(t, xy)]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return np.c_[t, xy]


def test_each_kind_builds_its_trajectory(tmp_path: Path) -> None:
    _same_path(trajectory_from_mapping({"kind": "circle", "radius": 1.5, "rate": -2}),
               Circle(1.5, -2.0))
    _same_path(trajectory_from_mapping({"kind": "circle", "radius": 1, "rate": 1.0,
                                        "center": [1, 2], "phase": 0.5}),
               Circle(1.0, 1.0, (1.0, 2.0), 0.5))
    _same_path(trajectory_from_mapping({"kind": "ramp", "radius": 1.8, "rate_start": 0.5,
                                        "rate_end": 2.5, "ramp_duration": 30}),
               RampedCircle(1.8, 0.5, 2.5, 30.0))
    _same_path(trajectory_from_mapping({"kind": "lemniscate", "scale": 2.0, "rate": 0.9}),
               Lemniscate(2.0, 0.9))
    pts = [[0, 0], [2, 0], [2, 2]]
    _same_path(trajectory_from_mapping({"kind": "waypoints", "points": pts, "times": [0, 2, 3.5]}),
               MinimumSnapPath(pts, [0.0, 2.0, 3.5]))
    _same_path(trajectory_from_mapping({"kind": "waypoints", "points": pts, "speed": 1.5}),
               MinimumSnapPath.from_speed(pts, 1.5))
    data = _write_samples(tmp_path / "s.csv")
    traj = trajectory_from_mapping({"kind": "samples", "file": "s.csv", "smoothing": 0}, tmp_path)
    assert isinstance(traj, SplinePath)
    _same_path(traj, SplinePath(data[:, 0], data[:, 1:]))


def test_samples_header_is_optional_and_relative_to_the_config(tmp_path: Path) -> None:
    folder = tmp_path / "flight"
    folder.mkdir()
    with_header = _write_samples(folder / "a.csv", header=True)
    without = _write_samples(folder / "b.csv", header=False)
    for name, data in (("a.csv", with_header), ("b.csv", without)):
        t, xy = read_samples(folder / name)
        np.testing.assert_array_equal(np.c_[t, xy], data)
    (folder / "c.toml").write_text('[trajectory]\nkind = "samples"\nfile = "a.csv"\n', encoding="utf-8")
    _, overrides = load_config(folder / "c.toml")  # read from another working directory
    assert isinstance(overrides.trajectory, SplinePath)
    np.testing.assert_allclose(overrides.trajectory.flat(with_header[:-1, 0]).pos, with_header[:-1, 1:],
                               rtol=0, atol=1e-12)


WP = 'kind = "waypoints"\npoints = [[0, 0], [1, 0], [1, 1]]\n'
#: name -> ([trajectory] table body, text the error names)
BAD_TABLES = {
    "no kind": ("radius = 1.0\nrate = 1.0\n", "trajectory.kind"),
    "unknown kind": ('kind = "spiral"\n', "trajectory.kind"),
    "kind not a string": ("kind = 3\n", "trajectory.kind"),
    "missing key": ('kind = "circle"\nradius = 1.0\n', "trajectory.rate"),
    "extra key": ('kind = "circle"\nradius = 1.0\nrate = 1.0\nspeed = 2.0\n', "trajectory.speed"),
    "extra key for the ramp": ('kind = "ramp"\nradius = 1.0\nrate_start = 0.5\nrate_end = 1.0\n'
                               'ramp_duration = 5.0\nrate = 1.0\n', "trajectory.rate"),
    "negative radius": ('kind = "circle"\nradius = -1.0\nrate = 1.0\n', "trajectory.radius"),
    "zero rate": ('kind = "circle"\nradius = 1.0\nrate = 0\n', "trajectory.rate"),
    "rate a string": ('kind = "circle"\nradius = 1.0\nrate = "fast"\n', "trajectory.rate"),
    "rate a boolean": ('kind = "circle"\nradius = 1.0\nrate = true\n', "trajectory.rate"),
    "rate nan": ('kind = "circle"\nradius = 1.0\nrate = nan\n', "trajectory.rate"),
    "center of three": ('kind = "circle"\nradius = 1.0\nrate = 1.0\ncenter = [0, 0, 0]\n', "trajectory.center"),
    "phase inf": ('kind = "circle"\nradius = 1.0\nrate = 1.0\nphase = inf\n', "trajectory.phase"),
    "zero ramp duration": ('kind = "ramp"\nradius = 1.0\nrate_start = 0.5\nrate_end = 1.0\n'
                           'ramp_duration = 0.0\n', "trajectory.ramp_duration"),
    "zero scale": ('kind = "lemniscate"\nscale = 0.0\nrate = 1.0\n', "trajectory.scale"),
    "one waypoint": ('kind = "waypoints"\npoints = [[0, 0]]\nspeed = 1.0\n', "trajectory.points"),
    "repeated waypoint": ('kind = "waypoints"\npoints = [[0, 0], [1, 0], [1, 0], [2, 2]]\nspeed = 1.0\n',
                          "trajectory.points[2]"),
    "waypoint of three": ('kind = "waypoints"\npoints = [[0, 0], [1, 0, 2]]\nspeed = 1.0\n',
                          "trajectory.points[1]"),
    "waypoints not a list": ('kind = "waypoints"\npoints = "square"\nspeed = 1.0\n', "trajectory.points"),
    "times and speed": (WP + "times = [0, 1, 2]\nspeed = 1.0\n", "trajectory.times"),
    "neither times nor speed": (WP, "trajectory.speed"),
    "times decreasing": (WP + "times = [0, 2, 1]\n", "trajectory.times"),
    "times repeated": (WP + "times = [0, 1, 1]\n", "trajectory.times"),
    "times too few": (WP + "times = [0, 1]\n", "trajectory.times"),
    "times negative start": (WP + "times = [-1, 1, 2]\n", "trajectory.times[0]"),
    "zero speed": (WP + "speed = 0.0\n", "trajectory.speed"),
    "negative speed": (WP + "speed = -2.0\n", "trajectory.speed"),
    "stop not a boolean": (WP + 'speed = 1.0\nstop_at_waypoints = "yes"\n', "trajectory.stop_at_waypoints"),
    "stop as a number": (WP + "speed = 1.0\nstop_at_waypoints = 1\n", "trajectory.stop_at_waypoints"),
    "speed under both names": (WP + "speed = 1.0\ncruise_speed_mps = 1.0\n", "trajectory.cruise_speed_mps"),
    "zero cruise speed": (WP + "stop_at_waypoints = true\ncruise_speed_mps = 0\n", "trajectory.cruise_speed_mps"),
    "cruise speed nan": (WP + "cruise_speed_mps = nan\n", "trajectory.cruise_speed_mps"),
    "negative accel": (WP + "stop_at_waypoints = true\ncruise_speed_mps = 1\naccel_max_mps2 = -1\n",
                       "trajectory.accel_max_mps2"),
    "accel inf": (WP + "stop_at_waypoints = true\ncruise_speed_mps = 1\naccel_max_mps2 = inf\n",
                  "trajectory.accel_max_mps2"),
    "accel a string": (WP + "stop_at_waypoints = true\ncruise_speed_mps = 1\naccel_max_mps2 = \"hi\"\n",
                       "trajectory.accel_max_mps2"),
    "accel without stopping": (WP + "cruise_speed_mps = 1\naccel_max_mps2 = 2\n", "trajectory.accel_max_mps2"),
    "accel with times": (WP + "stop_at_waypoints = true\ntimes = [0, 1, 2]\naccel_max_mps2 = 2\n",
                         "trajectory.accel_max_mps2"),
    "stop with neither": (WP + "stop_at_waypoints = true\n", "trajectory.cruise_speed_mps"),
    "accel for a circle": ('kind = "circle"\nradius = 1.0\nrate = 1.0\naccel_max_mps2 = 2.0\n',
                           "trajectory.accel_max_mps2"),
    "file not a string": ('kind = "samples"\nfile = 3\n', "trajectory.file"),
    "negative smoothing": ('kind = "samples"\nfile = "ok.csv"\nsmoothing = -1.0\n', "trajectory.smoothing"),
}

#: name -> (CSV text or bytes, or None for a missing file; text the error names besides the file)
BAD_CSV = {
    "missing": (None, "Cannot read"),
    "empty": ("", "empty"),
    "blank lines only": ("\n \n", "empty"),
    "header only": ("t,x,y\n", "no samples"),
    "unsorted": ("t,x,y\n" + "".join(f"{t},{t},0\n" for t in (0, 1, 2, 4, 3, 5, 6, 7)), "increase"),
    "repeated time": ("".join(f"{t},{t},0\n" for t in (0, 1, 2, 2, 3, 4, 5, 6)), "increase"),
    "nan": ("".join(f"{t},{'nan' if t == 3 else t},0\n" for t in range(8)), "finite"),
    "inf": ("".join(f"{t},0,{'inf' if t == 5 else t}\n" for t in range(8)), "finite"),
    "two columns": ("".join(f"{t},{t}\n" for t in range(8)), "3 columns"),
    "five columns": ("".join(f"{t},{t},0,1,2\n" for t in range(8)), "3 columns (t, x, y) or 4"),
    "z column missing": ("".join(f"{t},{t},0" + (",1" if t != 3 else "") + "\n" for t in range(8)),
                         "line 4: expected 4 columns"),
    "not a number": ("".join(f"{t},{'x1' if t == 4 else t},0\n" for t in range(8)), "not a number"),
    "too few": ("".join(f"{t},{t},0\n" for t in range(5)), "at least 6"),
    "not utf-8": (b"t,x,y\n0,0,\xff\n", "UTF-8"),
}


def _bad_config(tmp_path: Path, name: str) -> Path:
    """Write the config (and its CSV) of a BAD_TABLES or BAD_CSV case."""
    if name in BAD_TABLES:
        _write_samples(tmp_path / "ok.csv")
        body = BAD_TABLES[name][0]
    else:
        content = BAD_CSV[name][0]
        if isinstance(content, bytes):
            (tmp_path / "data.csv").write_bytes(content)
        elif content is not None:
            (tmp_path / "data.csv").write_text(content, encoding="utf-8")
        body = 'kind = "samples"\nfile = "data.csv"\n'
    config = tmp_path / "bad.toml"
    config.write_text("[trajectory]\n" + body, encoding="utf-8")
    return config


@pytest.mark.parametrize("name", sorted(BAD_TABLES) + sorted(f"csv {n}" for n in BAD_CSV))
def test_bad_trajectory_gives_a_config_error_naming_the_key(name: str, tmp_path: Path) -> None:
    case = name.removeprefix("csv ")
    config = _bad_config(tmp_path, case)
    with pytest.raises(ConfigError) as info:
        load_config(config)
    message = str(info.value)
    if case in BAD_TABLES:
        assert BAD_TABLES[case][1] in message
    else:
        assert "data.csv" in message and BAD_CSV[case][1] in message
    assert "\n" not in message


@pytest.mark.parametrize("name", sorted(BAD_TABLES) + sorted(f"csv {n}" for n in BAD_CSV))
def test_bad_trajectory_on_the_command_line(name: str, tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    config = _bad_config(tmp_path, name.removeprefix("csv "))
    out = tmp_path / "out"
    rc = main(["simulate", "custom", "--config", str(config), "--out", str(out)])
    captured = capsys.readouterr()
    assert rc == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("refgov: error:")
    assert captured.out == ""
    assert not out.exists()


def test_custom_without_a_trajectory_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    config = tmp_path / "c.toml"
    config.write_text("[scenario]\nduration = 5.0\n", encoding="utf-8")
    for argv in (["simulate", "custom", "--out", str(out)],
                 ["simulate", "custom", "--config", str(config), "--out", str(out)]):
        assert main(argv) == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and "[trajectory]" in lines[0]
    assert not out.exists()


def test_scenario_table_does_not_take_a_trajectory() -> None:
    with pytest.raises(ConfigError, match="trajectory"):
        ScenarioOverrides.from_mapping({"trajectory": {"kind": "circle"}})


def test_custom_flies_the_table_from_its_start_point(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    config = tmp_path / "c.toml"
    config.write_text(
        '[trajectory]\nkind = "waypoints"\npoints = [[1, 1], [3, 1], [3, 3]]\ntimes = [0.5, 2.5, 4.5]\n'
        "[scenario]\nduration = 6.0\nstart_offset = [0.2, -0.1]\n",
        encoding="utf-8",
    )
    out = tmp_path / "out"
    assert main(["simulate", "custom", "--config", str(config), "--out", str(out), "--no-governor",
                 "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["scenario"] == "custom" and summary["samples"] == 600
    table = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)
    path = MinimumSnapPath([[1, 1], [3, 1], [3, 3]], [0.5, 2.5, 4.5])
    np.testing.assert_allclose(np.c_[table["x_c"], table["y_c"]], path.flat(table["t"]).pos,
                               rtol=0, atol=1e-9)
    np.testing.assert_allclose([table["x"][0], table["y"][0]], [1.2, 0.9], rtol=0, atol=1e-12)
    assert (out / "figures" / "path.png").exists()


def test_trajectory_table_replaces_a_scenarios_path() -> None:
    params = QuadrotorParameters()
    lem = Lemniscate(1.5, 0.5)
    run = run_scenario("paper-a", params, governed=False,
                       overrides=ScenarioOverrides(trajectory=lem, duration=2.0))
    np.testing.assert_allclose(run.result.ref, lem.flat(run.result.t).pos, rtol=0, atol=1e-12)
    # the scenario's own start offset stays: (0.5, 0.5) from the path's point at t = 0
    np.testing.assert_allclose(run.result.s[0, :2], lem.flat(0.0).pos + 0.5, rtol=0, atol=1e-12)
    assert not run.result.s[0, 2:].any()


def test_the_readme_config_example_loads(tmp_path: Path) -> None:
    import re

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```toml\n(.*?)```", readme, re.S)
    assert blocks
    for i, block in enumerate(blocks):
        config = tmp_path / f"example{i}.toml"
        config.write_text(block, encoding="utf-8")
        load_config(config)  # raises on any key the code does not accept
    _, overrides = load_config(tmp_path / "example0.toml")
    from refgov.quadrotor.legs import RestToRestPath

    assert isinstance(overrides.trajectory, RestToRestPath)  # stop_at_waypoints = true


# ------------------------------------------------------------------ the end of a samples path
def _moving_circle(path: Path, end: float = 10.0) -> None:
    """A 1 m circle at 0.5 rad/s sampled to ``end``: still moving (0.5 m/s) at its last sample."""
    t = np.linspace(0.0, end, 201)
    lines = ["t,x,y"] + [f"{float(a)!r},{float(np.cos(0.5 * a))!r},{float(np.sin(0.5 * a))!r}" for a in t]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def test_a_moving_end_flown_past_warns_once_naming_the_step(tmp_path: Path) -> None:
    import warnings

    from refgov.base.errors import RefgovWarning
    from refgov.flight.simulation import simulate
    from refgov.quadrotor.parameters import QuadrotorParameters

    _moving_circle(tmp_path / "c.csv")
    traj = trajectory_from_mapping({"kind": "samples", "file": "c.csv"}, tmp_path)
    speed = float(np.hypot(*traj.end_velocity()))
    assert speed == pytest.approx(0.5, rel=1e-6)  # the circle's speed R w, from the spline
    s0 = np.zeros(8)
    s0[:2] = traj.flat(0.0).pos
    with pytest.warns(RefgovWarning) as caught:
        simulate(QuadrotorParameters(), traj, s0, 20.0)
    assert len(caught) == 1
    text = str(caught[0].message)
    assert "\n" not in text and "steps to rest at t = 10 s" in text and 'hold = "rest"' in text
    assert "0.5 m/s at t = 10 s" in text
    with warnings.catch_warnings():  # not flown past the end, or the hold chosen: silent
        warnings.simplefilter("error", RefgovWarning)
        simulate(QuadrotorParameters(), traj, s0, 9.0)
        for hold in ("rest", "last"):
            chosen = trajectory_from_mapping({"kind": "samples", "file": "c.csv", "hold": hold}, tmp_path)
            simulate(QuadrotorParameters(), chosen, s0, 12.0)


def test_hold_last_flies_on_at_the_last_velocity_and_rest_stops(tmp_path: Path) -> None:
    _moving_circle(tmp_path / "c.csv")
    last = trajectory_from_mapping({"kind": "samples", "file": "c.csv", "hold": "last"}, tmp_path)
    rest = trajectory_from_mapping({"kind": "samples", "file": "c.csv", "hold": "rest"}, tmp_path)
    end = last.flat(10.0)
    v = np.array([-0.5 * np.sin(5.0), 0.5 * np.cos(5.0)])  # the circle's velocity at t = 10 s
    np.testing.assert_allclose(end.d1, v, rtol=0, atol=1e-4)  # the spline's, near the circle's
    later = last.flat(np.array([12.0, 15.0]))
    np.testing.assert_allclose(later.pos, end.pos + np.outer([2.0, 5.0], end.d1), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(later.d1, np.broadcast_to(end.d1, (2, 2)))
    assert not later.d2.any() and not later.d3.any() and not later.d4.any()
    stopped = rest.flat(np.array([12.0]))
    np.testing.assert_allclose(stopped.pos[0], rest.flat(10.0).pos, rtol=0, atol=0)
    assert not stopped.d1.any()
    # before the end both are the same spline
    np.testing.assert_array_equal(last.flat(np.array([3.0, 9.9])).as_array(),
                                  rest.flat(np.array([3.0, 9.9])).as_array())
    with pytest.raises(ConfigError, match="trajectory.hold"):
        trajectory_from_mapping({"kind": "samples", "file": "c.csv", "hold": "stop"}, tmp_path)


def test_the_command_line_warns_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _moving_circle(tmp_path / "c.csv")
    config = tmp_path / "c.toml"
    config.write_text('[scenario]\nduration = 12.0\n[trajectory]\nkind = "samples"\nfile = "c.csv"\n',
                      encoding="utf-8")
    assert main(["simulate", "paper-a", "--config", str(config), "--out", str(tmp_path / "o")]) == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("refgov: warning: the samples path still moves"), err
    config.write_text(config.read_text(encoding="utf-8") + 'hold = "rest"\n', encoding="utf-8")
    assert main(["simulate", "paper-a", "--config", str(config), "--out", str(tmp_path / "p")]) == 0
    assert capsys.readouterr().err == ""
