"""Where the design model stops being the vehicle: said aloud, as warnings (never refusals).

Two checks on the parameters of a design (docs/design.md section 8):

- **Small angles.** The design model's horizontal acceleration is ``g theta`` (Eq. 4); with
  altitude held, the rigid body's is ``g tan(theta)``. Its relative error ``tan(a) / a - 1``
  passes :data:`SMALL_ANGLE_ERROR` (5 %) at :func:`small_angle_limit` = 21.55 deg. The paper's
  own limit, 25 deg (the default), is past it: 6.9 %. So that the default does not print a
  line on every run, the warning is for limits above :data:`PAPER_LIMIT_DEG`, and the default's
  6.9 % is said once, in the design's own output (``refgov design``) and in the docs.
- **The sample period against the inner loop.** The governor holds its reference for ``Ts``
  while the closed loop it drives (``s' = F s + G v``, Eqs. 20, 31: on each axis the velocity
  and attitude loop ``s^3 + k3 s^2 + k2 s + k1``, and the position integrators) responds. The sets are checked at the samples; when
  ``Ts`` is not small against the loop's fastest time constant ``1 / |lambda|max``, the motion
  between samples is a large part of the transient, and a real autopilot's loop (sampled,
  delayed) is far from the continuous one the sets assume. The warning is for
  ``Ts |lambda|max >`` :data:`MAX_TS_POLE_PRODUCT` (0.5: at most two samples per fastest time
  constant); the defaults give 0.107 (Ts = 10 ms, |lambda|max = 10.7 rad/s).
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from refgov.base.errors import RefgovWarning

__all__ = [
    "MAX_TS_POLE_PRODUCT", "PAPER_LIMIT_DEG", "SMALL_ANGLE_ERROR", "fastest_pole",
    "model_validity_warnings", "small_angle_error", "small_angle_limit", "warn_model_validity",
]

#: The small-angle model's largest acceptable relative error ``tan(a) / a - 1``.
SMALL_ANGLE_ERROR: float = 0.05
#: The paper's pitch and roll limit, deg (the default): warned about only above it.
PAPER_LIMIT_DEG: float = 25.0
#: The largest ``Ts |lambda|max`` without a warning.
MAX_TS_POLE_PRODUCT: float = 0.5


def small_angle_error(angle: float) -> float:
    """``tan(a) / a - 1``: how much the model's ``g a`` understates ``g tan(a)``, for ``a`` in rad.

    Parameters
    ----------
    angle : float
        The angle, rad, in ``(0, pi/2)``; 0 gives 0 (the limit).

    Returns
    -------
    float
    """
    a = abs(float(angle))
    return 0.0 if a == 0.0 else math.tan(a) / a - 1.0


def small_angle_limit(error: float = SMALL_ANGLE_ERROR) -> float:
    """The angle (rad) where :func:`small_angle_error` reaches ``error`` (bisection: the error
    increases strictly on ``(0, pi/2)``).

    Parameters
    ----------
    error : float
        A relative error > 0.

    Returns
    -------
    float
    """
    from scipy.optimize import brentq

    return float(brentq(lambda a: small_angle_error(a) - error, 1e-6, math.pi / 2 - 1e-9, xtol=1e-15))


def fastest_pole(params: Any) -> float:
    """``|lambda|max`` of the closed loop the governor's reference drives, rad/s: the
    eigenvalues of ``F`` in ``s' = F s + G v`` (:func:`refgov.quadrotor.closed_loop.plant_closed_loop`).

    Parameters
    ----------
    params : QuadrotorParameters

    Returns
    -------
    float
    """
    from refgov.quadrotor.closed_loop import plant_closed_loop

    F, _ = plant_closed_loop(params)
    return float(np.max(np.abs(np.linalg.eigvals(F))))


def model_validity_warnings(params: Any) -> list[str]:
    """The one-line warnings the parameters deserve (module docstring), with their numbers.

    Parameters
    ----------
    params : QuadrotorParameters

    Returns
    -------
    list of str
        Empty when the model is within its depth.
    """
    out = []
    limit = math.degrees(small_angle_limit())
    value = max(params.theta_max, params.phi_max)
    name = ("pitch and roll" if params.theta_max == params.phi_max
            else "pitch" if params.theta_max > params.phi_max else "roll")
    deg = math.degrees(value)
    if deg > PAPER_LIMIT_DEG and small_angle_error(value) > SMALL_ANGLE_ERROR:
        out.append(
            f"{name} limit {deg:.4g} deg: the design model's small-angle acceleration g a is "
            f"{100 * small_angle_error(value):.3g} % below the rigid body's g tan(a) there "
            f"({100 * SMALL_ANGLE_ERROR:g} % at {limit:.1f} deg, "
            f"{100 * small_angle_error(math.radians(PAPER_LIMIT_DEG)):.2g} % at the paper's "
            f"{PAPER_LIMIT_DEG:g} deg); fly the nonlinear plant or a robust design "
            "(model_mismatch = \"nonlinear\") before trusting the envelope")
    pole = fastest_pole(params)
    if params.Ts * pole > MAX_TS_POLE_PRODUCT:
        out.append(
            f"Ts = {params.Ts:g} s is long for the inner loop: its fastest closed-loop pole is "
            f"{pole:.3g} rad/s (time constant {1e3 / pole:.3g} ms), Ts |lambda| = "
            f"{params.Ts * pole:.3g} > {MAX_TS_POLE_PRODUCT:g}; the sets hold at the samples, "
            f"but the motion between them (and a real autopilot's sampled loop) is no longer "
            f"small: keep Ts <= {1e3 * MAX_TS_POLE_PRODUCT / pole:.3g} ms with these gains")
    return out


def warn_model_validity(params: Any) -> None:
    """Issue :func:`model_validity_warnings` as :class:`~refgov.base.errors.RefgovWarning`
    (Python shows each text once per process; the command line prints one line each).

    Parameters
    ----------
    params : QuadrotorParameters
    """
    for message in model_validity_warnings(params):
        warnings.warn(message, RefgovWarning, stacklevel=3)
