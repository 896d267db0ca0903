"""Wind on every plant: drag on the air-relative velocity, checked against physics and RotorPy."""

from __future__ import annotations

import numpy as np
import pytest
from plants_helpers import PARAMS
from scipy.integrate import solve_ivp

from refgov.cli import main
from refgov.flight.plants import make_plant
from refgov.quadrotor.closed_loop import plant_closed_loop
from refgov.quadrotor.model import wind_input_matrix
from refgov.flight.simulation import simulate
from refgov.quadrotor.trajectories import Circle
from refgov.flight.wind import make_wind

HOVER = Circle(1e-9, 1e-9)  # a reference that stays at (1e-9, 0): hold position


def _hover(plant: str, wind, duration: float = 6.0):  # noqa: ANN001, ANN202
    s0 = np.zeros(8)
    s0[:2] = np.asarray(HOVER.flat(0.0).pos)
    return simulate(PARAMS, HOVER, s0, duration, plant=make_plant(plant, PARAMS, wind=wind))


@pytest.mark.parametrize("plant", ["design", "nonlinear"])
@pytest.mark.parametrize("w", [(1.5, 0.0), (0.0, -1.0)], ids=["x", "y"])
def test_steady_wind_needs_the_tilt_physics_says(plant: str, w: tuple[float, float]) -> None:
    """Holding position in a steady wind along one axis, the drag on ``v - w`` is balanced by
    the tilt: ``g theta = -d_x w_x`` and ``g phi = d_y w_y`` on the linear model (Eqs. 4-5);
    ``g tan(theta) = -d_x w_x`` and ``g tan(phi) = d_y w_y`` exactly on the rigid body (body drag
    ``-R D R^T (v - w)`` at rest, balanced by a thrust that holds the altitude)."""
    r = _hover(plant, make_wind(f"constant:{w[0]},{w[1]}", duration=6.0))
    theta, phi = r.s[-1, 3], r.s[-1, 6]
    expected = np.array([-PARAMS.d_x * w[0] / PARAMS.g, PARAMS.d_y * w[1] / PARAMS.g])
    got = np.array([theta, phi]) if plant == "design" else np.tan([theta, phi])
    np.testing.assert_allclose(got, expected, rtol=0, atol=2e-5)
    np.testing.assert_allclose(r.s[-1, [2, 5]], 0.0, atol=1e-4)  # at rest over the ground
    m = r.summary_metrics()
    assert m["wind"].startswith("constant:") and m["max_wind_mps"] == max(abs(w[0]), abs(w[1]))


def test_design_plant_is_the_exact_linear_model_with_the_wind_held_per_sample() -> None:
    wind = make_wind("sine:1.2,3", duration=2.0)
    r = _hover("design", wind, duration=2.0)
    F, G = plant_closed_loop(PARAMS)
    E = wind_input_matrix(PARAMS)
    s = r.s[0].copy()
    for k in range(r.samples - 1):  # independent integration, input held over each sample
        w_k = wind.velocity(k * PARAMS.Ts)
        sol = solve_ivp(lambda t, x: F @ x + G @ r.v[k] + E @ w_k, (0.0, PARAMS.Ts), s,
                        rtol=1e-11, atol=1e-13)
        s = sol.y[:, -1]
        np.testing.assert_allclose(r.s[k + 1], s, rtol=0, atol=1e-9)
    np.testing.assert_allclose(r.wind, wind.velocity(r.t), rtol=0, atol=0)
    assert r.summary_metrics()["max_wind_mps"] == pytest.approx(np.abs(r.wind).max(), rel=0, abs=0)


def test_still_air_changes_nothing() -> None:
    calm = _hover("nonlinear", None, 2.0)
    zero = _hover("nonlinear", make_wind("constant:0,0", duration=2.0), 2.0)
    np.testing.assert_array_equal(calm.s, zero.s)
    assert calm.summary_metrics()["wind"] == "none" and calm.summary_metrics()["max_wind_mps"] == 0.0


def test_rotorpy_takes_our_wind_and_its_own() -> None:
    pytest.importorskip("rotorpy")
    from rotorpy.wind.default_winds import ConstantWind

    ours = _hover("rotorpy", make_wind("constant:1,0.5", duration=0.3), 0.3)
    theirs = _hover("rotorpy", ConstantWind(1.0, 0.5, 0.0), 0.3)
    calm = _hover("rotorpy", None, 0.3)
    np.testing.assert_allclose(ours.s, theirs.s, rtol=0, atol=1e-12)
    assert np.abs(ours.s[-1, 2] - calm.s[-1, 2]) > 1e-4  # the wind pushes the drone
    assert ours.summary_metrics()["max_wind_mps"] == 1.0


def test_cli_flies_a_wind_and_refuses_a_bad_spec(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:  # noqa: ANN001
    out = tmp_path / "run"
    assert main(["simulate", "paper-a", "--no-governor", "--wind", "steps:1", "--seed", "3",
                 "--out", str(out), "--json", "--no-figures"]) == 0
    import json

    summary = json.loads(capsys.readouterr().out)
    assert summary["wind"] == "steps:1" and 0.0 < summary["max_wind_mps"] <= 1.0
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header[-2:] == ["w_x", "w_y"]
    bad = tmp_path / "bad"
    assert main(["simulate", "paper-a", "--wind", "gale:9", "--out", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "gale:9" in err[0] and not bad.exists()
