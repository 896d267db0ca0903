"""The tilt loop sampled at ``inner_rate_hz`` (refgov.quadrotor.sampled_loop), against brute force:
the drift of ``t''`` under held torques on states inside the region, the sampling's rate-channel
error along sampled flights, the design that covers the sampled loop, and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from refgov.base.errors import ConfigError, DisturbanceTooLargeError
from refgov.flight.plants import make_plant, plant_options
from refgov.quadrotor.disturbance import DisturbanceSpec
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.robust_tilt import tilt_gains
from refgov.quadrotor.sampled_loop import _law_gains, inner_period, law_rate_bounds, sampled_loop_bounds
from refgov.quadrotor.thrust import mixing_matrix
from refgov.quadrotor.tilt_loop import tilt_coordinates
from refgov.quadrotor.tilt_mismatch import held_torque_drift, tilt_bounds

PARAMS = QuadrotorParameters()
OMEGA = math.radians(75.0)
#: The 25 deg / 2 m/s design at 1 kHz, as examples/sampled-loop.toml gives it.
SPEC = DisturbanceSpec(wind_max=(2.0, 2.0), model_mismatch="nonlinear", inner_loop="tilt",
                       rate_max_deg_s=75.0, speed_max_mps=3.0, inner_rate_hz=1000.0)


def test_the_sampled_loop_example_is_the_designs_spec() -> None:
    from pathlib import Path

    from refgov.quadrotor.config import read_config

    config = read_config(Path(__file__).resolve().parents[2] / "examples" / "sampled-loop.toml")
    assert config.disturbance == SPEC and config.params == PARAMS


def test_the_gentle_example_is_the_same_design_with_the_velocity_roots_moved() -> None:
    """examples/sampled-loop-gentle.toml: the same disturbance table (speed rows at 3.5 m/s) and
    vehicle, and the roots of Eq. (18)'s ``s^3 + k3 s^2 + k2 s + k1`` at -3.2 (double) and -30."""
    import dataclasses
    from pathlib import Path

    from refgov.quadrotor.config import read_config

    config = read_config(Path(__file__).resolve().parents[2] / "examples" / "sampled-loop-gentle.toml")
    p = config.params
    assert config.disturbance == dataclasses.replace(SPEC, speed_max_mps=3.5)
    assert dataclasses.replace(p, k1=PARAMS.k1, k2=PARAMS.k2, k3=PARAMS.k3) == PARAMS
    roots = np.sort_complex(np.roots([1.0, p.k3, p.k2, p.k1]))
    # a double root: np.roots splits it by about sqrt(eps) relative, hence atol
    np.testing.assert_allclose(roots, [-30.0, -3.2, -3.2], rtol=0, atol=1e-6)


def _tilt_accel(X: np.ndarray, omega_dot: np.ndarray) -> np.ndarray:
    """``t''`` (2,) at native state ``X`` with body angular acceleration ``omega_dot`` (3,)."""
    t, t_dot, n, n_dot, R = tilt_coordinates(X)
    w = X[9:12]
    e3 = np.array([0.0, 0.0, 1.0])
    n_dd = R @ (np.cross(w, np.cross(w, e3)) + np.cross(omega_dot, e3))
    return (n_dd[:2] - t * n_dd[2] - 2.0 * t_dot * n_dot[2]) / n[2]


def test_the_held_torque_drift_bounds_the_rigid_bodys_t_triple_dot() -> None:
    """States inside the region (corners often), torques held from the tilt law at a random
    reference: ``d/dt t''`` along the rigid body's flow (central differences, torques fixed)
    never exceeds the derived bound, and reaches a fair part of it."""
    rng = np.random.default_rng(11)
    fb = tilt_bounds(PARAMS, OMEGA, (1.0, 1.0), (3.0, 3.0), tilt_gains())
    reg = fb.region
    accel = 100.0
    bound = held_torque_drift(PARAMS, reg, accel, fb.yaw_accel)
    plant = make_plant("nonlinear", PARAMS, inner_loop="tilt")
    Minv = np.linalg.inv(mixing_matrix(PARAMS))
    worst = np.zeros(2)
    checked = 0
    for k in range(2500):
        corner = k % 2 == 0
        pick = lambda b: math.copysign(b, rng.uniform(-1, 1)) if corner and rng.random() < 0.7 \
            else rng.uniform(-b, b)  # noqa: E731
        ang, rad = rng.uniform(0, 2 * math.pi), OMEGA * (1.0 if corner else math.sqrt(rng.random()))
        for _ in range(100):  # psi and r together within the yaw loop's |r'| bound, as in the region
            ps, r = pick(reg.psi), pick(reg.r)
            if abs(-plant.inner.k_psi * ps - plant.inner.k_r * r) <= fb.yaw_accel:
                break
        X = np.array([0, 0, 0, pick(3.0), pick(3.0), 0, pick(PARAMS.phi_max), pick(PARAMS.theta_max),
                      ps, rad * math.cos(ang), rad * math.sin(ang), r])
        T = Minv @ plant.inner.wrench(X, rng.uniform(-3.0, 3.0, 2))
        f = plant.rhs(X, T)
        if abs(f[11]) > fb.yaw_accel or np.max(np.abs(_tilt_accel(X, f[9:12]))) > accel:
            continue
        eps = 1e-6
        Xp, Xm = X + eps * f, X - eps * f
        tdd_p = _tilt_accel(Xp, plant.rhs(Xp, T)[9:12])
        tdd_m = _tilt_accel(Xm, plant.rhs(Xm, T)[9:12])
        worst = np.maximum(worst, np.abs(tdd_p - tdd_m) / (2 * eps))
        checked += 1
    assert checked > 500, checked
    assert np.all(worst <= np.array(bound)), (worst, bound)
    assert np.min(worst / np.array(bound)) > 0.3  # measured 0.43 / 0.38


def test_law_rate_bounds_are_the_torque_laws_gains_times_the_rates() -> None:
    K_lon, K_lat = _law_gains(PARAMS)
    assert K_lon[3] != 0.0 and K_lat[7] != 0.0  # the reference enters the law ...
    rates = np.arange(1.0, 9.0)
    u_lon, u_lat = law_rate_bounds(PARAMS, rates)
    moving = [0, 1, 2, 4, 5, 6]  # ... but not its derivative (held inside a sample)
    np.testing.assert_allclose(u_lon, np.abs(K_lon[moving]) @ rates[moving], rtol=1e-15, atol=0)
    np.testing.assert_allclose(u_lat, np.abs(K_lat[moving]) @ rates[moving], rtol=1e-15, atol=0)


def test_sampling_inputs_settle_and_grow_with_the_period() -> None:
    fb1, s1 = sampled_loop_bounds(PARAMS, OMEGA, (1.0, 1.0), (3.0, 3.0), tilt_gains(), 1.0, 1e-3, 100.0, 5.0)
    fb4, s4 = sampled_loop_bounds(PARAMS, OMEGA, (1.0, 1.0), (3.0, 3.0), tilt_gains(), 1.0, 2.5e-4, 100.0, 5.0)
    cont = tilt_bounds(PARAMS, OMEGA, (1.0, 1.0), (3.0, 3.0), tilt_gains())
    assert 0.0 < s4.yaw_input < s1.yaw_input and 0.0 < s4.vertical_input < s1.vertical_input
    assert cont.region.r < fb4.region.r < fb1.region.r and cont.yaw_accel < fb1.yaw_accel
    assert cont.vx < fb1.vx and cont.region.az < fb1.region.az


def test_the_inner_period_must_divide_the_sample() -> None:
    assert inner_period(PARAMS, 1000.0) == pytest.approx(1e-3, rel=1e-15, abs=0)
    with pytest.raises(ConfigError, match="inner_rate_hz"):
        inner_period(PARAMS, 150.0)


@pytest.mark.parametrize(("table", "key"), [
    ({"model_mismatch": "nonlinear", "inner_rate_hz": 1000.0}, "inner_rate_hz"),  # paper loop
    ({"model_mismatch": "nonlinear", "inner_loop": "tilt", "inner_rate_hz": 0.0}, "inner_rate_hz"),
    ({"model_mismatch": "nonlinear", "inner_loop": "tilt", "inner_rate_hz": -1e3}, "inner_rate_hz"),
    ({"model_mismatch": "nonlinear", "inner_loop": "tilt", "inner_rate_hz": float("nan")}, "inner_rate_hz"),
    ({"model_mismatch": "nonlinear", "inner_loop": "tilt", "inner_rate_hz": "1kHz"}, "inner_rate_hz"),
])
def test_bad_inner_rates_name_the_key(table, key: str) -> None:
    with pytest.raises(ConfigError, match=key):
        DisturbanceSpec.from_mapping(table)


def test_the_inner_rate_round_trips_and_reaches_the_plants() -> None:
    assert DisturbanceSpec.from_mapping(SPEC.to_dict()) == SPEC
    assert "inner_rate_hz" not in DisturbanceSpec(model_mismatch="nonlinear", inner_loop="tilt").to_dict()
    assert "inner_rate_hz = 1000" in SPEC.describe()
    assert plant_options("nonlinear", SPEC) == {"inner_loop": "tilt", "inner_rate_hz": 1000.0}
    assert plant_options("rotorpy", SPEC) == {"inner_loop": "tilt", "inner_dt": 1e-3}
    assert plant_options("design", SPEC) == {}


def test_the_cli_refuses_a_bad_inner_rate_and_a_bad_tau_m_in_one_line(tmp_path, capsys) -> None:
    from refgov.cli import main

    for text, word in (('[disturbance]\nmodel_mismatch = "nonlinear"\ninner_loop = "tilt"\ninner_rate_hz = 150\n',
                        "inner_rate_hz"),
                       ('tau_m = -0.005\n', "tau_m")):
        config = tmp_path / "bad.toml"
        config.write_text(text, encoding="utf-8")
        out = tmp_path / "out"
        rc = main(["design", "--config", str(config), "--out", str(out)])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and word in err[0], err
        assert not out.exists()


def test_at_1_khz_a_3_mps_design_does_not_exist_and_says_by_how_much() -> None:
    from refgov.quadrotor.design import design_envelope

    spec = DisturbanceSpec(**{**SPEC.to_dict(), "wind_max": [3.0, 3.0]})
    with pytest.raises(DisturbanceTooLargeError) as info:
        design_envelope(PARAMS, disturbance=spec, cache=False)
    assert 0.5 < info.value.largest_scale < 1.0


@pytest.fixture(scope="module")
def sampled_design(cache_dir):  # noqa: ANN001, ANN201
    from refgov.quadrotor.design import design_envelope

    return design_envelope(PARAMS, disturbance=SPEC, cache=cache_dir)


def _governed_flight(design, seed: int):  # noqa: ANN001, ANN202
    """Governed paper-c, 6 s, on the compiled rigid body with the tilt loop sampled at 1 kHz, in
    2 m/s wind steps between the vertices: the flight, its wind and its policy."""
    from refgov.flight import compiled as fast
    from refgov.flight.policies import make_policy
    from refgov.flight.wind import make_wind
    from refgov.quadrotor.scenarios import get_scenario

    pytest.importorskip("numba")
    sc = get_scenario("paper-c")
    traj, s0 = sc.trajectory(), sc.initial_state(PARAMS)
    wind = make_wind("steps:2", seed=seed, duration=6.0, sample_time=PARAMS.Ts, vertices=True)
    policy = make_policy("rg", design, PARAMS, trajectory=traj)
    flight = fast.fly_nonlinear(PARAMS, traj, s0, 6.0, policy, wind=wind, **plant_options("nonlinear", SPEC))
    return flight, wind, policy


def test_governed_sampled_flights_keep_the_envelope_and_the_sampling_bounds(sampled_design) -> None:  # noqa: ANN001
    """The 1 kHz / 2 m/s design flown by the compiled rigid body with its tilt loop sampled at
    1 kHz in vertex wind steps: no violation, no inadmissible step; and re-flying the first inner
    piece of every sample (held commands, solve_ivp) the sampling's errors against the continuous
    loop -- rate channels ``t'' - u(z)``, yaw ``r' + k_psi psi + k_r r``, altitude ``v_z' - a_z -
    (K w)_z`` -- stay within the design's ``delta``, ``e_r`` and ``e_z``."""
    from scipy.integrate import solve_ivp

    from refgov.quadrotor.tilt_loop import tilt_design_state

    r, wind, policy = _governed_flight(sampled_design, seed=2)
    m = r.summary_metrics()
    assert m["violations"] == 0 and m["max_intersample_violation"] == 0.0 and policy.inadmissible_steps == 0
    info = sampled_design.robust.margins["sampled_inner_loop"]
    plant = make_plant("nonlinear", PARAMS, inner_loop="tilt")
    loop = plant.inner
    K_lon, K_lat = _law_gains(PARAMS)
    h = info["period_s"]
    worst = {"rate": np.zeros(2), "held": np.zeros(2), "yaw": 0.0, "vertical": 0.0}
    drift = np.array(info["held_torque_drift_rad_s3"])
    for k in range(0, r.t.size, 3):
        X0, T = r.native_states[k], np.clip(r.thrusts[k], 0.0, PARAMS.T_max)
        w = tuple(float(x) for x in wind.velocity(r.t[k]))  # a step wind holds over a sample
        sol = solve_ivp(lambda t, X: plant.rhs(X, T, w), (0.0, h), X0, rtol=1e-10, atol=1e-12, dense_output=True)
        g0 = tilt_design_state(X0)
        z0 = np.array([g0[2], g0[3], g0[4], r.v[k, 0], g0[5], g0[6], g0[7], r.v[k, 1]])
        u0 = np.array([K_lon @ z0, -(K_lat @ z0)])
        for tau in np.linspace(0.0, h, 5):
            X = sol.sol(tau)
            f = plant.rhs(X, T, w)
            g = tilt_design_state(X)
            z = np.array([g[2], g[3], g[4], r.v[k, 0], g[5], g[6], g[7], r.v[k, 1]])
            u = np.array([K_lon @ z, -(K_lat @ z)])
            worst["rate"] = np.maximum(worst["rate"], np.abs(_tilt_accel(X, f[9:12]) - u))
            if tau > 0.0:
                worst["held"] = np.maximum(worst["held"], np.abs(_tilt_accel(X, f[9:12]) - u0) / (drift * tau))
            worst["yaw"] = max(worst["yaw"], abs(f[11] + loop.k_psi * X[8] + loop.k_r * X[11]))
            R = np.array(tilt_coordinates(X)[4])
            Kw = R @ np.diag([PARAMS.d_x, PARAMS.d_y, 0.0]) @ R.T @ np.array([w[0], w[1], 0.0])
            a_z = loop.k_z * (loop.z_ref - X[2]) - loop.k_vz * X[5]
            worst["vertical"] = max(worst["vertical"], abs(f[5] - a_z - Kw[2]))
    assert np.all(worst["rate"] <= np.array(info["rate_channel_rad_s2"]))
    # Against the law held from the sample (the design model's own): at most D tau.
    # (paper-c uses about 0.5 % of it: D is the sup over the whole region, reached near its
    # corners, tests/quadrotor/test_sampled_loop.py's first test.)
    assert np.all(worst["held"] <= 1.0) and np.max(worst["held"]) > 1e-3
    assert worst["yaw"] <= info["yaw_input_rad_s2"] and worst["vertical"] <= info["vertical_input_mps2"]
    assert np.max(worst["rate"]) > 0.05 * max(info["rate_channel_rad_s2"])  # the flight is no hover


def test_the_held_design_model_predicts_the_sampled_rigid_body_within_its_reach(sampled_design) -> None:  # noqa: ANN001
    """Along a governed 1 kHz flight in vertex wind steps, each sample's design state against the
    held design model's prediction from the one before: the residual lies in the reach ``W`` the
    sets were computed with (support in every coordinate direction and 200 random ones), and it
    uses a real share of it. The continuous loop's model misses the same states by more."""
    from refgov.quadrotor import robust
    from refgov.quadrotor.closed_loop import design_system
    from refgov.quadrotor.robust_model import sampled_design_system
    from refgov.quadrotor.tilt_loop import tilt_design_state

    r, _, _ = _governed_flight(sampled_design, seed=4)
    h = inner_period(PARAMS, SPEC.inner_rate_hz)
    A = sampled_design_system(PARAMS, None, h)
    W = robust._reach(PARAMS, sampled_design.robust.bounds, PARAMS.Ts)
    assert sampled_design.robust.bounds.held_period == h
    g = np.array([tilt_design_state(X) for X in r.native_states])
    z = np.column_stack([g[:, 2], g[:, 3], g[:, 4], r.v[:, 0], g[:, 5], g[:, 6], g[:, 7], r.v[:, 1]])
    moving = [0, 1, 2, 4, 5, 6]  # the references' rows are the governor's, not the flow's
    residual = (z[1:] - z[:-1] @ A.T)[:, moving]
    rng = np.random.default_rng(9)
    directions = np.vstack([np.eye(8), -np.eye(8), rng.standard_normal((200, 8))])
    directions[:, [3, 7]] = 0.0
    directions = directions[np.any(directions != 0.0, axis=1)]
    support = W.support(directions)
    use = directions[:, moving] @ residual.T / support[:, None]
    assert np.all(use <= 1.0), float(np.max(use))
    assert np.max(use) > 0.1
    continuous = (z[1:] - z[:-1] @ design_system(PARAMS).T)[:, moving]
    print("largest use of W:", float(np.max(use)), "; rate residuals, held / continuous model:",
          np.max(np.abs(residual), axis=0), np.max(np.abs(continuous), axis=0))
    assert np.all(np.max(np.abs(continuous[:, [2, 5]]), axis=0) > 1.5 * np.max(np.abs(residual[:, [2, 5]]), axis=0))
