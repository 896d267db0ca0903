"""Helpers of the plant tests: short flights and thrusts recomputed independently of the plants."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from refgov.flight.plants import make_plant
from refgov.quadrotor.control import torque_commands
from refgov.quadrotor.governor import EnvelopeGovernor
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import mixing_matrix
from refgov.quadrotor.scenarios import get_scenario
from refgov.flight.simulation import SimulationResult, simulate

PARAMS = QuadrotorParameters()
#: Length of the short governed flights, s (the largest excursions happen in the first 0.5 s).
SHORT_S = 3.0


def fly_short(plant: str, scenario: str, design, governed: bool = True, **options) -> SimulationResult:  # noqa: ANN001
    sc = get_scenario(scenario)
    policy = EnvelopeGovernor(design) if governed else None
    return simulate(
        PARAMS, sc.trajectory(), sc.initial_state(PARAMS), SHORT_S, policy, scenario=scenario,
        plant=make_plant(plant, PARAMS, **options),
    )


def expected_thrusts(p: QuadrotorParameters, X: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotor thrusts the inner loop commands, recomputed independently from native 12-states.

    ``X = [x, y, z, v_x, v_y, v_z, phi, theta, psi, p, q, r]``: the library's vectorised
    ``torque_commands`` (Eqs. 11, 19, 29, 10) on ``[x, y, v_x, theta, q, v_y, phi, p]``, the yaw
    loop ``J_zz (-16 psi - 8 r)``, the tilt-compensated altitude loop ``m (g + (R D R^T v)_z -
    9 z - 6 v_z) / R_33`` with R from scipy, then ``M_eff^-1`` (Eq. 32).
    """
    s = X[:, [0, 1, 3, 7, 10, 4, 6, 9]]
    tau1, tau2, tau3 = torque_commands(p, s, v)
    tau3 = tau3 + p.J_zz * (-16.0 * X[:, 8] - 8.0 * X[:, 11])
    R = Rotation.from_euler("ZYX", X[:, [8, 7, 6]]).as_matrix()
    vel = X[:, 3:6]
    vb = np.einsum("kji,kj->ki", R, vel)
    drag = np.einsum("kij,kj->ki", R, vb * np.array([p.d_x, p.d_y, 0.0]))
    c = (p.g + drag[:, 2] - 9.0 * X[:, 2] - 6.0 * X[:, 5]) / R[:, 2, 2]
    W = np.stack([p.m * c, tau1, tau2, tau3], axis=-1)
    return np.linalg.solve(mixing_matrix(p), W.T).T


def rotorpy_native12(N17: np.ndarray) -> np.ndarray:
    """RotorPy native states ``[x, v, q (xyzw), w, rotor speeds]`` to the 12-state above (scipy)."""
    eul = Rotation.from_quat(N17[:, 6:10]).as_euler("ZYX")  # psi, theta, phi
    X = np.zeros((N17.shape[0], 12))
    X[:, 0:6] = N17[:, 0:6]
    X[:, 6], X[:, 7], X[:, 8] = eul[:, 2], eul[:, 1], eul[:, 0]
    X[:, 9:12] = N17[:, 10:13]
    return X


