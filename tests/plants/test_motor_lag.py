"""The rigid body's motor lag (``tau_m``): each applied rotor thrust is a first-order lag of the
clipped command, so after a command step the applied thrust follows ``1 - exp(-t / tau_m)``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from refgov.base.errors import ConfigError
from refgov.flight.plants.nonlinear import NonlinearPlant
from refgov.quadrotor.parameters import QuadrotorParameters


@pytest.mark.parametrize("value", [0.0, -0.005, float("nan"), float("inf"), "fast", True])
def test_tau_m_must_be_a_positive_finite_number(value) -> None:  # noqa: ANN001
    with pytest.raises(ConfigError, match="tau_m"):
        QuadrotorParameters(tau_m=value)


def test_tau_m_round_trips_and_is_left_out_when_none() -> None:
    assert "tau_m" not in QuadrotorParameters().to_dict()
    p = QuadrotorParameters.from_mapping({"tau_m": 0.02})
    assert QuadrotorParameters.from_mapping(p.to_dict()).tau_m == pytest.approx(0.02, rel=0, abs=0)


@pytest.mark.parametrize("inner_rate_hz", [None, 1000.0])
def test_applied_thrust_lags_the_command_by_tau_m(inner_rate_hz) -> None:  # noqa: ANN001
    """Hover at rest with a velocity step: the commanded thrusts jump at t = 0; with the lag the
    applied thrusts at the end of the first sample are the first-order response to the (held)
    command, to the integration tolerance; without it the applied thrust is the command."""
    tau = 0.02
    p = QuadrotorParameters(tau_m=tau)
    v = np.array([1.0, 0.0])
    lagged = NonlinearPlant(p, inner_rate_hz=inner_rate_hz)
    lagged.reset(np.zeros(8))
    T_cmd, T_clip = lagged.rotor_commands(lagged.native_state, v)
    assert np.max(np.abs(T_cmd - p.hover_thrust)) > 0.05  # the step is a real step
    lagged.advance(v, p.Ts)
    # Over one sample the command moves little (the state barely moved), so the applied thrust is
    # hover + (command - hover)(1 - e^(-Ts/tau)) up to that motion: bounded by 5 % of the step.
    expected = p.hover_thrust + (T_clip - p.hover_thrust) * (1.0 - math.exp(-p.Ts / tau))
    step = np.abs(T_clip - p.hover_thrust)
    np.testing.assert_allclose(lagged._T, expected, rtol=0, atol=float(0.05 * step.max()))
    assert lagged.last_interval is not None
    np.testing.assert_allclose(lagged.last_interval.applied, p.hover_thrust, rtol=0, atol=1e-12)
    # Ideal rotors fly differently: the lag is really in the loop.
    ideal = NonlinearPlant(QuadrotorParameters(), inner_rate_hz=inner_rate_hz)
    ideal.reset(np.zeros(8))
    ideal.advance(v, p.Ts)
    assert np.max(np.abs(ideal.native_state[9:12] - lagged.native_state[9:12])) > 1e-3


def test_hover_is_an_equilibrium_with_the_lag() -> None:
    p = QuadrotorParameters(tau_m=0.005)
    plant = NonlinearPlant(p)
    plant.reset(np.zeros(8))
    for _ in range(20):
        plant.advance(np.zeros(2), p.Ts)
    np.testing.assert_allclose(plant.native_state, np.zeros(12), rtol=0, atol=1e-9)
    np.testing.assert_allclose(plant._T, p.hover_thrust, rtol=0, atol=1e-9)


def test_rotorpy_takes_the_vehicles_tau_m() -> None:
    pytest.importorskip("rotorpy")
    from refgov.flight.plants.rotorpy_plant import DEFAULT_TAU_M, RotorPyPlant

    assert RotorPyPlant(QuadrotorParameters()).vehicle.tau_m == DEFAULT_TAU_M
    assert RotorPyPlant(QuadrotorParameters(tau_m=0.072)).vehicle.tau_m == pytest.approx(0.072, rel=0, abs=0)
    assert RotorPyPlant(QuadrotorParameters(tau_m=0.072), tau_m=0.01).vehicle.tau_m == pytest.approx(0.01, rel=0, abs=0)
