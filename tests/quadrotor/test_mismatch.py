"""The rigid body's mismatch bounds: L1 gains, and no sampled residual above its bound."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from refgov.base.errors import ConfigError
from refgov.flight.plants.nonlinear import NonlinearPlant, native_to_engine
from refgov.quadrotor.mismatch import (
    InnerLoopGains,
    MismatchRegion,
    l1_norms,
    mismatch_bounds,
    residual_bounds,
    yaw_altitude_bounds,
)
from refgov.quadrotor.model import simplified_model_rhs, wind_input_matrix
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import rotor_thrusts


# ---------------------------------------------------------------------------- L1 norms
@pytest.mark.parametrize("a", [2.0, 4.0, 7.5])
def test_l1_norms_of_a_double_pole_match_closed_forms(a: float) -> None:
    """``x1' = x2 + u1``, ``x2' = -a^2 x1 - 2 a x2 + u2`` (the yaw loop's shape). Impulse
    responses: x1 <- u1 ``(1 + a t) e^(-a t)`` (L1 2/a), x1 <- u2 ``t e^(-a t)`` (1/a^2),
    x2 <- u1 ``-a^2 t e^(-a t)`` (1), x2 <- u2 ``(1 - a t) e^(-a t)`` (sign change: 2/(a e))."""
    A = np.array([[0.0, 1.0], [-a * a, -2.0 * a]])
    got = l1_norms(A, np.eye(2), np.eye(2))
    exact = np.array([[2.0 / a, 1.0 / a**2], [1.0, 2.0 / (a * math.e)]])
    assert np.all(got >= exact * (1.0 - 1e-12))  # an upper bound
    np.testing.assert_allclose(got, exact, rtol=1e-4, atol=0.0)


def test_l1_norm_of_a_random_system_matches_dense_quadrature() -> None:
    rng = np.random.default_rng(3)
    for _ in range(2):
        M = rng.normal(size=(3, 3))
        A = M - (np.max(np.linalg.eigvals(M).real) + rng.uniform(0.5, 2.0)) * np.eye(3)
        B, C = rng.normal(size=(3, 1)), rng.normal(size=(1, 3))
        t = np.linspace(0.0, 40.0, 400_001)
        # The impulse response on a dense grid, independently: by eigendecomposition.
        w, V = np.linalg.eig(A)
        coef = (C[0] @ V) * np.linalg.solve(V, B[:, 0])
        h = np.real(np.exp(np.outer(t, w)) @ coef)
        dense = np.trapezoid(np.abs(h), t)
        np.testing.assert_allclose(l1_norms(A, B, C)[0, 0], dense, rtol=1e-4, atol=1e-9)


def test_l1_norms_refuse_an_unstable_matrix() -> None:
    with pytest.raises(ConfigError):
        l1_norms(np.array([[0.1]]), np.eye(1), np.eye(1))


# ---------------------------------------------------------------------------- the residuals
PARAMS = QuadrotorParameters()
GAINS = InnerLoopGains()
REGION = MismatchRegion(theta=math.radians(20.0), phi=math.radians(20.0), rate=1.6, coning=0.4,
                        vx=6.0, vy=5.0, wind=(2.0, 1.5))


def _residuals(region: MismatchRegion, rng: np.random.Generator, count: int, corners: bool):
    """Sampled true-minus-design residuals of the six channels and of the rotor thrusts."""
    plant = NonlinearPlant(PARAMS)
    E = wind_input_matrix(PARAMS)
    out_channels, out_thrust = [], []
    for _ in range(count):
        def draw(bound: float) -> float:
            if corners and rng.uniform() < 0.7:
                return float(bound * rng.choice([-1.0, 1.0]) * rng.uniform(0.9, 1.0))
            return float(rng.uniform(-bound, bound))

        theta, phi = draw(region.theta), draw(region.phi)
        q, p = draw(region.rate), draw(region.rate)
        if abs(q * math.sin(phi)) > region.coning:  # keep the coning bound
            q = math.copysign(region.coning / max(abs(math.sin(phi)), 1e-12), q)
        vx, vy = draw(region.vx), draw(region.vy)
        psi, r, vz, az = draw(region.psi), draw(region.r), draw(region.vz), draw(region.az)
        z = (-az - GAINS.k_vz * vz) / GAINS.k_z  # the altitude error that gives this a_z
        wind = (draw(region.wind[0]), draw(region.wind[1]))
        X = np.array([0.0, 0.0, z, vx, vy, vz, phi, theta, psi, p, q, r])
        v = rng.uniform(-3.0, 3.0, 2)
        T_cmd = plant.rotor_commands(X, v)[0]
        true = native_to_engine(plant.rhs(X, T_cmd, wind))
        s = native_to_engine(X)
        tau = plant.commanded_wrench(X, v)[1:3]
        model = simplified_model_rhs(PARAMS, s, tau) + E @ np.array(wind)
        out_channels.append((true - model)[[2, 3, 4, 5, 6, 7]])
        out_thrust.append(T_cmd - rotor_thrusts(PARAMS, s, v))
    return np.array(out_channels), np.array(out_thrust)


@pytest.fixture(scope="module")
def bounds_and_region():
    region = yaw_altitude_bounds(PARAMS, GAINS, REGION)
    return mismatch_bounds(PARAMS, REGION), region


@pytest.mark.parametrize("corners", [False, True])
def test_no_sampled_residual_exceeds_its_bound(bounds_and_region, corners: bool) -> None:
    """The nonlinear plant's true derivatives (its own rhs, its own inner loop) minus the design
    model's (Eqs. 2-9 with the same torques, plus the wind input), at states drawn over the
    region (uniformly, and near its corners), never exceed the derived bounds; nor do its
    commanded thrusts minus Eq. (34)'s."""
    bounds, region = bounds_and_region
    rng = np.random.default_rng(20 + corners)
    channels, thrust = _residuals(region, rng, 2500, corners)
    limit = np.concatenate([bounds.lon, bounds.lat])  # [v_x, theta, q, v_y, phi, p]
    worst = np.max(np.abs(channels), axis=0)
    assert np.all(worst <= limit), (worst, limit)
    assert np.max(thrust) <= bounds.eta_up and -np.min(thrust) <= bounds.eta_down
    if corners:
        # Not vacuous: the corners reach a good part of the horizontal channels' bounds.
        assert np.all(worst[[0, 3]] >= 0.3 * limit[[0, 3]]), (worst, limit)


def test_bounds_grow_with_the_region(bounds_and_region) -> None:
    small, _ = bounds_and_region
    wider = mismatch_bounds(PARAMS, dataclasses.replace(REGION, theta=math.radians(24.0),
                                                        phi=math.radians(24.0)))
    assert np.all(wider.lon >= small.lon) and np.all(wider.lat >= small.lat)
    assert wider.eta_up >= small.eta_up


def test_yaw_and_altitude_bounds_from_their_loops() -> None:
    """With no coning, no rate and no wind there is nothing to drive yaw or altitude; the yaw
    bound is linear in the coning limit while the small-gain factor stays fixed."""
    still = yaw_altitude_bounds(PARAMS, GAINS, dataclasses.replace(REGION, rate=0.0, coning=0.0,
                                                                  wind=(0.0, 0.0)))
    assert still.psi == 0.0 and still.r == 0.0 and still.vz == 0.0 and still.az == 0.0
    one = yaw_altitude_bounds(PARAMS, GAINS, dataclasses.replace(REGION, coning=0.1))
    two = yaw_altitude_bounds(PARAMS, GAINS, dataclasses.replace(REGION, coning=0.2))
    assert two.r > one.r > 0.0 and two.psi > one.psi > 0.0
    assert one.vz > 0.0 and one.az > 0.0  # the wind's vertical drag moves the altitude


def test_yaw_bound_holds_on_a_driven_yaw_loop() -> None:
    """Drive the exact yaw kinematics and loop with the worst coning input of the region (a
    square wave at the loop's natural frequency, the sign pattern that builds up ``r``): ``|r|``
    and ``|psi|`` stay under the bounds."""
    region = dataclasses.replace(REGION, coning=0.3)
    bound = yaw_altitude_bounds(PARAMS, GAINS, region)
    theta, phi = region.theta, region.phi
    h, psi, r, peak_r, peak_psi = 1e-4, 0.0, 0.0, 0.0, 0.0
    omega = math.sqrt(GAINS.k_psi)
    for k in range(int(8.0 / h)):
        t = k * h
        cone = region.coning * math.copysign(1.0, math.sin(omega * t))  # q sin(phi)
        dpsi = (cone + r * math.cos(phi)) / math.cos(theta)
        dr = -GAINS.k_psi * psi - GAINS.k_r * r
        psi, r = psi + h * dpsi, r + h * dr
        peak_r, peak_psi = max(peak_r, abs(r)), max(peak_psi, abs(psi))
    assert peak_r <= bound.r and peak_psi <= bound.psi
    assert peak_r >= 0.3 * bound.r  # and the bound is not far off


def test_residual_bounds_refuse_aerodynamic_matrices() -> None:
    params = dataclasses.replace(PARAMS, A_aero=np.full((3, 3), 0.01))
    with pytest.raises(ConfigError, match="A = B = 0"):
        residual_bounds(params, REGION)
