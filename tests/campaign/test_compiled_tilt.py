"""The compiled flight of the tilt inner loop flies the Python plant's flights (issue 23)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba")

from refgov.flight import _compiled_tilt  # noqa: E402
from refgov.flight import compiled as fast  # noqa: E402
from refgov.flight.plants import make_plant  # noqa: E402
from refgov.flight.plants.nonlinear import InnerLoop  # noqa: E402
from refgov.flight.policies import make_policy  # noqa: E402
from refgov.flight.simulation import simulate  # noqa: E402
from refgov.flight.wind import make_wind  # noqa: E402
from refgov.quadrotor.disturbance import DisturbanceSpec  # noqa: E402
from refgov.quadrotor.model import MONOMIALS, design_state  # noqa: E402
from refgov.quadrotor.parameters import QuadrotorParameters  # noqa: E402
from refgov.quadrotor.scenarios import get_scenario  # noqa: E402
from refgov.quadrotor.tilt_loop import tilt_design_state  # noqa: E402

P = QuadrotorParameters()
SPEC = DisturbanceSpec(wind_max=(2.0, 2.0), model_mismatch="nonlinear", inner_loop="tilt",
                       rate_max_deg_s=75.0, speed_max_mps=3.0)
#: Fixed-step RK4 (0.5 ms) against solve_ivp (rtol 1e-8) over 6 s: 4.6e-6 measured, 1.4e-6 at 0.25 ms.
RK4_TILT_STATE_ATOL = 1e-5


def test_the_compiled_tilt_wrench_is_the_tilt_law() -> None:
    loop = InnerLoop(P, inner_loop="tilt", z_ref=0.3, k_z=7.0)
    settings = np.array([loop.z_ref, loop.k_z, loop.k_vz, loop.k_psi, loop.k_r])
    body = np.array([P.m, P.g, P.d_x, P.d_y, P.J_xx, P.J_yy, P.J_zz])
    rng = np.random.default_rng(4)
    out, R, s, z = np.empty(4), np.empty((3, 3)), np.empty(8), np.empty(8)
    for _ in range(300):
        X = rng.normal(0.0, 0.4, 12)
        v = rng.normal(0.0, 2.0, 2)
        _compiled_tilt.tilt_wrench(X, v, np.ascontiguousarray(loop._wrench), MONOMIALS.astype(np.int64),
                                   settings, body, R, s, z, out)
        np.testing.assert_allclose(out, loop.wrench(X, v), rtol=1e-11, atol=1e-11)
        np.testing.assert_allclose(s, tilt_design_state(X), rtol=0, atol=1e-14)


def test_the_compiled_tilt_flight_agrees_with_solve_ivp() -> None:
    """Ungoverned (so no governor decision can amplify round-off), paper-b in a sine wind: the
    compiled RK4 flight and the solve_ivp plant agree in state, tilt state, thrusts and dense output."""
    sc = get_scenario("paper-b")
    traj, s0 = sc.trajectory(), sc.initial_state(P)
    wind = make_wind("sine:1.5,3", seed=3, duration=6.0, sample_time=P.Ts)
    rc = fast.fly_nonlinear(P, traj, s0, 6.0, None, wind=wind, inner_loop="tilt")
    rs = simulate(P, traj, s0, 6.0, None, plant=make_plant("nonlinear", P, wind=wind, inner_loop="tilt"))
    atol = RK4_TILT_STATE_ATOL
    np.testing.assert_allclose(rc.s, rs.s, rtol=0, atol=atol)
    np.testing.assert_allclose(rc.design_states, rs.design_states, rtol=0, atol=atol)
    np.testing.assert_allclose(rc.thrusts, rs.thrusts, rtol=0, atol=atol)
    np.testing.assert_allclose(rc.intersample(10)[1], rs.intersample(10)[1], rtol=0, atol=atol)
    np.testing.assert_allclose(rc.intersample_thrusts(10), rs.intersample_thrusts(10), rtol=0, atol=atol)
    assert np.max(np.abs(rs.s[:, 3])) > 0.5  # a flight far from hover (paper-b ungoverned)


def test_governed_compiled_tilt_flights_keep_the_envelope(shared_tilt_design) -> None:  # noqa: ANN001
    design = shared_tilt_design  # the run's one design of SPEC (tests/conftest.py)
    assert design.robust.spec == SPEC and design.params == P
    sc = get_scenario("paper-c")
    traj, s0 = sc.trajectory(), sc.initial_state(P)
    for seed in range(1):
        wind = make_wind("steps:2", seed=seed, duration=10.0, sample_time=P.Ts, vertices=True)
        policy = make_policy("rg", design, P, trajectory=traj)
        r = fast.fly_nonlinear(P, traj, s0, 10.0, policy, wind=wind, inner_loop="tilt")
        m = r.summary_metrics()
        assert m["violations"] == 0 and m["max_intersample_violation"] == 0.0
        assert policy.inadmissible_steps == 0
        assert np.all(design.Z.contains(design_state(r.design_states, r.v)))


@pytest.mark.parametrize("inner_rate_hz", [1000.0, 4000.0])
def test_the_compiled_sampled_tilt_flight_agrees_with_solve_ivp(inner_rate_hz) -> None:  # noqa: ANN001
    """The tilt loop sampled at ``inner_rate_hz`` (commands held between its samples), as the
    solve_ivp plant samples it: the same flight, and not the continuous loop's."""
    sc = get_scenario("paper-b")
    traj, s0 = sc.trajectory(), sc.initial_state(P)
    wind = make_wind("sine:1.5,3", seed=3, duration=1.0, sample_time=P.Ts)
    rc = fast.fly_nonlinear(P, traj, s0, 1.0, None, wind=wind, inner_loop="tilt", inner_rate_hz=inner_rate_hz)
    rs = simulate(P, traj, s0, 1.0, None, plant=make_plant("nonlinear", P, wind=wind, inner_loop="tilt",
                                                             inner_rate_hz=inner_rate_hz))
    atol = RK4_TILT_STATE_ATOL
    np.testing.assert_allclose(rc.s, rs.s, rtol=0, atol=atol)
    np.testing.assert_allclose(rc.thrusts, rs.thrusts, rtol=0, atol=atol)
    np.testing.assert_allclose(rc.intersample_thrusts(10), rs.intersample_thrusts(10), rtol=0, atol=atol)
    continuous = fast.fly_nonlinear(P, traj, s0, 1.0, None, wind=wind, inner_loop="tilt")
    assert np.max(np.abs(continuous.thrusts - rc.thrusts)) > 10 * atol  # the hold is really there
