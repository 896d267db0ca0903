"""Shared helpers of the quadrotor tests."""

from __future__ import annotations

import numpy as np
import pytest

from refgov.quadrotor.parameters import QuadrotorParameters


def random_parameters(rng: np.random.Generator, *, layout: str = "plus", aero_scale: float = 0.02) -> QuadrotorParameters:
    """Valid parameters with random drag, random aerodynamic matrices and random (Hurwitz) gains."""
    k3 = rng.uniform(5.0, 30.0)
    k2 = rng.uniform(20.0, 200.0)
    k1 = rng.uniform(0.1, 0.9) * k2 * k3  # Routh-Hurwitz: k2 k3 > k1 > 0
    return QuadrotorParameters(
        d_x=rng.uniform(0.0, 1.0),
        d_y=rng.uniform(0.0, 1.0),
        A_aero=rng.uniform(-aero_scale, aero_scale, (3, 3)),
        B_aero=rng.uniform(-aero_scale, aero_scale, (3, 3)),
        k_p=rng.uniform(0.5, 4.0),
        k1=k1,
        k2=k2,
        k3=k3,
        m=rng.uniform(0.3, 2.0),
        J_xx=rng.uniform(1e-3, 1e-2),
        J_yy=rng.uniform(1e-3, 1e-2),
        J_zz=rng.uniform(1e-3, 2e-2),
        l=rng.uniform(0.08, 0.3),
        rho=rng.uniform(0.005, 0.05),
        T_max=50.0,
        layout=layout,
    )


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20240611)


@pytest.fixture
def paper() -> QuadrotorParameters:
    return QuadrotorParameters()


@pytest.fixture
def make_params():
    """The :func:`random_parameters` factory, as a fixture (conftest modules are not imported)."""
    return random_parameters
