"""The autopilot's answer instead of a governor: the feedforward acceleration capped per axis.

An autopilot limits tilt by limiting the horizontal acceleration it asks for: in level flight a
thrust axis tilted by ``theta`` accelerates the drone by ``g tan(theta)``, so a tilt limit
``theta_max`` becomes the acceleration cap ``g tan(theta_max)``. :class:`ClampPolicy` applies this
cap to the paper's controller, per axis, and nothing else: there is no set and no prediction, the
rotors simply saturate on a plant that clips them.

**What is capped, in terms of the paper's references.** The nominal references are
``v_lon_nom = r2 / k1`` and ``v_lat_nom = r1 / k1`` (Eqs. 22, 30), state feedback plus the
trajectory's feedforward (:func:`refgov.quadrotor.control.reference_feedforward`)::

    r / k1 = (G s)/k1 + [k1 kp c + (k1 + k2 kp) c'] / k1 + [(k2 + kp k3) a + (kp + k3) a' + a''] / k1

per axis, with ``c`` the trajectory's coordinate and ``a = c''`` its acceleration (so
``a' = c'''``, ``a'' = c''''``). The last bracket is the acceleration feedforward. The clamp
replaces ``a`` by ``sat(a) = clip(a, -a_max, a_max)`` and its derivatives by those of ``sat(a)``:
``a'`` and ``a''`` where ``|a| < a_max``, 0 where the cap holds (the impulses of ``sat(a)''`` at
the instants the cap engages are dropped: a sampled reference cannot apply them). So::

    v_clamp = v_nom - [(k2 + kp k3) (a - sat a) + (kp + k3) (a' - sat(a)') + (a'' - sat(a)'')] / k1,

with ``a_max = g tan(theta_max)`` on x (pitch accelerates along x, Eq. 4) and ``g tan(phi_max)``
on y (roll, Eq. 5). The state feedback ``G s`` and the position and velocity feedforward are left
as they are: when the drone falls behind, the feedback still asks for more than the cap, which
is why the clamp does not keep the envelope (nor does it account for drag: the model's tilt is
``theta = (a + d_x v_x) / g``, Eq. 4).
"""

from __future__ import annotations

import math
import time

import numpy as np

from refgov.core.governors.polynomial import GovernorStep
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.flat_output import Trajectory

__all__ = ["ClampPolicy", "acceleration_caps", "clamp_correction"]

#: Samples of the trajectory evaluated at once (the engine's grid ``t0 + k Ts``).
_CHUNK: int = 1024


def acceleration_caps(params: QuadrotorParameters) -> np.ndarray:
    """``[g tan(theta_max), g tan(phi_max)]``, m/s^2: the per-axis cap on the feedforward acceleration."""
    return np.array([params.g * math.tan(params.theta_max), params.g * math.tan(params.phi_max)])


def clamp_correction(
    params: QuadrotorParameters, d2: np.ndarray, d3: np.ndarray, d4: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """What the clamp subtracts from ``v_nom``, and how hard the cap holds.

    Parameters
    ----------
    params : QuadrotorParameters
    d2, d3, d4 : ndarray, shape (..., 2)
        The trajectory's 2nd to 4th derivatives (``a``, ``a'``, ``a''``), m/s^2, m/s^3, m/s^4.

    Returns
    -------
    correction : ndarray, shape (..., 2)
        ``[(k2 + kp k3)(a - sat a) + (kp + k3)(a' - sat(a)') + (a'' - sat(a)'')] / k1``, m/s
        (module docstring).
    ratio : ndarray, shape (...)
        ``min(1, a_max / |a|)`` of the more limited axis: 1 where the cap is not engaged.
    """
    p = params
    caps = acceleration_caps(p)
    a = np.asarray(d2, dtype=float)
    capped = np.abs(a) >= caps
    saturated = np.clip(a, -caps, caps)
    excess_a = a - saturated
    excess_d3 = np.where(capped, np.asarray(d3, dtype=float), 0.0)
    excess_d4 = np.where(capped, np.asarray(d4, dtype=float), 0.0)
    correction = ((p.k2 + p.k_p * p.k3) * excess_a + (p.k_p + p.k3) * excess_d3 + excess_d4) / p.k1
    with np.errstate(divide="ignore"):
        ratio = np.min(np.where(capped, caps / np.abs(a), 1.0), axis=-1)
    return correction, ratio


class ClampPolicy:
    """No governor: ``v_nom`` with the trajectory's acceleration feedforward capped per axis.

    A :class:`refgov.flight.simulation.ReferencePolicy` (module docstring for exactly what is capped).

    Parameters
    ----------
    params : QuadrotorParameters
    trajectory : Trajectory
        The path being flown (its derivatives give the feedforward the cap acts on); it must be
        the trajectory the simulation flies.

    Attributes
    ----------
    label : str
        ``"clamp"``.
    initial_kappa : float
        Set by :meth:`reset`: the cap ratio at ``t0``.
    last_step_seconds : float or None
        Cost of the last call, s.

    Notes
    -----
    The ``kappa`` this policy reports is ``min(1, a_max / |a|)`` of the more limited axis: 1
    when nothing is capped, so the summary's active fraction is the share of samples at which
    the cap held.
    """

    label: str = "clamp"

    def __init__(self, params: QuadrotorParameters, trajectory: Trajectory) -> None:
        self.params = params
        self.trajectory = trajectory
        self.initial_kappa = 1.0
        self.last_step_seconds: float | None = None
        self._t0 = 0.0
        self._times = np.empty(0)
        self._corrections = np.empty((0, 2))
        self._ratios = np.empty(0)

    def _extend(self, count: int) -> None:
        """Corrections on the next ``count`` samples ``t0 + k Ts`` (one vectorised evaluation)."""
        start = self._times.size
        times = self._t0 + np.arange(start, start + count) * self.params.Ts
        flat = self.trajectory.flat(times)
        correction, ratio = clamp_correction(self.params, flat.d2, flat.d3, flat.d4)
        self._times = np.concatenate([self._times, times])
        self._corrections = np.concatenate([self._corrections, correction])
        self._ratios = np.concatenate([self._ratios, ratio])

    def _clamped(self, t: float, v_nom: np.ndarray) -> tuple[np.ndarray, float]:
        k = int(round((t - self._t0) / self.params.Ts))
        if k >= 0:
            while k >= self._times.size:
                self._extend(_CHUNK)
            if self._times[k] == t:  # a sample of the grid: the precomputed correction
                return np.asarray(v_nom, dtype=float) - self._corrections[k], float(self._ratios[k])
        flat = self.trajectory.flat(np.array([t]))
        correction, ratio = clamp_correction(self.params, flat.d2[0], flat.d3[0], flat.d4[0])
        return np.asarray(v_nom, dtype=float) - correction, float(ratio)

    def reset(self, t0: float, s0: np.ndarray, v_nom0: np.ndarray) -> np.ndarray:
        """The clamped nominal reference at ``t0``."""
        del s0
        start = time.perf_counter()
        self._t0 = float(t0)
        self._times = np.empty(0)
        self._corrections = np.empty((0, 2))
        self._ratios = np.empty(0)
        v, self.initial_kappa = self._clamped(t0, v_nom0)
        self.last_step_seconds = time.perf_counter() - start
        return v

    def step(self, t: float, s: np.ndarray, v_nom: np.ndarray) -> GovernorStep:
        """The clamped nominal reference at ``t`` (always "admissible": nothing is checked)."""
        del s
        start = time.perf_counter()
        v, ratio = self._clamped(t, v_nom)
        self.last_step_seconds = time.perf_counter() - start
        return GovernorStep(v, ratio, True)
