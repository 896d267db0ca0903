"""The Crazyflie as a refgov vehicle, from crazyflow's own parameters (docs/crazyflow.md).

:func:`crazyflie_vehicle` turns crazyflow's first-principles parameters of ``cf2x_L250`` into the
fields of :class:`~refgov.quadrotor.parameters.QuadrotorParameters`: the physical ones
(:func:`refgov.flight.plants.crazyflow_plant.crazyflie_fields`: mass, inertia, arm, thrust limit,
torque ratio, drag) and three choices, each made here:

- ``thrust_margin = thrust_min``: crazyflow clips each rotor's command to ``[thrust_min,
  thrust_max]``, so the design keeps the commanded thrusts inside it;
- the angle limits (:data:`ANGLE_LIMIT_DEG`): the Crazyflie's thrust-to-weight ratio is 1.49
  (the paper's vehicle 3.0); at 20 deg the rotors need ``hover / cos(20 deg)`` = 0.086 N of the
  0.107 N the margin leaves;
- the gains: the paper's closed-loop poles slowed by :data:`GAIN_SCALE` (``k_p``, ``k3`` times
  s, ``k2`` times s^2, ``k1`` times s^3): crazyflow's rotors lag their command by 0.14 s spinning
  up and 0.11 s spinning down at hover, and the paper's loop, designed for rotors without lag,
  oscillates on it with a growing amplitude (measured: pitch 0.07 to 0.35 rad in 4 s).

:func:`scaled_scenarios`: the paper's scenarios on the Crazyflie. Lengths (radius, start offset,
the figure eight's size) by the arms' ratio ``l / 0.14 m``, rates so that the centripetal
acceleration ``R w^2`` takes the same share of ``g tan(limit)`` as on the paper's vehicle at 25
deg: ``w' = w sqrt(tan(limit) / tan(25 deg) / ratio)``. So paper-b stays well inside the limits
on its circle, and paper-c is past them (infeasible), as in the paper.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from refgov.flight.plants.crazyflow_plant import DRONE, crazyflie_fields
from refgov.quadrotor.parameters import QuadrotorParameters

__all__ = ["ANGLE_LIMIT_DEG", "GAIN_SCALE", "GUARANTEE", "ROBUST", "crazyflie_vehicle", "crazyflie_parameters",
           "guarantee_vehicle", "lagged_gains", "rotor_time_constants", "scaled_scenarios", "size_and_rate_scales"]

#: Pitch and roll limits of the Crazyflie, deg.
ANGLE_LIMIT_DEG: float = 20.0
#: The factor on the paper's closed-loop poles (module docstring).
GAIN_SCALE: float = 0.5
#: The paper's arm, m, and angle limit, deg (the defaults of QuadrotorParameters).
PAPER_ARM_M: float = 0.14
PAPER_LIMIT_DEG: float = 25.0
#: The paper's scenarios: (name, kind, size (radius or scale, m), rate (rad/s), start offset (m)).
PAPER_SCENARIOS: tuple[tuple[str, str, float, float, tuple[float, float]], ...] = (
    ("paper-b", "circle", 1.8, 1.0, (2.0, 2.0)),
    ("paper-c", "circle", 1.8, 2.0, (0.5, 0.5)),
    ("lemniscate", "lemniscate", 2.5, 1.0, (0.0, 0.0)),
)
#: The robust design measured on the Crazyflie: the tilt loop's, wind and speed rows scaled down.
ROBUST: dict[str, Any] = {"wind_max": [0.5, 0.5], "model_mismatch": "nonlinear", "inner_loop": "tilt",
                          "rate_max_deg_s": 75.0, "speed_max_mps": 2.0}


#: The guarantee's design (``examples/crazyflie-guarantee.toml``): crazyflow's rotors as a thrust
#: lag, the tilt loop at 500 Hz (``model_mismatch = "crazyflow"``), a small envelope.
GUARANTEE: dict[str, Any] = {"wind_max": [0.0, 0.0], "model_mismatch": "crazyflow", "rate_max_deg_s": 45.0,
                             "speed_max_mps": 2.0}


def lagged_gains(tau: float, drag: float) -> dict[str, float]:
    """``k1``, ``k2``, ``k3`` that put the lagged velocity loop's four poles at ``-(d + 1/tau) / 4``.

    With a first-order lag ``a' = (u - a) / tau`` on the torque law
    (:func:`refgov.quadrotor.closed_loop.lagged_closed_loop_matrices`) each axis' characteristic
    polynomial is ``s^4 + (d + 1/tau) s^3 + (k3 s^2 + k2 s + k1) / tau`` (the law cancels the drag
    ``d`` in the lag-free loop, Eq. 18): the gains set the three lower coefficients, and the poles'
    sum is ``-(d + 1/tau)`` whatever they are. Four equal real poles ``-sigma``, ``sigma = (d +
    1/tau) / 4``, give the largest decay rate of the slowest pole that the sum allows, without
    overshoot: ``k3 = 6 tau sigma^2``, ``k2 = 4 tau sigma^3``, ``k1 = tau sigma^4``.

    Parameters
    ----------
    tau : float
        The thrust lag, s.
    drag : float
        ``d`` (``d_x = d_y``), 1/s.

    Returns
    -------
    dict
        ``{"k1": ..., "k2": ..., "k3": ...}``.
    """
    sigma = (drag + 1.0 / tau) / 4.0
    return {"k1": tau * sigma**4, "k2": 4.0 * tau * sigma**3, "k3": 6.0 * tau * sigma**2}


def guarantee_vehicle(cf: Mapping[str, Any]) -> dict[str, Any]:
    """The Crazyflie for ``model_mismatch = "crazyflow"``: :func:`crazyflie_vehicle` with ``tau_m``
    the thrust lag that minimises crazyflow's rotor residual over the design's thrusts
    (:func:`refgov.quadrotor.crazyflow_rotors.nominal_tau`) and the gains of :func:`lagged_gains`.

    Parameters
    ----------
    cf : Mapping
        crazyflow's parameters (as :func:`crazyflie_vehicle`).

    Returns
    -------
    dict
    """
    from refgov.quadrotor import crazyflow_rotors

    fields = crazyflie_vehicle(cf)
    model = crazyflow_rotors.CrazyflowRotors.from_crazyflow(cf)
    tau = crazyflow_rotors.nominal_tau(model, crazyflow_rotors.THRUST_FLOOR * model.hover_thrust, model.thrust_max)
    fields.update(lagged_gains(tau, fields["d_x"]))
    fields["tau_m"] = tau
    return fields


def crazyflie_vehicle(cf: Mapping[str, Any]) -> dict[str, Any]:
    """The Crazyflie's fields: crazyflow's physical ones, the margin, the limits, the gains.

    Parameters
    ----------
    cf : Mapping
        crazyflow's ``load_params`` of the first-principles model (``thrust_min`` too).

    Returns
    -------
    dict
        A mapping :meth:`QuadrotorParameters.from_mapping` takes (angles in deg).
    """
    fields = crazyflie_fields(cf)
    base = QuadrotorParameters()
    s = GAIN_SCALE
    fields.update({
        "thrust_margin": float(np.asarray(cf["thrust_min"])),
        "theta_max_deg": ANGLE_LIMIT_DEG, "phi_max_deg": ANGLE_LIMIT_DEG,
        "k_p": base.k_p * s, "k3": base.k3 * s, "k2": base.k2 * s**2, "k1": base.k1 * s**3,
    })  # fmt: skip
    return fields


def crazyflie_parameters() -> QuadrotorParameters:
    """The Crazyflie of the installed crazyflow (starts its process to read the parameters).

    Returns
    -------
    QuadrotorParameters

    Raises
    ------
    ConfigError
        When crazyflow is not installed (naming the extra).
    """
    from refgov.flight.plants.crazyflow_plant import _worker

    return QuadrotorParameters.from_mapping(crazyflie_vehicle(_worker(500, DRONE, "euler", True).info["params"]))


def rotor_time_constants(cf: Mapping[str, Any], thrust: float) -> tuple[float, float]:
    """crazyflow's rotor time constants at the speed of ``thrust`` (N), spinning up and down, s.

    Its rotor speed follows the command ``c`` as ``w' = a1 (c - w) + a2 (c^2 - w^2)`` when
    ``c > w`` and with ``d1, d2`` otherwise (``rotor_dyn_coef = [a1, a2, d1, d2]``); linearised
    at ``w``, that is ``1 / (a1 + 2 a2 w)`` up and ``1 / (d1 + 2 d2 w)`` down.

    Parameters
    ----------
    cf : Mapping
        crazyflow's parameters (``rpm2thrust``, ``rotor_dyn_coef``).
    thrust : float
        The rotor thrust at which to linearise, N (the hover thrust, say).

    Returns
    -------
    (float, float)
        Up and down time constants, s.
    """
    k0, k1, k2 = (float(x) for x in np.asarray(cf["rpm2thrust"], dtype=float).reshape(-1))
    w = (-k1 + math.sqrt(k1 * k1 - 4 * k2 * (k0 - thrust))) / (2 * k2)
    a1, a2, d1, d2 = (float(x) for x in np.asarray(cf["rotor_dyn_coef"], dtype=float).reshape(-1))
    return 1.0 / (a1 + 2 * a2 * w), 1.0 / (d1 + 2 * d2 * w)


def size_and_rate_scales(params: QuadrotorParameters) -> tuple[float, float]:
    """The factors on the paper's lengths and rates for ``params`` (module docstring)."""
    size = params.l / PAPER_ARM_M
    limit = min(params.theta_max, params.phi_max)
    return size, math.sqrt(math.tan(limit) / math.tan(math.radians(PAPER_LIMIT_DEG)) / size)


def scaled_scenarios(params: QuadrotorParameters, duration: float = 20.0) -> dict[str, dict[str, Any]]:
    """The paper's paper-b, paper-c and lemniscate scaled to ``params``.

    Parameters
    ----------
    params : QuadrotorParameters
    duration : float
        s.

    Returns
    -------
    dict
        name -> ``{"scenario": {start_offset, duration}, "trajectory": {kind, radius or scale,
        rate}}``: a config file's ``[scenario]`` and ``[trajectory]`` tables.
    """
    size, rate = size_and_rate_scales(params)
    out = {}
    for name, kind, length, w, offset in PAPER_SCENARIOS:
        key = "radius" if kind == "circle" else "scale"
        out[name] = {"scenario": {"start_offset": [offset[0] * size, offset[1] * size], "duration": float(duration)},
                     "trajectory": {"kind": kind, key: length * size, "rate": w * rate}}
    return out
