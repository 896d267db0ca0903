"""Physical limits on a flight's start (refgov.quadrotor.limits, docs/input-limits.md section 2)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from refgov.cli import main
from refgov.base.errors import ConfigError
from refgov.quadrotor.limits import (
    MAX_POSITION_M,
    SPEED_CEILING_MPS,
    check_start,
    level_flight_acceleration,
    reference_excursion,
    start_offset_limits,
    start_speed_limits,
)
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.trajectories import Circle, FailingReference


def test_level_flight_acceleration_closed_form() -> None:
    # 4 T_max = 2 m g: the thrust at 60 deg of tilt holds the weight, a_h = g tan(60 deg).
    p = QuadrotorParameters(m=0.5, T_max=0.5 * 9.81 / 2.0, g=9.81)
    assert level_flight_acceleration(p) == pytest.approx(9.81 * math.tan(math.radians(60.0)), rel=1e-12)
    q = QuadrotorParameters()
    expected = math.sqrt((4 * q.T_max) ** 2 - (q.m * q.g) ** 2) / q.m
    assert level_flight_acceleration(q) == pytest.approx(expected, rel=1e-15)


def test_speed_limits_are_the_drag_balanced_top_speeds_plus_the_wind() -> None:
    p = QuadrotorParameters()
    a = level_flight_acceleration(p)
    vx, vy = start_speed_limits(p, wind_max=3.0)
    assert vx == pytest.approx(a / p.d_x + 3.0, rel=1e-15)
    assert vy == pytest.approx(a / p.d_y + 3.0, rel=1e-15)
    no_drag = QuadrotorParameters(d_x=0.0)
    assert start_speed_limits(no_drag)[0] == SPEED_CEILING_MPS


@pytest.mark.parametrize("seed", range(4))
def test_the_speed_interval_is_invariant_under_any_bounded_thrust_and_wind(seed: int) -> None:
    """Brute force of the module's proof: v' = a - d (v - w), |a| <= a_h, |w| <= w_max, integrated
    exactly over 1 ms steps with a and w held, from starts inside [-V, V], never leaves it."""
    rng = np.random.default_rng(seed)
    p = QuadrotorParameters()
    a_h, w_max, dt = level_flight_acceleration(p), 4.0, 1e-3
    for d, V in ((p.d_x, start_speed_limits(p, w_max)[0]), (p.d_y, start_speed_limits(p, w_max)[1])):
        v = rng.uniform(-V, V, 200)
        v[:2] = (V, -V)  # on the boundary
        worst = 0.0
        for _ in range(3000):
            a = rng.choice([-a_h, a_h], v.size) * rng.uniform(0.9, 1.0, v.size)  # mostly flat out
            w = rng.uniform(-w_max, w_max, v.size)
            target = a / d + w  # exact solution with a, w held: v -> target exponentially
            v = target + (v - target) * math.exp(-d * dt)
            worst = max(worst, float(np.max(np.abs(v))))
        assert worst <= V * (1 + 1e-12)
        # ...and it is tight: flat out in the wind's direction the speed tends to V.
        assert worst >= 0.95 * V


def test_offset_limits_are_reach_plus_the_reference_excursion() -> None:
    p = QuadrotorParameters()
    t = np.arange(2000) * p.Ts
    pos = np.asarray(Circle(1.8, 1.0).flat(t).pos)
    ex, ey = reference_excursion(pos)
    # From (R, 0): x sweeps the diameter, y goes at most R from its start.
    assert ex == pytest.approx(3.6, abs=1e-4) and ey == pytest.approx(1.8, abs=1e-4)
    lx, ly = start_offset_limits(p, pos, 20.0)
    vx, vy = start_speed_limits(p)
    assert lx == pytest.approx(vx * 20.0 + ex, rel=1e-15)
    assert ly == pytest.approx(vy * 20.0 + ey, rel=1e-15)
    # NaN samples (a failed stream) are left out of the excursion.
    pos[5:, 0] = np.nan
    assert reference_excursion(pos)[0] == pytest.approx(float(np.max(np.abs(pos[:5, 0] - pos[0, 0]))))


def _start(offset: tuple[float, float] = (0.0, 0.0), velocity: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    s0 = np.zeros(8)
    s0[:2] = np.asarray(Circle(1.8, 1.0).flat(0.0).pos) + offset
    s0[2], s0[5] = velocity
    return s0


def test_check_start_accepts_up_to_the_limits_and_refuses_past_them() -> None:
    p = QuadrotorParameters()
    traj = Circle(1.8, 1.0)
    t = np.arange(2000) * p.Ts
    lx, ly = start_offset_limits(p, np.asarray(traj.flat(t).pos), 20.0)
    vx, vy = start_speed_limits(p)
    check_start(p, traj, _start((0.999 * lx, -0.999 * ly), (0.999 * vx, -0.999 * vy)), 20.0)
    with pytest.raises(ConfigError, match=r"'scenario.start_offset' x = .* farther .* 20 s flight"):
        check_start(p, traj, _start((1.001 * lx, 0.0)), 20.0)
    with pytest.raises(ConfigError, match=r"'scenario.start_offset' y"):
        check_start(p, traj, _start((0.0, -1.001 * ly)), 20.0)
    with pytest.raises(ConfigError, match=r"'scenario.start_velocity' v_y = .* faster than the 117.9 m/s"):
        check_start(p, traj, _start(velocity=(0.0, 1.001 * vy)), 20.0)
    # A wind makes faster ground speeds possible.
    check_start(p, traj, _start(velocity=(1.001 * vx, 0.0)), 20.0, wind_max=0.01 * vx)


def test_a_reference_that_is_not_finite_is_refused_unless_it_fails_on_purpose() -> None:
    p = QuadrotorParameters()
    with pytest.raises(ConfigError, match="not finite at t = 0 s"):  # k1 kp R overflows
        check_start(p, Circle(1e307, 1.0), _start(), 1.0)
    failing = FailingReference(Circle(1.8, 1.0), 0.5)
    check_start(p, failing, _start(), 1.0)  # NaN after 0.5 s is the scenario, not an error


def test_a_reference_too_far_out_or_too_fast_is_refused() -> None:
    p = QuadrotorParameters()
    near = Circle(1.8, 1.0, center=(MAX_POSITION_M - 2.0, 0.0))
    s0 = np.zeros(8)
    s0[:2] = near.flat(0.0).pos
    check_start(p, near, s0, 1.0)
    far = Circle(1.8, 1.0, center=(MAX_POSITION_M, 0.0))  # its start is 1.8 m beyond the bound
    s0[:2] = far.flat(0.0).pos
    with pytest.raises(ConfigError, match=r"1e\+07 m from the origin at t = 0 s"):
        check_start(p, far, s0, 1.0)
    # speed R w: 1.8 m x 190 rad/s = 342 m/s passes, 1.8 m x 191 rad/s = 343.8 m/s does not
    check_start(p, Circle(1.8, 190.0), _start(), 0.1)
    with pytest.raises(ConfigError, match="moves at 343.8 m/s at t = 0 s, faster than sound"):
        check_start(p, Circle(1.8, 191.0), _start(), 0.1)


CONFIGS = {
    # the third case: NumPy overflow warnings on stderr before the error
    "far start": ("[scenario]\nstart_offset = [1e308, 0]\n", "'scenario.start_offset' x = 1e+308 m"),
    "fast start": ("[scenario]\nstart_velocity = [0, -1e4]\n", "'scenario.start_velocity' v_y"),
    "huge circle": ('[trajectory]\nkind = "circle"\nradius = 1e300\nrate = 1.0\n', "from the origin"),
    "overflowing circle": ('[trajectory]\nkind = "circle"\nradius = 1e307\nrate = 1.0\n', "not finite"),
    "fast lemniscate": ('[trajectory]\nkind = "lemniscate"\nscale = 2.5\nrate = 1e9\n', "faster than sound"),
}


@pytest.mark.parametrize("name", sorted(CONFIGS))
@pytest.mark.parametrize("governed", [False, True])
def test_the_cli_refuses_senseless_starts_in_one_line(
    name: str, governed: bool, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text, match = CONFIGS[name]
    config = tmp_path / "c.toml"
    config.write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    argv = ["simulate", "custom" if "trajectory" in text else "paper-a", "--config", str(config),
            "--out", str(out)] + ([] if governed else ["--no-governor"])
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.err.count("\n") == 1 and match in captured.err, captured.err
    assert "Warning" not in captured.err and not out.exists()


@pytest.mark.parametrize(
    ("spec", "shown"),
    [
        # each printed a NumPy warning line before its error (or a traceback, for dryden)
        ("constant:1e300,0", "reaches 1e+300 m/s"),
        ("sine:1e300,1", "reaches 1e+300 m/s"),
        ("steps:1e10", "reaches 1e+10 m/s"),
        ("dryden:1e300", "reaches 1e+300 m/s"),
        ("dryden:5,1e308,0", "reaches 1e+308 m/s"),
        ("dryden:100", "beyond the 113 m/s"),  # sigma 100: its gusts pass the record
    ],
)
def test_a_wind_beyond_the_strongest_gust_is_refused(
    spec: str, shown: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    assert main(["simulate", "paper-a", "--no-governor", "--wind", spec, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and shown in err and "strongest gust" in err, err
    assert not out.exists()


def test_a_strong_but_possible_wind_flies(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from refgov.quadrotor.limits import WIND_CEILING_MPS

    config = tmp_path / "c.toml"
    config.write_text("[scenario]\nduration = 0.5\n", encoding="utf-8")
    assert main(["simulate", "paper-a", "--no-governor", "--wind", f"constant:{WIND_CEILING_MPS:g},0",
                 "--config", str(config), "--out", str(tmp_path / "out"), "--json", "--no-figures"]) == 0
    assert capsys.readouterr().err == ""
