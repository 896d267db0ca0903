"""The 3-D design's inner loop on the rigid body (refgov.quadrotor.inner_loop_3d,
refgov.flight.plants.nonlinear_3d): the chain law's derivatives, the realisation of the linear
3-D model, what the plant reports to the judge, the selection and the refusals."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from refgov.base.errors import ConfigError
from refgov.flight.metrics import flight_metrics
from refgov.flight.plants.design_3d import DesignPlant3D
from refgov.flight.plants.nonlinear_3d import NonlinearPlant3D
from refgov.flight.simulation import simulate
from refgov.jobs.runs import run_scenario
from refgov.quadrotor.config import ScenarioOverrides
from refgov.quadrotor.design_3d import plant_closed_loop_3d
from refgov.quadrotor.design_3d_sets import design_envelope_3d
from refgov.quadrotor.inner_loop_3d import (
    YAW_ACCEL_MAX,
    InnerLoop3D,
    chain_acceleration,
    chain_state,
    native_from_chain,
    translation_residual,
)
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import envelope_excess
from refgov.quadrotor.vertical import helix

P = QuadrotorParameters()
#: Aerodynamic torques (third column 0, as the 3-D design needs) and damping: the law cancels them.
AERO = dataclasses.replace(P, A_aero=((0.01, 0.002, 0.0), (0.003, 0.02, 0.0), (0.001, 0.001, 0.0)),
                           B_aero=((0.002, 0.0, 0.0), (0.0, 0.003, 0.0), (0.0, 0.0, 0.001)))
#: Without rotor drag the translation is exact too, so the whole loop is the linear model.
NO_DRAG = dataclasses.replace(P, d_x=0.0, d_y=0.0)
#: The small design of tests/test_three_dimensions_design.py (t* 38).
SMALL = dataclasses.replace(P, beta=0.9, Ts=0.02, tilt_max=math.radians(30.0))


def _random_states(n: int, seed: int = 3, scale: float = 1.0) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Native states far from hover (yaw, rates, speeds; the rates times ``scale``), controller
    states and references."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        X = np.concatenate([rng.normal(size=3), 2.0 * rng.normal(size=3), 0.3 * rng.normal(size=3),
                            scale * rng.normal(size=3)])
        out.append((X, np.array([0.3 * rng.normal(), rng.normal()]), rng.normal(size=3)))
    return out


def _along_flow(f, Y: np.ndarray, Yd: np.ndarray, h: float = 1e-6) -> np.ndarray:  # noqa: ANN001
    """``d/dt f(Y(t))`` by a central difference along ``Y' = Yd``."""
    return (f(Y + h * Yd) - f(Y - h * Yd)) / (2.0 * h)


@pytest.mark.parametrize("params", [P, AERO, NO_DRAG], ids=["default", "aero-torques", "no-drag"])
def test_the_chain_law_realises_the_3d_model_exactly_but_the_drag(params: QuadrotorParameters) -> None:
    """Along the rigid body (any yaw and rates, aerodynamic torques): every row of s' = F s + G v
    but the horizontal translation, which differs by translation_residual (0 without drag)."""
    loop = InnerLoop3D(params)
    plant = NonlinearPlant3D(params)
    for X, zeta, v in _random_states(6):
        T = np.linalg.solve(plant.mixer, loop.wrench(X, zeta, v))  # unclipped
        Yd = np.concatenate([plant.body.rhs(X, T), loop.zeta_rate(X, zeta, v)])
        ds = _along_flow(lambda Y: chain_state(Y[:12], Y[12:]), np.concatenate([X, zeta]), Yd)
        model = loop.model_rates(chain_state(X, zeta), v)
        exact = [0, 1, 3, 4, 6, 7, 8, 9, 10, 11]  # positions, chains, altitude, vertical channel
        np.testing.assert_allclose(ds[exact], model[exact], rtol=0, atol=1e-6)
        delta = translation_residual(params, X)
        np.testing.assert_allclose(ds[[2, 5]], model[[2, 5]] + delta, rtol=0, atol=1e-6)
        assert (np.max(np.abs(delta)) > 1e-3) == (params is not NO_DRAG)
        # the yaw loop holds the Euler yaw, psi'' = -k_psi psi - k_r psi', or r' at its cap
        psi_ddot = _along_flow(lambda Y: plant.body.rhs(Y, T)[8], X, Yd[:12])
        if abs(Yd[11]) < YAW_ACCEL_MAX - 1e-9:
            np.testing.assert_allclose(psi_ddot, -loop.k_psi * X[8] - loop.k_r * Yd[8], rtol=0, atol=1e-6)
        else:
            np.testing.assert_allclose(abs(Yd[11]), YAW_ACCEL_MAX, rtol=1e-9, atol=0)
    if params is P:  # gentle states: the yaw law itself
        for X, zeta, v in _random_states(4, seed=13, scale=0.1):
            X[3:9] *= 0.1  # near hover: the chains' q' that the yaw must follow stays small
            zeta, v = 0.1 * zeta, 0.1 * v
            T = np.linalg.solve(plant.mixer, loop.wrench(X, zeta, v))
            Xd = plant.body.rhs(X, T)
            assert abs(Xd[11]) < YAW_ACCEL_MAX
            np.testing.assert_allclose(_along_flow(lambda Y: plant.body.rhs(Y, T)[8], X, Xd),
                                       -loop.k_psi * X[8] - loop.k_r * Xd[8], rtol=0, atol=1e-6)


def test_the_chain_acceleration_is_the_derivative_of_the_chain_rates() -> None:
    loop = InnerLoop3D(AERO)
    plant = NonlinearPlant3D(AERO)
    rng = np.random.default_rng(5)
    for X, zeta, v in _random_states(4, seed=7):
        torques = 0.02 * rng.normal(size=3)  # any torques, not the law's
        W = np.r_[AERO.m * AERO.g, torques]
        Yd = np.concatenate([plant.body.rhs(X, np.linalg.solve(plant.mixer, W)), [zeta[1], -0.7]])
        rates = _along_flow(lambda Y: chain_state(Y[:12], Y[12:])[[4, 7]], np.concatenate([X, zeta]), Yd)
        np.testing.assert_allclose(chain_acceleration(AERO, X, zeta, -0.7, torques), rates, rtol=0, atol=1e-6)
        # with the law's torques it is the model's (u_lon, u_lat)
        w_ddot = loop.zeta_rate(X, zeta, v)[1]
        model = loop.model_rates(chain_state(X, zeta), v)
        np.testing.assert_allclose(chain_acceleration(AERO, X, zeta, w_ddot, loop.wrench(X, zeta, v)[1:]),
                                   model[[4, 7]], rtol=0, atol=1e-9)


def test_the_chain_state_and_the_attitude_are_one_map() -> None:
    for X, zeta, _ in _random_states(5, seed=11):
        back, z = native_from_chain(chain_state(X, zeta), psi=float(X[8]), r=float(X[11]))
        np.testing.assert_allclose(back, X, rtol=0, atol=1e-12)
        np.testing.assert_allclose(z, zeta, rtol=0, atol=1e-15)
    s = np.zeros(12)
    s[10] = -1.0  # 1 + w = 0: no thrust axis
    with pytest.raises(ConfigError, match="1 \\+ w = 0"):
        native_from_chain(s)


def test_without_drag_the_rigid_body_flies_the_3d_model() -> None:
    """Any attitude (the ungoverned helix steps onto its circle at 30 deg): no drag, no
    mismatch in the state, the engine's states on both plants equal to the integrator's
    tolerance (1e-6; measured 3.5e-9). The rotor thrusts are not the model's: the body needs other
    torques than the paper's (docs/design-3d.md section 5)."""
    tr = helix(1.8, 1.5, 1.0, ramp_duration=0.5)
    s0 = np.r_[tr.flat(0.0).pos, np.zeros(6)]
    body = simulate(NO_DRAG, tr, s0, 0.6, plant=NonlinearPlant3D(NO_DRAG))
    model = simulate(NO_DRAG, tr, s0, 0.6, plant=DesignPlant3D(NO_DRAG))
    assert np.max(np.abs(body.angles[0])) > math.radians(20.0)
    assert body.thrusts.min() > 0.0 and body.thrusts.max() < NO_DRAG.T_max  # no clip
    np.testing.assert_allclose(body.s, model.s, rtol=0, atol=1e-6)
    assert np.max(np.abs(body.thrusts - model.thrusts)) > 0.1


def test_in_still_air_at_small_attitudes_the_design_state_follows_the_linear_model() -> None:
    """The default vehicle (rotor drag: translation_residual), a gentle climbing circle (pitch
    3 deg, roll 6 deg): each sample from the plant's own state by the exact hold of
    plant_closed_loop_3d with the reference flown, within 2.5e-4 (m, m/s, rad, rad/s) per sample
    (measured 1.5e-4, v_x) and 5e-3 over the 1 s (measured 3.6e-3); the vertical channel, which
    the drag does not reach, to 1e-8."""
    tr = helix(0.5, 0.8, 0.5, ramp_duration=0.5)
    s0 = np.r_[tr.flat(0.0).pos, np.zeros(6)]
    r = simulate(P, tr, s0, 1.0, plant=NonlinearPlant3D(P))
    assert 0.005 < np.max(np.abs(r.angles[0])) < math.radians(5.0)  # small, not zero
    F, G = plant_closed_loop_3d(P)
    from scipy.linalg import expm

    M = expm(np.block([[F, G], [np.zeros((3, 15))]]) * P.Ts)
    Phi, Gam = M[:12, :12], M[:12, 12:]
    one_step = r.s[:-1] @ Phi.T + r.v[:-1] @ Gam.T
    np.testing.assert_allclose(r.s[1:], one_step, rtol=0, atol=2.5e-4)
    np.testing.assert_allclose(r.s[1:, 8:], one_step[:, 8:], rtol=0, atol=1e-8)
    assert np.max(np.abs(r.s[1:, :8] - one_step[:, :8])) > 1e-5  # the drag: not exact
    s = r.s[0]
    for k in range(r.samples - 1):
        s = Phi @ s + Gam @ r.v[k]
    np.testing.assert_allclose(r.s[-1], s, rtol=0, atol=5e-3)
    np.testing.assert_allclose(r.s[-1, 8:], s[8:], rtol=0, atol=1e-8)


def test_the_plant_reports_the_rigid_bodys_thrusts_and_angles() -> None:
    tr = helix(1.8, 1.5, 2.0, ramp_duration=0.5)  # climbing: 1 + w > 1, the chain is not the angle
    s0 = np.r_[tr.flat(0.0).pos, np.zeros(6)]
    plant = NonlinearPlant3D(P)
    r = simulate(P, tr, s0, 0.5, plant=plant)
    X = r.native_states
    np.testing.assert_allclose(np.column_stack(r.angles), X[:, [7, 6]], rtol=0, atol=0)
    assert np.max(np.abs(r.s[:, 3] - X[:, 7])) > 1e-3  # the state's chain coordinate is not the pitch
    wrench = np.array([plant.inner.wrench(Y[:12], Y[12:], v) for Y, v in zip(X, r.v)])
    np.testing.assert_allclose(r.thrusts, np.linalg.solve(plant.mixer, wrench.T).T, rtol=1e-12, atol=1e-12)
    frac = np.array([0.5])
    Y = np.array([ode(frac * P.Ts).T[0] for _, _, ode in plant._intervals])
    T = np.array([plant.rotor_commands(y, v) for y, v in zip(Y, r.v)])
    assert r.record.intersample_excess(frac) == pytest.approx(
        float(np.max(envelope_excess(P, T, Y[:, 7], Y[:, 6]))), rel=1e-12)
    np.testing.assert_allclose(r.altitude, X[:, [2, 5]], rtol=0, atol=0)


def test_the_3d_inner_loop_refuses_what_the_3d_design_does_not_cover() -> None:
    with pytest.raises(ConfigError, match="still air"):
        NonlinearPlant3D(P, wind=object())
    with pytest.raises(ConfigError, match="motor-lag"):
        NonlinearPlant3D(dataclasses.replace(P, tau_m=0.02))
    with pytest.raises(ConfigError, match="shape \\(12,\\)"):
        NonlinearPlant3D(P).reset(np.zeros(8))


@pytest.fixture(scope="module")
def dive(cache_dir: Path):  # noqa: ANN201
    """The ``dive`` scenario's first 3.2 s (its entry, 2 s to 3.1 s) on the rigid body with the small 3-D design."""
    design = design_envelope_3d(SMALL, "minimal", cache=cache_dir)
    return run_scenario("dive", SMALL, plant="nonlinear", design=design,
                        overrides=ScenarioOverrides(duration=3.2))


def test_a_3d_reference_on_the_nonlinear_plant_flies_the_3d_governor(dive) -> None:  # noqa: ANN001
    s = dive.summary
    assert s["design_dimension"] == 3 and s["altitude_governed"] is True and s["inner_loop"] == "3d"
    assert dive.result.s.shape == (160, 12) and dive.result.v.shape == (160, 3)
    assert np.min(dive.result.kappa) < 0.5  # the governor acted, on the three references
    assert np.max(np.abs(dive.result.v[:, 2] - dive.result.v_nom[:, 2])) > 0.1
    gov, free = flight_metrics(dive.result), flight_metrics(dive.ungoverned)
    assert free["violations"] > gov["violations"]  # the governor keeps (most of) the envelope
    assert gov["max_excess"] < free["max_excess"]
    assert s["violations"] == gov["violations"]


def test_off_the_3d_designs_cover_the_rigid_body_keeps_the_planar_design() -> None:
    run = run_scenario("dive", P, plant="nonlinear", governed=False, wind="constant:0.5,0",
                       overrides=ScenarioOverrides(duration=0.1))
    assert run.summary["design_dimension"] == 2 and run.summary["inner_loop"] == "paper"


def test_rotorpy_flies_the_3d_inner_loop_through_its_controller_hook() -> None:
    """RotorPy (motor lag 5 ms, the wrench held 1 ms) against the rigid body, a gentle climbing
    circle for 0.3 s: the design states agree within 0.03 (m, m/s, rad, 1) and the rates the
    motor lag delays (the chains' q, p and w') within 0.1 (measured 0.067, the roll rate at the
    start), the altitude within 5e-3 m (measured 1.7e-3); the judge reads RotorPy's own Euler angles."""
    pytest.importorskip("rotorpy")
    from refgov.flight.plants.quaternions import native_from_quaternion
    from refgov.flight.plants.rotorpy_3d import RotorPyPlant3D
    from refgov.jobs.runs import _design_plant_3d

    assert isinstance(_design_plant_3d(P, None, "rotorpy"), RotorPyPlant3D)
    tr = helix(0.5, 0.8, 0.5, ramp_duration=0.5)
    s0 = np.r_[tr.flat(0.0).pos, np.zeros(6)]
    rp = simulate(P, tr, s0, 0.3, plant=RotorPyPlant3D(P))
    body = simulate(P, tr, s0, 0.3, plant=NonlinearPlant3D(P))
    assert rp.s.shape == (30, 12) and rp.v.shape == (30, 3)
    rates = [4, 7, 11]
    np.testing.assert_allclose(np.delete(rp.s, rates, axis=1), np.delete(body.s, rates, axis=1), rtol=0, atol=0.03)
    np.testing.assert_allclose(rp.s[:, rates], body.s[:, rates], rtol=0, atol=0.1)
    np.testing.assert_allclose(rp.altitude[:, 0], body.altitude[:, 0], rtol=0, atol=5e-3)
    euler = np.array([native_from_quaternion(n[:3], n[3:6], n[6:10], n[10:13])[[7, 6]] for n in rp.native_states])
    np.testing.assert_allclose(np.column_stack(rp.angles), euler, rtol=0, atol=0)
    assert rp.record.substeps is not None  # judged at every inner step too
