"""The tilt inner loop and its robust design at the paper's 25 deg in 2 m/s of wind, against
brute force: the exact linearisation, the geometry of its rows, sampled residuals against the
derived bounds, invariance under vertex disturbances, and rigid-body flights."""

from __future__ import annotations

import math

import numpy as np
import pytest

from refgov.base.errors import ConfigError
from refgov.flight.plants import make_plant, plant_options
from refgov.quadrotor.config import ScenarioOverrides
from refgov.flight.wind import make_wind
from refgov.jobs.runs import run_scenario
from refgov.quadrotor.closed_loop import design_system
from refgov.quadrotor.control import wrench_polynomial
from refgov.quadrotor.design import design_envelope
from refgov.quadrotor.disturbance import DisturbanceSpec
from refgov.quadrotor.model import design_state
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.robust import _reach
from refgov.quadrotor.robust_tilt import _polygon_rows, _thrust_rows, tilt_gains
from refgov.quadrotor.thrust import mixing_matrix
from refgov.quadrotor.tilt_loop import rotation_zyx, tilt_coordinates, tilt_design_state
from refgov.quadrotor.tilt_mismatch import tilt_bounds

PARAMS = QuadrotorParameters()
SPEC = DisturbanceSpec(wind_max=(2.0, 2.0), model_mismatch="nonlinear", inner_loop="tilt",
                       rate_max_deg_s=75.0, speed_max_mps=3.0)
OMEGA = SPEC.rate_max


def _design_monomials(z: np.ndarray) -> np.ndarray:
    """The 11 monomials of the design wrench (refgov.quadrotor.model.MONOMIALS) at z (8,)."""
    return np.array((1.0, *z, z[1] * z[0], z[5] * z[4]))


def _random_native(rng: np.random.Generator, psi_bar: float = 0.4) -> np.ndarray:
    X = np.zeros(12)
    X[2] = rng.uniform(-0.2, 0.2)
    X[3:6] = rng.uniform(-3.0, 3.0, 3)
    X[6:8] = rng.uniform(-PARAMS.theta_max, PARAMS.theta_max, 2)
    X[8] = rng.uniform(-psi_bar, psi_bar)
    X[9:12] = rng.uniform(-OMEGA, OMEGA, 3)
    return X


# ---------------------------------------------------------------------------- the law
def test_tilt_coordinates_are_the_thrust_axis_tangents() -> None:
    """``t = (n_x, n_y) / n_z`` with ``n = R e_3``: ``t_x = cos(psi) tan(theta) + sin(psi)
    tan(phi) / cos(theta)``, ``t_y = sin(psi) tan(theta) - cos(psi) tan(phi) / cos(theta)``."""
    rng = np.random.default_rng(1)
    for _ in range(200):
        X = _random_native(rng, psi_bar=math.pi)
        phi, theta, psi = X[6:9]
        t, t_dot, n, *_ = tilt_coordinates(X)
        tx = math.cos(psi) * math.tan(theta) + math.sin(psi) * math.tan(phi) / math.cos(theta)
        ty = math.sin(psi) * math.tan(theta) - math.cos(psi) * math.tan(phi) / math.cos(theta)
        np.testing.assert_allclose(t, [tx, ty], rtol=0, atol=1e-12)
        # t' is the time derivative of t along the Euler kinematics (central difference).
        h = 1e-6
        kin = lambda Y: np.concatenate([np.zeros(6), _euler_rates(Y), np.zeros(3)])  # noqa: E731
        d = (tilt_coordinates(X + h * kin(X))[0] - tilt_coordinates(X - h * kin(X))[0]) / (2 * h)
        np.testing.assert_allclose(t_dot, d, rtol=0, atol=1e-7)
    assert np.array_equal(tilt_design_state(np.zeros(12)), np.zeros(8))


def _euler_rates(X: np.ndarray) -> np.ndarray:
    phi, theta = X[6], X[7]
    p, q, r = X[9:12]
    return np.array([p + (q * math.sin(phi) + r * math.cos(phi)) * math.tan(theta),
                     q * math.cos(phi) - r * math.sin(phi),
                     (q * math.sin(phi) + r * math.cos(phi)) / math.cos(theta)])


def test_the_tilt_loop_makes_the_design_models_angle_and_rate_channels_exact() -> None:
    """On the rigid body (NonlinearPlant.rhs under the commanded, unsaturated thrusts),
    ``t'' = (u_lon, -u_lat)`` with the paper's torque laws (Eqs. 19, 29) on the tilt state, for
    any yaw; the paper's loop does not have that property (the check can fail)."""
    rng = np.random.default_rng(2)
    W = wrench_polynomial(PARAMS).coefficients
    Minv = np.linalg.inv(mixing_matrix(PARAMS))
    worst = {"tilt": 0.0, "paper": 0.0}
    for loop in worst:
        plant = make_plant("nonlinear", PARAMS, inner_loop=loop)
        for _ in range(300):
            X = _random_native(rng)
            v = rng.uniform(-3.0, 3.0, 2)
            f = plant.rhs(X, Minv @ plant.commanded_wrench(X, v))
            h = 1e-6
            t_ddot = (tilt_coordinates(X + h * f)[1] - tilt_coordinates(X - h * f)[1]) / (2 * h)
            t, t_dot, *_ = tilt_coordinates(X)
            z = np.array([X[3], t[0], t_dot[0], v[0], X[4], -t[1], -t_dot[1], v[1]])
            Wd = W @ _design_monomials(z)
            err = max(abs(t_ddot[0] - Wd[2] / PARAMS.J_yy), abs(-t_ddot[1] - Wd[1] / PARAMS.J_xx))
            worst[loop] = max(worst[loop], err)
    assert worst["tilt"] < 1e-5
    assert worst["paper"] > 1.0


def test_the_tilt_loop_rejects_options_it_does_not_have() -> None:
    with pytest.raises(ConfigError, match="tilt"):
        make_plant("nonlinear", PARAMS, inner_loop="tilt", thrust_law="eq10")
    with pytest.raises(ConfigError, match="inner_loop"):
        make_plant("nonlinear", PARAMS, inner_loop="geometric")
    assert plant_options("nonlinear", SPEC) == {"inner_loop": "tilt"}
    assert plant_options("design", SPEC) == {}
    assert plant_options("nonlinear", None) == {}


# ---------------------------------------------------------------------------- the rows' geometry
def test_the_rate_disc_keeps_the_body_rates() -> None:
    """``|(p, q)|_2 <= |t'|_2`` at every attitude of the envelope and any yaw (the gnomonic
    map's singular values are at least 1)."""
    rng = np.random.default_rng(3)
    ratios = []
    for _ in range(8000):
        X = _random_native(rng, psi_bar=math.pi)
        _, t_dot, *_ = tilt_coordinates(X)
        ratios.append(np.linalg.norm(t_dot) / math.hypot(X[9], X[10]))
    assert min(ratios) >= 1.0 - 1e-12


def test_the_tilt_polygon_keeps_euler_pitch_and_roll_for_every_yaw_within_its_bound() -> None:
    """Points of the polygon (its boundary included, along random directions), at any yaw
    ``|psi| <= psi_bar``: the Euler angles they mean are within 25 deg."""
    rng = np.random.default_rng(4)
    a_max = min(PARAMS.theta_max, PARAMS.phi_max)
    for psi_bar in (0.17, 0.5, 1.0):
        H, h = _polygon_rows(math.tan(a_max), psi_bar)
        worst = 0.0
        for _ in range(2000):
            d = rng.normal(size=2)
            d /= np.linalg.norm(d)
            row = H[:, 1] * d[0] - H[:, 5] * d[1]  # rows over (t_x, t_y) = (z_1, -z_5)
            scale = np.min(h[row > 0] / row[row > 0]) * (1.0 if rng.random() < 0.5 else rng.random())
            t = scale * d
            psi = rng.uniform(-psi_bar, psi_bar) if psi_bar < math.pi / 4 else rng.uniform(-math.pi, math.pi)
            # Rz(-psi) t = (tan(theta), -tan(phi) / cos(theta))
            c, s = math.cos(psi), math.sin(psi)
            u = (c * t[0] + s * t[1], -s * t[0] + c * t[1])
            theta = math.atan(u[0])
            phi = math.atan(-u[1] * math.cos(theta))
            worst = max(worst, abs(theta), abs(phi))
            R = rotation_zyx(phi, theta, psi)
            np.testing.assert_allclose(R[:2, 2] / R[2, 2], t, rtol=0, atol=1e-12)
        assert worst <= a_max + 1e-12
        assert worst > 0.95 * a_max  # the boundary was reached: the check could fail


# ---------------------------------------------------------------------------- the bounds
@pytest.mark.parametrize("PARAMS", [PARAMS, PARAMS.replace(J_xx=0.0021, J_yy=0.0029, d_y=0.3)],
                         ids=["default", "asymmetric"])
def test_sampled_residuals_stay_within_the_derived_bounds(PARAMS) -> None:  # noqa: N803
    """States drawn inside the region the bounds are derived for (corners often): the rigid
    body's velocity-channel residuals and its commanded thrusts' excess over the thrust rows'
    polynomials (with the vertex terms) never exceed the bounds, and they use a good part of
    them (the test has teeth). Also on a vehicle with unequal roll and pitch inertia, where the
    yaw torque carries the gyroscopic ``p q (J_yy - J_xx)``."""
    rng = np.random.default_rng(5)
    gains = tilt_gains()
    speeds = (3.4, 3.4)
    fb = tilt_bounds(PARAMS, OMEGA, SPEC.wind_max, speeds, gains)
    reg = fb.region
    plant = make_plant("nonlinear", PARAMS, inner_loop="tilt")
    loop = plant.inner
    Minv = np.linalg.inv(mixing_matrix(PARAMS))
    rows, _ = _thrust_rows(PARAMS, fb)
    worst = {"vx": 0.0, "vy": 0.0, "up": np.zeros(4), "down": np.zeros(4)}

    def draw(bound: float, corner: bool) -> float:
        x = rng.uniform(-bound, bound)
        return math.copysign(bound, x) if corner and rng.random() < 0.7 else x

    checked = 0
    for k in range(6000):
        corner = k % 2 == 0
        th, ph = draw(PARAMS.theta_max, corner), draw(PARAMS.phi_max, corner)
        ang, rad = rng.uniform(0, 2 * math.pi), OMEGA * (1.0 if corner else math.sqrt(rng.random()))
        pr, q = rad * math.cos(ang), rad * math.sin(ang)
        # psi and r together within the yaw loop's bounds (|r'| <= yaw_accel), as in the region.
        for _ in range(100):
            ps, r = draw(reg.psi, corner), draw(reg.r, corner)
            if abs(-gains.k_psi * ps - gains.k_r * r) <= fb.yaw_accel:
                break
        else:
            continue
        vz, a_z = draw(reg.vz, corner), draw(reg.az, corner)
        X = np.array([0, 0, loop.z_ref - (a_z + loop.k_vz * vz) / loop.k_z, draw(speeds[0], corner),
                      draw(speeds[1], corner), vz, ph, th, ps, pr, q, r])
        w = (draw(SPEC.wind_max[0], corner), draw(SPEC.wind_max[1], corner))
        v = rng.uniform(-3.0, 3.0, 2)
        T = Minv @ loop.wrench(X, v)
        f = plant.rhs(X, T, w)
        t, t_dot, *_ = tilt_coordinates(X)
        z = np.array([X[3], t[0], t_dot[0], v[0], X[4], -t[1], -t_dot[1], v[1]])
        worst["vx"] = max(worst["vx"], abs(f[3] - (PARAMS.g * z[1] - PARAMS.d_x * (z[0] - w[0]))))
        worst["vy"] = max(worst["vy"], abs(f[4] - (-PARAMS.g * z[5] - PARAMS.d_y * (z[4] - w[1]))))
        mono13 = np.concatenate([_design_monomials(z), [z[1] ** 2, z[5] ** 2]])
        for i in range(4):
            polys = [poly @ mono13 for j, poly in rows if j == i]
            worst["up"][i] = max(worst["up"][i], T[i] - max(polys))
            worst["down"][i] = max(worst["down"][i], min(polys) - T[i])
        checked += 1
    assert checked > 5000
    assert worst["vx"] <= fb.vx and worst["vy"] <= fb.vy
    assert np.all(worst["up"] <= fb.eta_up) and np.all(worst["down"] <= fb.eta_down)
    assert worst["vx"] > 0.5 * fb.vx and worst["vy"] > 0.5 * fb.vy
    assert np.min(worst["down"] / fb.eta_down) > 0.3


# ---------------------------------------------------------------------------- the design
@pytest.fixture(scope="module")
def tilt_design(shared_tilt_design):  # noqa: ANN001, ANN201 - the run's one design of SPEC
    assert shared_tilt_design.robust.spec == SPEC and shared_tilt_design.params == PARAMS
    return shared_tilt_design


def test_a_robust_design_exists_at_25_deg_in_2_mps_of_wind(tilt_design) -> None:
    """The paper's envelope (25 deg, thrust band) with 2 m/s of wind on both axes, the rigid
    body's mismatch included: both sets exist and hold the origin with margin."""
    info = tilt_design.robust
    assert PARAMS.theta_max == pytest.approx(math.radians(25.0), rel=1e-12)
    assert info.spec.inner_loop == "tilt" and info.spec.wind_max == (2.0, 2.0)
    assert info.worst_margin_Z > 0.05 and info.worst_margin_Z1 > 0.05
    assert tilt_design.Z.contains(np.zeros((1, 8)))[0]
    # The region's speeds the bounds assumed hold between samples, within the speed rows.
    assert max(info.margins["speeds_mps"]) <= 3.0 * 1.05


def _flown_states(run) -> np.ndarray:
    r = run.result
    return design_state(r.design_states, r.v)


def test_the_tilt_set_is_invariant_under_vertex_disturbances(tilt_design) -> None:
    """From states of ``O`` a governed rigid-body flight visited, one step of the design model
    plus vertices of the sampled disturbance set stays in ``O``."""
    rng = np.random.default_rng(6)
    run = run_scenario("paper-c", PARAMS, design=tilt_design, plant="nonlinear", wind="steps:2",
                       seed=1, with_ungoverned=False, overrides=ScenarioOverrides(duration=6.0))
    Z = _flown_states(run)
    O = tilt_design.Z
    assert np.all(O.contains(Z))
    A = design_system(PARAMS)
    W = _reach(PARAMS, tilt_design.robust.bounds, PARAMS.Ts)
    for z in Z[rng.choice(len(Z), 150, replace=False)]:
        signs = rng.choice([-1.0, 1.0], size=(20, W.generators.shape[1]))
        assert np.all(O.contains((A @ z)[None, :] + W.center + signs @ W.generators.T))


@pytest.mark.parametrize(("scenario", "wind", "seed"), [
    ("paper-c", "steps:2", 3), ("lemniscate", "constant:2,-2", 4),
])
def test_rigid_body_flights_keep_the_envelope(tilt_design, scenario: str, wind: str, seed: int) -> None:
    """The rigid body flown by the tilt loop, governed by the tilt design, in winds at and
    within the bound: no violating sample, none between samples (dense output), no step outside
    the set, and the Euler angles within 25 deg at every point."""
    flown = make_wind(wind, seed=seed, duration=8.0, sample_time=PARAMS.Ts, vertices=True) \
        if wind.startswith("steps") else wind
    run = run_scenario(scenario, PARAMS, design=tilt_design, plant="nonlinear", wind=flown,
                       seed=seed, with_ungoverned=False, overrides=ScenarioOverrides(duration=8.0))
    s = run.summary
    assert s["violations"] == 0 and s["max_intersample_violation"] == 0.0
    assert s["inadmissible_steps"] == 0
    _, dense = run.result.intersample(10)
    assert np.max(np.abs(dense[..., [3, 6]])) <= PARAMS.theta_max
    assert run.result.plant == "nonlinear" and run.result.design_states is not None
    assert s["inner_loop"] == "tilt"


# ---------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(("table", "key"), [
    ({"model_mismatch": "nonlinear", "inner_loop": "geometric"}, "inner_loop"),
    ({"inner_loop": "tilt"}, "inner_loop"),  # the loop matters only with the rigid body's mismatch
    ({"model_mismatch": "nonlinear", "speed_max_mps": 3.0}, "speed_max_mps"),
    ({"model_mismatch": "nonlinear", "inner_loop": "tilt", "speed_max_mps": 0.0}, "speed_max_mps"),
    ({"model_mismatch": "nonlinear", "inner_loop": "tilt", "speed_max_mps": float("inf")}, "speed_max_mps"),
    ({"model_mismatch": "nonlinear", "inner_loop": "tilt", "speed_max_mps": "3"}, "speed_max_mps"),
    ({"model_mismatch": "nonlinear", "inner_loop": "tilt", "coning_max": 0.5}, "coning_max"),
])
def test_bad_tilt_tables_name_the_key(table, key: str) -> None:
    with pytest.raises(ConfigError, match=key):
        DisturbanceSpec.from_mapping(table)


def test_the_tilt_keys_round_trip_and_leave_old_fingerprints_alone() -> None:
    assert DisturbanceSpec.from_mapping(SPEC.to_dict()) == SPEC
    old = DisturbanceSpec(wind_max=(1.0, 1.0), model_mismatch="nonlinear")
    assert "inner_loop" not in old.to_dict() and "speed_max_mps" not in old.to_dict()
    assert SPEC.fingerprint() != DisturbanceSpec(**{**SPEC.to_dict(), "inner_loop": "paper",
                                                    "speed_max_mps": None}).fingerprint()
    assert "inner_loop = tilt" in SPEC.describe() and "speed_max_mps = 3" in SPEC.describe()


def test_the_cli_refuses_a_bad_inner_loop_in_one_line(tmp_path, capsys) -> None:
    from refgov.cli import main

    config = tmp_path / "bad.toml"
    config.write_text('[disturbance]\nmodel_mismatch = "nonlinear"\ninner_loop = "tilted"\n', encoding="utf-8")
    out = tmp_path / "out"
    rc = main(["design", "--config", str(config), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "inner_loop" in err[0] and "tilted" in err[0]
    assert not out.exists()


def test_a_tilt_design_that_does_not_exist_says_by_how_much(cache_dir) -> None:
    """Without the speed rows the drag rotated by the yaw grows with the top speed: no set, and
    the message names the largest scale of the disturbance that would fit and what to lower."""
    from refgov.base.errors import DisturbanceTooLargeError

    spec = DisturbanceSpec(wind_max=(2.0, 2.0), model_mismatch="nonlinear", inner_loop="tilt",
                           rate_max_deg_s=75.0)
    with pytest.raises(DisturbanceTooLargeError, match="speed_max_mps") as info:
        design_envelope(PARAMS, disturbance=spec, cache=False)
    assert 0.5 < info.value.largest_scale < 1.0


def test_a_tilt_limit_is_kept_exactly_in_the_tilt_coordinates() -> None:
    """With ``tilt_max_deg``, the rows keep ``|t|_2 <= tan(tilt)``: every point of their polygon
    (boundary included) is a thrust axis within the tilt limit, whatever the yaw."""
    from refgov.quadrotor.robust_tilt import _true_tilt_rows

    params = PARAMS.replace(tilt_max_deg=20.0)
    H, h = _true_tilt_rows(params)
    assert H.shape == (16, 8) and _true_tilt_rows(PARAMS)[0].shape == (0, 8)
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(3000):
        d = rng.normal(size=2)
        d /= np.linalg.norm(d)
        row = H[:, 1] * d[0] + H[:, 5] * d[1]
        z15 = np.min(h[row > 0] / row[row > 0]) * d            # on the boundary
        t = np.array([z15[0], -z15[1]])
        psi = rng.uniform(-math.pi, math.pi)
        c, s = math.cos(psi), math.sin(psi)
        u = (c * t[0] + s * t[1], -s * t[0] + c * t[1])       # Rz(-psi) t
        theta = math.atan(u[0])
        phi = math.atan(-u[1] * math.cos(theta))
        worst = max(worst, math.acos(math.cos(theta) * math.cos(phi)))
    assert worst <= math.radians(20.0) + 1e-12
    assert worst > math.radians(20.0) * math.cos(math.pi / 16) - 1e-12


def test_the_yaw_torque_bound_covers_the_gyroscopic_term() -> None:
    """The tilt loop's ``tau_3`` at states with ``|r'| <= sup|r'|`` and ``|p|, |q| <= omega``
    stays within :func:`yaw_torque_bound`, and on a vehicle with ``J_xx != J_yy`` exceeds the
    ``J_zz sup|r'|`` part alone (so that part would not be a bound)."""
    from refgov.quadrotor.tilt_mismatch import yaw_torque_bound

    params = PARAMS.replace(J_xx=0.0021, J_yy=0.0029)
    fb = tilt_bounds(params, OMEGA, SPEC.wind_max, (3.0, 3.0), tilt_gains())
    loop = make_plant("nonlinear", params, inner_loop="tilt").inner
    rng = np.random.default_rng(8)
    worst = 0.0
    for _ in range(3000):
        X = _random_native(rng, psi_bar=fb.region.psi)
        X[9:11] = OMEGA * rng.choice([-1.0, 1.0], 2) * rng.uniform(0.9, 1.0, 2)
        r_dot = rng.uniform(-fb.yaw_accel, fb.yaw_accel)
        X[11] = (-loop.k_psi * X[8] - r_dot) / loop.k_r  # a yaw rate giving that r'
        worst = max(worst, abs(loop.wrench(X, np.zeros(2))[3]))
    bound = yaw_torque_bound(params, fb.yaw_accel, fb.region.rate)
    assert worst <= bound
    assert worst > params.J_zz * fb.yaw_accel


def test_the_tilt_design_exports_with_its_state_named(tilt_design, tmp_path) -> None:
    """The C header and manifest of a tilt design name its state in the tilt coordinates."""
    from refgov.export.c import generate_c

    header = generate_c(tilt_design, precision="float64").header
    assert "measured state [v_x, t_x, t_x', v_y, -t_y, -t_y']" in header
    assert "NOT Euler angles" in header
