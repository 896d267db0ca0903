"""crazyflow's Crazyflie as a plant: its vehicle read from its parameters, Eq. (32) on its model,
the wind through its disturbance force, the records recomputed from its own states, and SciPy in
this process untouched (crazyflow runs in a child process)."""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from refgov.base.errors import ConfigError
from refgov.base.extras import available
from refgov.flight.plants import crazyflow_plant, make_plant
from refgov.flight.plants.crazyflow_plant import CF_ORDER, crazyflie_fields, vehicle_mismatch
from refgov.flight.plants.nonlinear import InnerLoop
from refgov.flight.simulation import simulate
from refgov.flight.wind import make_wind
from refgov.quadrotor.config import load_config
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import mixing_matrix

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
#: A made-up first-principles vehicle (crazyflow's keys), for the tests that need no crazyflow.
FAKE = {
    "mass": 0.05, "J": np.diag([2e-5, 3e-5, 4e-5]), "L": np.array([0.04]), "thrust_max": 0.2,
    "rpm2thrust": np.array([0.0, -1e-7, 3e-10]), "rpm2torque": np.array([0.0, 1e-9, 2e-12]),
    "drag_matrix": np.diag([-0.02, -0.03, -0.01]), "gravity_vec": np.array([0.0, 0.0, -9.8]),
}  # fmt: skip


def test_fields_from_crazyflow_parameters() -> None:
    f = crazyflie_fields(FAKE)
    hover = 0.05 * 9.8 / 4
    w = (1e-7 + math.sqrt(1e-14 + 4 * 3e-10 * hover)) / (2 * 3e-10)  # 3e-10 w^2 - 1e-7 w = hover
    assert 3e-10 * w * w - 1e-7 * w == pytest.approx(hover, rel=1e-12)
    assert f["rho"] == pytest.approx((1e-9 * w + 2e-12 * w * w) / hover, rel=1e-12)
    assert f["l"] == pytest.approx(0.04 * math.sqrt(2), rel=1e-15)
    assert (f["m"], f["J_yy"], f["T_max"], f["g"], f["layout"]) == (0.05, 3e-5, 0.2, 9.8, "x")
    assert f["d_x"] == pytest.approx(0.4, rel=1e-12) and f["d_y"] == pytest.approx(0.6, rel=1e-12)


def test_a_vehicle_unlike_crazyflows_is_named_field_by_field() -> None:
    f = crazyflie_fields(FAKE)
    same = QuadrotorParameters.from_mapping({**f, "T_max": 0.2})
    assert vehicle_mismatch(same, FAKE) == []
    heavier = same.replace(m=0.05 * (1 + 1e-5))
    assert vehicle_mismatch(heavier, FAKE) == ["m = 0.0500005 (crazyflow's 0.05)"]
    assert vehicle_mismatch(same.replace(m=0.05 * (1 + 1e-7)), FAKE) == []  # within MATCH_RTOL
    assert vehicle_mismatch(same.replace(layout="plus"), FAKE)[0].startswith("layout 'plus'")


def test_missing_crazyflow_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(crazyflow_plant, "available", lambda module: False)
    monkeypatch.setattr(crazyflow_plant, "_WORKERS", {})
    with pytest.raises(ConfigError, match=r"^The 'crazyflow' plant needs crazyflow.*pip install 'refgov\[crazyflow\]'\.$"):
        make_plant("crazyflow", QuadrotorParameters(layout="x"))


@pytest.fixture(scope="module")
def crazyflie() -> QuadrotorParameters:
    """The example vehicle; the tests that use it fly crazyflow (the extra refgov[crazyflow]),
    which is never imported here (so no importorskip)."""
    if not available("crazyflow"):
        pytest.skip("crazyflow is not installed: pip install 'refgov[crazyflow]'")
    return QuadrotorParameters.from_toml(EXAMPLES / "crazyflie.toml")


@pytest.fixture(scope="module")
def plant(crazyflie: QuadrotorParameters):  # noqa: ANN201
    return make_plant("crazyflow", crazyflie)


def test_the_example_is_crazyflows_vehicle_and_another_is_refused(plant, crazyflie) -> None:  # noqa: ANN001
    assert vehicle_mismatch(crazyflie, plant.crazyflow_params) == []
    with pytest.raises(ConfigError, match=r"^The vehicle is not crazyflow's cf2x_L250: m = 0\.61 \(crazyflow's 0\.0328\)"):
        make_plant("crazyflow", QuadrotorParameters(layout="x"))
    make_plant("crazyflow", crazyflie.replace(m=0.03), allow_mismatch=True)  # explicit: flown anyway
    with pytest.raises(ConfigError, match="Bad option for the 'crazyflow' plant"):
        make_plant("crazyflow", crazyflie, no_such_option=1)
    with pytest.raises(ConfigError, match=r"'freq' = 250 Hz must make Ts \* freq a whole number"):
        make_plant("crazyflow", crazyflie, freq=250)


def test_the_example_files_are_what_the_script_writes(plant, crazyflie) -> None:  # noqa: ANN001
    from refgov.flight.crazyflie import crazyflie_vehicle, scaled_scenarios
    from refgov.quadrotor.config import read_config

    assert QuadrotorParameters.from_mapping(crazyflie_vehicle(plant.crazyflow_params)) == crazyflie
    for name, tables in scaled_scenarios(crazyflie).items():
        cfg = read_config(EXAMPLES / f"crazyflie-{name}.toml")
        assert cfg.params == crazyflie
        assert list(cfg.overrides.start_offset) == tables["scenario"]["start_offset"]
        flat = cfg.overrides.trajectory.flat(np.array([0.0, 0.7]))
        from refgov.quadrotor.trajectory_config import trajectory_from_mapping

        np.testing.assert_array_equal(flat.pos, trajectory_from_mapping(tables["trajectory"]).flat(np.array([0.0, 0.7])).pos)


def test_eq_32_on_crazyflows_own_dynamics(plant, crazyflie) -> None:  # noqa: ANN001
    """Our rotor thrusts, renumbered and turned into rotor speeds, give crazyflow's dynamics the
    collective and the roll/pitch torques of M_eff T exactly, and the yaw torque of its own curve."""
    M = mixing_matrix(crazyflie)
    k0, k1, k2 = plant.crazyflow_params["rpm2thrust"].reshape(-1)
    c0, c1, c2 = plant.crazyflow_params["rpm2torque"].reshape(-1)
    yaw_sign = plant.crazyflow_params["mixing_matrix"][2]
    for T in np.random.default_rng(29).uniform(0.03, crazyflie.T_max, (3, 4)):
        W = plant.crazyflow_wrench(T)
        np.testing.assert_allclose(W[:3], (M @ T)[:3], rtol=1e-9, atol=1e-12)
        Tcf = T[list(CF_ORDER)]
        rpm = (-k1 + np.sqrt(k1 * k1 - 4 * k2 * (k0 - Tcf))) / (2 * k2)
        np.testing.assert_allclose(W[3], yaw_sign @ (c0 + c1 * rpm + c2 * rpm**2), rtol=1e-9, atol=1e-15)
        assert np.sign(W[3]) == np.sign((M @ T)[3])  # the spin directions match Eq. (33)'s
    hover = np.full(4, crazyflie.hover_thrust)
    np.testing.assert_allclose(plant.crazyflow_wrench(hover), [4 * crazyflie.hover_thrust, 0, 0, 0], atol=1e-12)


def test_a_flight_is_judged_on_crazyflows_own_states(plant, crazyflie) -> None:  # noqa: ANN001
    _, over = load_config(EXAMPLES / "crazyflie-paper-b.toml")
    traj = over.trajectory
    s0 = np.zeros(8)
    s0[:2] = np.asarray(traj.flat(0.0).pos) + np.asarray(over.start_offset)
    res = simulate(crazyflie, traj, s0, 0.5, None, plant=plant)
    rec = res.record
    N = len(res.t)
    assert rec.native_states.shape == (N, 17) and rec.substeps[0].shape == (N * (plant.n_inner - 1), 8)
    np.testing.assert_allclose(np.linalg.norm(rec.native_states[:, 6:10], axis=1), 1.0, atol=1e-9)
    # The rotors start at hover speed: the first applied thrusts are the hover thrust.
    np.testing.assert_allclose(rec.applied[0], crazyflie.hover_thrust, rtol=1e-9)
    # The commanded thrusts are our inner loop's at crazyflow's attitude (its quaternion, ZYX).
    inner = InnerLoop(crazyflie, z_ref=1.0)
    Minv = np.linalg.inv(mixing_matrix(crazyflie))
    from scipy.spatial.transform import Rotation

    for k in (0, N // 2, N - 1):
        n = rec.native_states[k]
        psi, theta, phi = Rotation.from_quat(n[6:10]).as_euler("ZYX")
        X = np.concatenate((n[0:6], [phi, theta, psi], n[10:13]))
        np.testing.assert_allclose(rec.thrusts[k], Minv @ inner.wrench(X, res.v[k]), rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(res.s[k], X[[0, 1, 3, 7, 10, 4, 6, 9]], rtol=1e-9, atol=1e-12)
    assert np.max(np.abs(res.s[:, 3])) > 0.02  # it did fly: pitched towards the reference


def test_the_wind_is_the_papers_air_relative_drag(crazyflie) -> None:  # noqa: ANN001
    wind = make_wind("constant:0.8,-0.5", duration=1.0)
    p = make_plant("crazyflow", crazyflie, wind=wind)
    p.reset(np.zeros(8))
    p.advance(np.zeros(2), crazyflie.Ts)
    taus, s, _ = p.last_interval.substeps
    # At rest and level the inner loop commands hover, so crazyflow's first (Euler) step moves
    # the drone by the wind force alone: v = dt d (w) per axis, the paper's -m D (v - w) at v = 0.
    dt = taus[0]
    np.testing.assert_allclose([s[0, 2], s[0, 5]], [dt * crazyflie.d_x * 0.8, -dt * crazyflie.d_y * 0.5],
                               rtol=1e-9, atol=1e-15)
    rec = p.record(None, None)
    assert rec.wind_spec == "constant:0.8,-0.5" and rec.max_wind_mps == pytest.approx(0.8, rel=1e-12)


def test_crazyflow_stays_out_of_this_process(plant) -> None:  # noqa: ANN001
    """crazyflow and JAX run in the child process: SciPy's mode here is the one it started with,
    and MuJoCo's log goes to the child's own folder, not to this one."""
    folder = Path(plant._worker._dir.name)
    assert folder != Path.cwd() and (folder / "MUJOCO_LOG.TXT").exists()
    assert "crazyflow" not in sys.modules and "jax" not in sys.modules
    from scipy._lib import _array_api

    assert os.environ.get("SCIPY_ARRAY_API") in (None, "0", "")
    assert not _array_api.SCIPY_ARRAY_API


def test_campaigns_fly_crazyflow_through_simulate(monkeypatch: pytest.MonkeyPatch) -> None:
    from refgov.jobs.campaign import CampaignSpec
    from refgov.jobs.campaign import spec as spec_mod

    fields = {k: v for k, v in crazyflie_fields(FAKE).items()}
    monkeypatch.setattr(spec_mod, "available", lambda module: True)
    spec = CampaignSpec.from_mapping({"count": 2, "plants": ["nonlinear", "crazyflow"], "parameters": fields})
    assert [(f.plant, f.implementation) for f in spec.flights()[:2]] == [("nonlinear", "compiled"),
                                                                          ("crazyflow", "reference")]
    monkeypatch.setattr(spec_mod, "available", lambda module: module != "crazyflow")
    with pytest.raises(ConfigError, match=r"names 'crazyflow', which is not installed: pip install 'refgov\[crazyflow\]'"):
        CampaignSpec.from_mapping({"plants": ["crazyflow"], "parameters": fields})


class _Point:
    """A reference that stays at one point (for crazyflow's own controller at hover)."""

    def flat(self, t):  # noqa: ANN001, ANN201
        from refgov.quadrotor.flat_output import FlatOutput

        t = np.asarray(t, dtype=float)
        pos = np.broadcast_to([0.3, -0.2], t.shape + (2,)).copy()
        zero = np.zeros_like(pos)
        return FlatOutput(pos, zero, zero, zero, zero)


def test_crazyflows_own_controller_holds_a_point(crazyflie) -> None:  # noqa: ANN001
    from refgov.flight.plants.crazyflow_plant import fly_crazyflow_controller

    s0 = np.array([0.3, -0.2, 0, 0, 0, 0, 0, 0])
    out = fly_crazyflow_controller(crazyflie, _Point(), s0, 0.2)
    assert out["samples"] == 20 and out["violations"] == 0
    assert out["rms_tracking_error_m"] < 1e-3 and out["max_tilt_deg"] < 0.5
    # Its rotor commands stay near the hover thrust (within crazyflow's clip) while it holds.
    assert abs(out["max_rotor_thrust_N"] - crazyflie.hover_thrust) < 0.2 * crazyflie.hover_thrust


def test_rotor_time_constants_linearise_crazyflows_rotor_model() -> None:
    from refgov.flight.crazyflie import rotor_time_constants

    cf = {"rpm2thrust": np.array([0.0, 0.0, 1e-9]), "rotor_dyn_coef": np.array([5.0, 1e-4, 2.0, 3e-4])}
    w = math.sqrt(0.1 / 1e-9)  # 1e-9 w^2 = 0.1 N
    up, down = rotor_time_constants(cf, 0.1)
    assert up == pytest.approx(1 / (5.0 + 2e-4 * w), rel=1e-12)
    assert down == pytest.approx(1 / (2.0 + 6e-4 * w), rel=1e-12)
    # The derivative of w' = a1 (c - w) + a2 (c^2 - w^2) in c at c = w, by a difference:
    h = 1e-3
    assert (5.0 * h + 1e-4 * ((w + h) ** 2 - w * w)) / h == pytest.approx(1 / up, rel=1e-6)


def test_the_scenarios_keep_the_papers_share_of_the_tilt_limit() -> None:
    from refgov.flight.crazyflie import scaled_scenarios

    small = QuadrotorParameters.from_mapping({"l": 0.046, "theta_max_deg": 20.0, "phi_max_deg": 20.0, "layout": "x"})
    sc = scaled_scenarios(small)
    g = small.g
    for name, (R, w) in {"paper-b": (1.8, 1.0), "paper-c": (1.8, 2.0)}.items():
        t = sc[name]["trajectory"]
        assert t["radius"] == pytest.approx(R * 0.046 / 0.14, rel=1e-12)
        share = t["radius"] * t["rate"] ** 2 / (g * math.tan(math.radians(20.0)))
        assert share == pytest.approx(R * w**2 / (g * math.tan(math.radians(25.0))), rel=1e-12)
    assert sc["paper-b"]["scenario"]["start_offset"] == pytest.approx([2.0 * 0.046 / 0.14] * 2, rel=1e-12)


def test_the_tilt_loop_flies_on_crazyflow(crazyflie) -> None:  # noqa: ANN001
    from refgov.quadrotor.tilt_loop import tilt_design_state

    p = make_plant("crazyflow", crazyflie, inner_loop="tilt")
    p.reset(np.zeros(8))
    for _ in range(3):
        p.advance(np.array([0.3, -0.2]), crazyflie.Ts)
    n = p.last_interval.native_state
    from scipy.spatial.transform import Rotation

    psi, theta, phi = Rotation.from_quat(n[6:10]).as_euler("ZYX")
    X = np.concatenate((n[0:6], [phi, theta, psi], n[10:13]))
    inner = InnerLoop(crazyflie, z_ref=1.0, inner_loop="tilt")
    np.testing.assert_allclose(p.last_interval.thrusts, np.linalg.inv(mixing_matrix(crazyflie)) @ inner.wrench(X, [0.3, -0.2]),
                               rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(p.design_state(), tilt_design_state(p._X12), rtol=0, atol=0)


def test_the_demo_section_says_in_one_line_when_crazyflow_is_missing(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    import refgov.base.extras as extras
    from refgov.jobs.report import crazyflow_section

    monkeypatch.setattr(extras, "available", lambda module: module != "crazyflow")
    text = crazyflow_section(tmp_path, cache=False)
    assert text.splitlines()[-1] == "crazyflow is not installed (pip install 'refgov[crazyflow]'): not flown."
    assert list(tmp_path.iterdir()) == []


def test_the_rotor_law_replica_is_crazyflows(plant, crazyflie) -> None:  # noqa: ANN001
    """refgov's copy of crazyflow's rotor law and parameters (model_mismatch = "crazyflow") against
    the installed crazyflow's own dynamics, spinning up and down over its thrust range; and the
    guarantee's example written from them."""
    from refgov.flight.crazyflie import guarantee_vehicle
    from refgov.quadrotor import crazyflow_rotors as cr
    from refgov.quadrotor.config import read_config

    assert cr.CrazyflowRotors.from_crazyflow(plant.crazyflow_params) == cr.CF2X_L250
    m = cr.CF2X_L250
    rng = np.random.default_rng(31)
    w = rng.uniform(m.speed(m.thrust_min), m.speed(m.thrust_max), (2, 6, 4))
    own = plant.rotor_rate(w[0], w[1])
    np.testing.assert_allclose(own, cr.rotor_rate(m, w[0], w[1]), rtol=1e-12, atol=1e-9)
    assert np.any(w[0] > w[1]) and np.any(w[0] < w[1])
    assert read_config(EXAMPLES / "crazyflie-guarantee.toml").params == QuadrotorParameters.from_mapping(
        guarantee_vehicle(plant.crazyflow_params))
    assert cr.crazyflow_vehicle_mismatch(crazyflie) == []


def test_with_tau_m_the_tilt_loop_leads_crazyflows_rotors(crazyflie) -> None:  # noqa: ANN001
    """With the vehicle's tau_m (examples/crazyflie-guarantee.toml) our loop on crazyflow takes the
    wrench of crazyflow's rotor speeds (its leads) and the governor sees the lag states too."""
    from scipy.spatial.transform import Rotation

    from refgov.quadrotor.config import read_config
    from refgov.quadrotor.tilt_loop import tilt_acceleration, tilt_design_state

    params = read_config(EXAMPLES / "crazyflie-guarantee.toml").params
    p = make_plant("crazyflow", params, inner_loop="tilt")
    p.reset(np.zeros(8))
    for _ in range(2):
        p.advance(np.array([0.3, -0.2]), params.Ts)
    n = p.last_interval.native_state
    psi, theta, phi = Rotation.from_quat(n[6:10]).as_euler("ZYX")
    X = np.concatenate((n[0:6], [phi, theta, psi], n[10:13]))
    M = mixing_matrix(params)
    applied = M @ p.last_interval.applied  # the thrusts of crazyflow's rotor speeds there
    inner = InnerLoop(params, z_ref=1.0, inner_loop="tilt")
    np.testing.assert_allclose(p.last_interval.thrusts, np.linalg.inv(M) @ inner.wrench(X, [0.3, -0.2], applied),
                               rtol=1e-9, atol=1e-12)
    at_hover = np.linalg.inv(M) @ inner.wrench(X, [0.3, -0.2], M @ np.full(4, params.hover_thrust))
    assert np.max(np.abs(p.last_interval.thrusts - at_hover)) > 1e3 * np.max(np.abs(p.last_interval.thrusts)) * 1e-12
    z = p.design_state()
    k0, k1, k2 = p.crazyflow_params["rpm2thrust"].reshape(-1)
    T = (k0 + k1 * p._rpm + k2 * p._rpm**2)[np.argsort(CF_ORDER)]
    np.testing.assert_array_equal(z[:8], tilt_design_state(p._X12))
    np.testing.assert_allclose(z[8:], tilt_acceleration(params, p._X12, (M @ T)[1:3]), rtol=1e-12, atol=1e-12)
    assert z.shape == (10,) and np.any(z[8:] != 0.0)
