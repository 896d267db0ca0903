"""The sample-and-hold engine, its exactness, the paper's scenarios without a governor."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from refgov.base.constants import VIOLATION_TOL
from refgov.base.errors import ConfigError, RefgovError
from refgov.quadrotor.control import collective_thrust, torque_commands
from refgov.quadrotor.model import simplified_model_rhs
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import mixing_matrix, rotor_thrusts
from refgov.quadrotor.scenarios import SCENARIOS, get_scenario
from refgov.flight.simulation import NominalPolicy, ReferencePolicy, SimulationResult, simulate
from refgov.quadrotor.trajectories import Circle

SUMMARY_KEYS = {
    "scenario", "governor", "duration_s", "samples", "governor_active_fraction", "min_rotor_thrust_N",
    "max_rotor_thrust_N", "max_abs_pitch_deg", "max_abs_roll_deg", "violations",
    "max_thrust_violation_N", "max_angle_violation_deg", "rms_tracking_error_m",
    "rms_tracking_error_last_5s_m", "final_mean_radius_m", "wall_seconds", "rg_step_us_median",
    "plant", "max_intersample_violation", "final_mean_speed_mps", "final_angular_rate_rad_s",
    "max_tilt_deg", "wind", "max_wind_mps", "stop_time_s", "stop_distance_m", "limits",
}  # fmt: skip

PARAMS = QuadrotorParameters()


def _run(name: str, **kw) -> SimulationResult:
    sc = get_scenario(name)
    return simulate(PARAMS, sc.trajectory(), sc.initial_state(PARAMS), sc.duration, scenario=name, **kw)


@pytest.fixture(scope="module")
def runs() -> dict[str, SimulationResult]:
    return {name: _run(name) for name in ("paper-a", "paper-b", "paper-c")}


def _independent_thrusts(p: QuadrotorParameters, s: np.ndarray, v: np.ndarray) -> np.ndarray:
    """T from M_eff T = [m c, tau1, tau2, tau3] solved sample by sample (Eqs. 10, 32)."""
    tau = np.stack(torque_commands(p, s, v), axis=-1)
    W = np.c_[p.m * collective_thrust(p, s), tau]
    M = mixing_matrix(p)
    return np.array([np.linalg.solve(M, w) for w in W])


def test_result_layout(runs: dict[str, SimulationResult]) -> None:
    r = runs["paper-a"]
    N = int(round(20.0 / PARAMS.Ts))
    assert r.samples == N
    np.testing.assert_allclose(r.t, np.arange(N) * PARAMS.Ts, rtol=0, atol=1e-12)
    assert r.s.shape == (N, 8) and r.v.shape == (N, 2) and r.v_nom.shape == (N, 2)
    assert r.kappa.shape == (N,) and r.ref.shape == (N, 2) and r.thrusts.shape == (N, 4)
    assert r.step_seconds.shape == (N,) and np.all(r.step_seconds >= 0)
    np.testing.assert_array_equal(r.v, r.v_nom)
    np.testing.assert_array_equal(r.kappa, 1.0)
    np.testing.assert_allclose(r.ref, Circle(1.8, 1.0).flat(r.t).pos, rtol=0, atol=1e-15)
    assert r.governor == "none" and r.scenario == "paper-a"
    m = r.summary_metrics()
    assert set(m) == SUMMARY_KEYS
    assert m["samples"] == N and m["duration_s"] == pytest.approx(20.0, rel=1e-12)
    assert m["governor_active_fraction"] == 0.0
    assert m["stop_time_s"] is None and m["stop_distance_m"] is None  # the reference never fails


def test_paper_a_converges_and_stays_in_the_envelope(runs: dict[str, SimulationResult]) -> None:
    r = runs["paper-a"]
    last = r.t >= r.t[-1] + PARAMS.Ts - 5.0 - 1e-9
    err = np.hypot(r.s[last, 0] - r.ref[last, 0], r.s[last, 1] - r.ref[last, 1])
    assert np.sqrt(np.mean(err**2)) < 0.01  # 1 cm
    T = _independent_thrusts(PARAMS, r.s, r.v)
    np.testing.assert_allclose(r.thrusts, T, rtol=1e-12, atol=1e-12)
    assert T.min() >= 0.0 and T.max() <= PARAMS.T_max
    assert np.max(np.abs(r.s[:, 3])) <= PARAMS.theta_max and np.max(np.abs(r.s[:, 6])) <= PARAMS.phi_max
    m = r.summary_metrics()
    assert m["violations"] == 0 and m["max_thrust_violation_N"] == 0.0
    assert m["max_angle_violation_deg"] == 0.0
    assert m["rms_tracking_error_last_5s_m"] == pytest.approx(np.sqrt(np.mean(err**2)), rel=1e-12)
    whole = np.hypot(r.s[:, 0] - r.ref[:, 0], r.s[:, 1] - r.ref[:, 1])
    assert m["rms_tracking_error_m"] == pytest.approx(np.sqrt(np.mean(whole**2)), rel=1e-12)
    radius = np.hypot(r.s[last, 0], r.s[last, 1]).mean()
    assert m["final_mean_radius_m"] == pytest.approx(radius, rel=1e-12)


@pytest.mark.parametrize("name", ["paper-b", "paper-c"])
def test_paper_b_and_c_break_the_envelope_without_a_governor(name: str, runs: dict[str, SimulationResult]) -> None:
    r = runs[name]
    T = _independent_thrusts(PARAMS, r.s, r.v)
    assert T.min() < 0.0  # a rotor would have to pull
    assert np.max(np.abs(r.s[:, 3])) > PARAMS.theta_max  # pitch beyond its limit
    m = r.summary_metrics()
    assert m["min_rotor_thrust_N"] == pytest.approx(T.min(), rel=1e-12)
    assert m["max_abs_pitch_deg"] == pytest.approx(np.degrees(np.max(np.abs(r.s[:, 3]))), rel=1e-12)
    out = (T.min(axis=1) < -VIOLATION_TOL) | (T.max(axis=1) > PARAMS.T_max + VIOLATION_TOL)
    out |= np.abs(r.s[:, 3]) > PARAMS.theta_max + VIOLATION_TOL
    out |= np.abs(r.s[:, 6]) > PARAMS.phi_max + VIOLATION_TOL
    assert m["violations"] == int(out.sum()) > 0


def test_discretisation_is_exact_against_solve_ivp() -> None:
    """Samples and inter-sample points agree with the open-loop model (2)-(9) integrated with
    the controller torques and v held on each interval."""
    sc = get_scenario("paper-b")
    p = PARAMS
    res = simulate(p, sc.trajectory(), sc.initial_state(p), 1.0)
    n_sub = 3
    t_in, s_in = res.intersample(n_sub)
    s = res.s[0].copy()
    for k in range(res.samples):
        v = res.v[k]

        def rhs(t: float, x: np.ndarray, v: np.ndarray = v) -> np.ndarray:
            return simplified_model_rhs(p, x, np.stack(torque_commands(p, x, v)))

        t0 = res.t[k]
        sol = solve_ivp(
            rhs, (t0, t0 + p.Ts), s, method="DOP853", rtol=1e-11, atol=1e-12,
            t_eval=np.r_[t_in[k], t0 + p.Ts],
        )  # fmt: skip
        np.testing.assert_allclose(sol.y[:, :-1].T, s_in[k], rtol=1e-8, atol=1e-9)
        s = sol.y[:, -1]
        nxt = res.s[k + 1] if k + 1 < res.samples else res.s_end
        np.testing.assert_allclose(s, nxt, rtol=1e-8, atol=1e-9)
        s = nxt  # restart from the engine's state so that errors do not accumulate


def test_intersample_grid_and_thrusts() -> None:
    res = _run("paper-b", dense=4)
    t, s = res.intersample(4)
    assert t.shape == (res.samples, 4) and s.shape == (res.samples, 4, 8)
    np.testing.assert_allclose(np.diff(t[0]), PARAMS.Ts / 5, rtol=1e-9)
    T = res.intersample_thrusts(4)
    np.testing.assert_allclose(T, rotor_thrusts(PARAMS, s, res.v[:, None, :]), rtol=1e-12, atol=1e-12)
    # paper-b leaves the envelope, and so do the points between its samples.
    assert res.intersample_violation(4).max() > 0.0
    with pytest.raises(ConfigError):
        res.intersample(0)


class HalfPolicy:
    """A policy that applies half of the nominal reference, to exercise the protocol."""

    label = "half"

    def __init__(self) -> None:
        self.calls: list[tuple[float, np.ndarray]] = []

    def reset(self, t0: float, s0: np.ndarray, v_nom0: np.ndarray) -> np.ndarray:
        self.calls.append((t0, s0))
        return 0.5 * v_nom0

    def step(self, t: float, s: np.ndarray, v_nom: np.ndarray) -> tuple[np.ndarray, float]:
        self.calls.append((t, s))
        return 0.5 * v_nom, 0.5


def test_custom_policy_sees_the_sampled_state() -> None:
    pol = HalfPolicy()
    assert isinstance(pol, ReferencePolicy)
    sc = get_scenario("paper-a")
    res = simulate(PARAMS, sc.trajectory(), sc.initial_state(PARAMS), 0.5, pol)
    assert len(pol.calls) == res.samples
    for k, (t, s) in enumerate(pol.calls):
        assert t == res.t[k]
        np.testing.assert_array_equal(s, res.s[k])
    np.testing.assert_allclose(res.v, 0.5 * res.v_nom, rtol=1e-15)
    assert res.kappa[0] == 0.0 and np.all(res.kappa[1:] == 0.5)  # no initial_kappa attribute
    m = res.summary_metrics()
    assert m["governor"] == "half" and m["governor_active_fraction"] == 1.0


def test_step_timing_options() -> None:
    class Timed(NominalPolicy):
        last_step_seconds = 2.5e-6

    sc = get_scenario("paper-a")
    args = (PARAMS, sc.trajectory(), sc.initial_state(PARAMS), 0.2)
    res = simulate(*args, Timed())
    np.testing.assert_array_equal(res.step_seconds, 2.5e-6)  # reset (k = 0) and step alike
    assert res.summary_metrics()["rg_step_us_median"] == pytest.approx(2.5, rel=1e-9)
    res = simulate(*args, record_step_times=False)
    assert np.all(np.isnan(res.step_seconds)) and res.summary_metrics()["rg_step_us_median"] is None


def test_bad_inputs() -> None:
    traj = Circle(1.8, 1.0)
    with pytest.raises(ConfigError, match="s0"):
        simulate(PARAMS, traj, np.zeros(7), 1.0)
    with pytest.raises(ConfigError, match="s0"):
        simulate(PARAMS, traj, np.full(8, np.nan), 1.0)
    with pytest.raises(ConfigError, match="duration"):
        simulate(PARAMS, traj, np.zeros(8), 0.001)
    with pytest.raises(ConfigError, match="duration"):
        simulate(PARAMS, traj, np.zeros(8), "long")  # type: ignore[arg-type]

    class Broken(NominalPolicy):
        def step(self, t, s, v_nom):
            return np.array([np.nan, 0.0]), 1.0

    with pytest.raises(RefgovError, match="policy"):
        simulate(PARAMS, traj, np.zeros(8), 0.1, Broken())


def test_scenarios() -> None:
    assert set(SCENARIOS) == {"paper-a", "paper-b", "paper-c", "ramp", "lemniscate", "square", "stop"}
    with pytest.raises(ConfigError, match="paper-a.*ramp"):
        get_scenario("paper-d")
    for sc in SCENARIOS.values():
        s0 = sc.initial_state(PARAMS)
        np.testing.assert_allclose(s0[:2], sc.trajectory().flat(0.0).pos + np.asarray(sc.start_offset), rtol=0, atol=0)
        assert not s0[2:].any()
    ramp = get_scenario("ramp")
    np.testing.assert_array_equal(ramp.initial_state(PARAMS)[:2], ramp.trajectory().flat(0.0).pos)


def test_ramp_without_governor_leaves_the_envelope_once_fast() -> None:
    r = _run("ramp")
    traj = get_scenario("ramp").trajectory()
    viol = r.constraint_violation() > VIOLATION_TOL
    first = r.t[np.argmax(viol)]
    assert viol.any() and not viol[: int(5.0 / PARAMS.Ts)].any()
    # It leaves when the rate has grown well past the slow start.
    assert traj.rate(first) > 2 * traj.rate(0.0)  # type: ignore[attr-defined]


def test_final_mean_radius_only_on_a_circle() -> None:
    """A mean radius about the origin means nothing off a circle: null there (issue 24)."""
    from refgov.flight.metrics import flight_metrics
    from refgov.quadrotor.trajectories import FailingReference, Lemniscate

    s0 = np.zeros(8)
    off = simulate(PARAMS, Lemniscate(scale=1.0, rate=0.5), s0, 2.0)
    assert flight_metrics(off)["final_mean_radius_m"] is None
    assert off.summary_metrics()["final_mean_radius_m"] is None
    circle = Circle(radius=1.0, rate=0.5)
    s0[:2] = circle.flat(0.0).pos
    on = simulate(PARAMS, FailingReference(circle, 10.0), s0, 2.0)  # a wrapped circle counts
    last = on.t >= on.t[-1] - 5.0
    radius = np.hypot(on.s[last, 0], on.s[last, 1]).mean()
    assert on.summary_metrics()["final_mean_radius_m"] == pytest.approx(radius, rel=1e-12)
