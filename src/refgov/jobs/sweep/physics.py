"""What the physics allows on a circle: the tilt it needs and the fastest feasible rate.

On the linearised model (Eqs. 4-5, A = B = 0) the translational dynamics are
``v_x' = g theta - d_x v_x`` and ``v_y' = -g phi - d_y v_y``. A drone that follows the circle
``x = R cos(w t), y = R sin(w t)`` exactly therefore flies

    theta = (x'' + d_x x') / g,   phi = -(y'' + d_y y') / g,

sinusoids of amplitude ``R w sqrt(w^2 + d_x^2) / g`` (pitch) and ``R w sqrt(w^2 + d_y^2) / g``
(roll). This does not depend on the controller: it is the tilt any controller needs to stay on
the circle, so ``|theta| <= theta_max`` and ``|phi| <= phi_max`` bound the feasible rates.
"""

from __future__ import annotations

import math

import numpy as np

from refgov.base.errors import ConfigError
from refgov.quadrotor.parameters import QuadrotorParameters

__all__ = ["required_tilt", "feasible_rate"]


def required_tilt(
    radius: float | np.ndarray, rate: float | np.ndarray, params: QuadrotorParameters
) -> tuple[np.ndarray, np.ndarray]:
    """Pitch and roll amplitudes needed to fly a circle on the linearised model, rad.

    Parameters
    ----------
    radius : float or array_like
        R, m.
    rate : float or array_like
        w, rad/s (broadcast against ``radius``).
    params : QuadrotorParameters
        Supplies ``g``, ``d_x``, ``d_y``.

    Returns
    -------
    pitch, roll : ndarray
        ``R |w| sqrt(w^2 + d_x^2) / g`` and ``R |w| sqrt(w^2 + d_y^2) / g``.
    """
    R = np.asarray(radius, dtype=float)
    w = np.abs(np.asarray(rate, dtype=float))
    pitch = R * w * np.sqrt(w**2 + params.d_x**2) / params.g
    roll = R * w * np.sqrt(w**2 + params.d_y**2) / params.g
    return pitch, roll


def _rate_for_tilt(radius: float, d: float, tilt: float, g: float) -> float:
    # R w sqrt(w^2 + d^2) = g tilt  <=>  u^2 + d^2 u - (g tilt / R)^2 = 0 with u = w^2 >= 0.
    c = (g * tilt / radius) ** 2
    u = 0.5 * (-(d**2) + math.sqrt(d**4 + 4.0 * c))
    return math.sqrt(u)


def feasible_rate(radius: float, params: QuadrotorParameters) -> float:
    """The largest angular rate at which the circle of radius R stays within the tilt limits.

    The physical 25-deg feasibility boundary (docs/design.md section 2): the ``w`` at which
    ``R w sqrt(w^2 + d^2) = g theta_max``, solved in closed form for both axes (pitch with
    ``d_x, theta_max``; roll with ``d_y, phi_max``) and the smaller kept. With equal limits this
    is the root with ``d = max(d_x, d_y)``. About 1.49 rad/s at R = 1.8 m with the default
    parameters. It bounds only the tilt; the rotor-thrust limits are not part of it (on the
    settled circle they are far from binding with the default vehicle).

    Parameters
    ----------
    radius : float
        R, m (positive).
    params : QuadrotorParameters

    Returns
    -------
    float
        w_max, rad/s.

    Raises
    ------
    ConfigError
        If the radius is not a positive number.
    """
    R = float(radius)
    if not (math.isfinite(R) and R > 0.0):
        raise ConfigError(f"The circle radius must be positive, got {radius!r}.")
    return min(
        _rate_for_tilt(R, params.d_x, params.theta_max, params.g),
        _rate_for_tilt(R, params.d_y, params.phi_max, params.g),
    )
