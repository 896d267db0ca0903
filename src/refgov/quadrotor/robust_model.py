"""The robust design's model between samples: its axes, the flow inside a sample period
(continuous, or with the torque laws sampled and held), and what a bounded disturbance reaches.

Per axis the design state is ``X = [v, theta, q]`` (with a motor lag ``[v, theta, q, a]``) and the
reference ``v`` held inside a period (Eqs. 20, 31; :mod:`refgov.quadrotor.robust`). A loop
sampled at ``inner_rate_hz`` computes the torque law at its samples and holds it: the design model
is then the *held* one (:func:`held_split`, :mod:`refgov.core.sets.held`), exact for the law's
own motion between samples, and only what the held law leaves (the rigid body's drift under held
torques) is a disturbance.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from refgov.core.reproducible import expm
from refgov.core.sets import Zonotope, held_disturbance, held_flow, sampled_disturbance
from refgov.quadrotor.closed_loop import LAG_INDEX, closed_loop_matrices, lagged_closed_loop_matrices
from refgov.quadrotor.model import Z_LAT, Z_LON
from refgov.quadrotor.parameters import QuadrotorParameters

__all__ = ["DisturbanceBounds", "held_split", "intra_sample_map", "sampled_design_system", "state_size"]


@dataclasses.dataclass(frozen=True)
class DisturbanceBounds:
    """The bounds a robust design is computed for.

    Attributes
    ----------
    lon, lat : ndarray, shape (3,)
        ``dbar`` of the channels ``[v_x', theta', q']`` and ``[v_y', phi', p']``: m/s^2, rad/s,
        rad/s^2.
    eta_up, eta_down : float
        Bounds of the output disturbance of every rotor thrust, N: the commanded thrust may
        exceed Eq. (34)'s by up to ``eta_up`` and fall short by up to ``eta_down``.
    lon_rate, lat_rate : ndarray, shape (3,)
        Bounds of the time derivatives of the angle and rate channels (entries 1 and 2; entry 0,
        the velocity channel, may jump: a gust). Used only between samples.
    sources : dict
        The share of each cause, for the report (``{"wind": {...}, "mismatch": {...}}``).
    lag_sawtooth : float or None
        With a motor lag and a sampled inner loop: the lag channels' bound is a sawtooth of this
        period (s), 0 at the loop's samples and rising linearly to the entry in ``lon``/``lat``
        (:func:`refgov.core.sets.sampled_disturbance`'s ``sawtooth``); None: constant.
    held_period : float or None
        A sampled inner loop's period (s) when the design model is the *held* one: the torque
        laws computed at the loop's samples and held (:func:`held_split`,
        :mod:`refgov.core.sets.held`). Then the rate channel's entry (and with a lag the lag
        channel's) is a sawtooth's height, 0 at the loop's samples: what the held law leaves.
        None: the continuous design model.
    steady : (ndarray, ndarray) or None
        Per axis (lon, lat), the constant part of each entry of ``lon``/``lat`` that is otherwise
        a sawtooth's height (``lag_sawtooth``, ``held_period``): the entry is then the sum, a
        constant bound plus a sawtooth (crazyflow's rotor residual, :mod:`refgov.quadrotor.crazyflow_rotors`,
        is not 0 at the loop's samples). None: no constant part.
    """

    lon: np.ndarray
    lat: np.ndarray
    eta_up: float
    eta_down: float
    lon_rate: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    lat_rate: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    sources: dict[str, Any] = dataclasses.field(default_factory=dict)
    lag_sawtooth: float | None = None
    held_period: float | None = None
    steady: tuple[np.ndarray, np.ndarray] | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain values."""
        return {"lon": self.lon.tolist(), "lat": self.lat.tolist(), "eta_up_N": self.eta_up,
                "eta_down_N": self.eta_down, "lon_rate": self.lon_rate.tolist(),
                "lat_rate": self.lat_rate.tolist(), "sources": self.sources,
                **({} if self.held_period is None else {"held_period_s": self.held_period})}



def _axis_generators(params: QuadrotorParameters, lag: float | None = None,
                     ) -> list[tuple[tuple[int, ...], np.ndarray, np.ndarray, int]]:
    """Per axis: design-state indices of ``X``, ``A``, ``B`` (continuous, Eqs. 20, 31), reference index.

    With a motor ``lag`` (``tau_m``, s) the axes are those of
    :func:`refgov.quadrotor.closed_loop.lagged_closed_loop_matrices`, ``X = [v, theta, q, a]``,
    their lag states at :data:`refgov.quadrotor.closed_loop.LAG_INDEX`.
    """
    if lag is None:
        A_lon, B_lon, A_lat, B_lat = closed_loop_matrices(params)
        return [(Z_LON, A_lon, B_lon, 3), (Z_LAT, A_lat, B_lat, 7)]
    A_lon, B_lon, A_lat, B_lat = lagged_closed_loop_matrices(params, lag)
    return [(Z_LON + (LAG_INDEX[0],), A_lon, B_lon, 3), (Z_LAT + (LAG_INDEX[1],), A_lat, B_lat, 7)]


def state_size(lag: float | None = None) -> int:
    """The design state's length: 8, or 10 with a motor lag's two lag states."""
    return 8 if lag is None else 10


def held_split(A: np.ndarray, lag: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """An axis' loop ``A`` (``X = [v, theta, q]``, or ``[v, theta, q, a]`` with a ``lag``, and
    optionally the reference's column and row appended) as ``(A_c, A_h)`` of a law sampled and held
    (:mod:`refgov.core.sets.held`): the torque law's row -- ``q' = u(X, v)``, or with a lag the
    law's part ``u(X, v) / tau_m`` of ``a' = (u - a) / tau_m`` -- is computed at the loop's samples
    and held (``A_h``); the kinematics and the lag's own ``-a / tau_m`` act continuously (``A_c``).
    """
    law = 2 if lag is None else 3
    A_h = np.zeros_like(A)
    A_h[law] = A[law]
    if lag is not None:
        A_h[law, 3] = 0.0  # -a / tau_m: the motors, not the law
    return A - A_h, A_h


def intra_sample_map(params: QuadrotorParameters, tau: float, lag: float | None = None,
                     held_period: float | None = None) -> np.ndarray:
    """``M_tau`` (n, n): the design state at ``t_k + tau`` from the one at ``t_k``, ``v`` held.

    Each axis is ``expm([[A, B], [0, 0]] tau)`` on ``[X; v]`` (the reference does not decay
    inside a sample; the fallback ``v+ = beta v`` acts at the samples). ``lag``: as
    :func:`_axis_generators`. With ``held_period`` the laws are sampled every ``held_period`` s
    from ``t_k`` and held (:func:`held_split`, :func:`refgov.core.sets.held_flow`).
    """
    n = state_size(lag)
    M = np.zeros((n, n))
    for idx, A, B, iv in _axis_generators(params, lag):
        k = len(idx)
        block = np.zeros((k + 1, k + 1))
        block[:k, :k], block[:k, k:] = A, B
        if held_period is None:
            E = expm(block * float(tau))
        else:
            E = held_flow(*held_split(block, lag), float(held_period), float(tau))
        rows = list(idx) + [iv]
        M[np.ix_(rows, rows)] = E
    return M


def sampled_design_system(params: QuadrotorParameters, lag: float | None, held_period: float) -> np.ndarray:
    """The design model over ``Ts`` of a loop sampled every ``held_period`` s (:func:`held_split`):
    :func:`refgov.quadrotor.closed_loop.design_system`'s with the held flow, and its fallback
    ``v+ = beta v``."""
    A = intra_sample_map(params, params.Ts, lag, held_period)
    for _, _, _, iv in _axis_generators(params, lag):
        A[iv, iv] = params.decay_factor
    return A


def _reach(params: QuadrotorParameters, bounds: DisturbanceBounds, tau: float,
           lag: float | None = None) -> Zonotope | None:
    """The disturbance's reach over ``tau`` in design-state coordinates (None if zero).

    ``bounds.lon``, ``bounds.lat`` have one entry per coordinate of the axis (3, or 4 with a
    ``lag``: the lag state's channel last). With ``bounds.lag_sawtooth`` the lag channel's entry
    is a sawtooth bound's height (a sampled loop's error, 0 at its samples). With
    ``bounds.held_period`` the flow is the held one and the rate and lag channels' entries are
    sawtooth heights of that period (:class:`DisturbanceBounds`)."""
    if tau <= 0.0 or not (np.any(bounds.lon > 0.0) or np.any(bounds.lat > 0.0)):
        return None
    n = state_size(lag)
    parts = []
    held = bounds.held_period
    for axis, ((idx, A, _, _), dbar) in enumerate(zip(_axis_generators(params, lag), (bounds.lon, bounds.lat))):
        split = [(dbar, None)]
        const = np.zeros_like(dbar) if bounds.steady is None else np.asarray(bounds.steady[axis], dtype=float)
        if held is not None:
            steady, saw = dbar.copy(), np.zeros_like(dbar)
            steady[2:], saw[2:] = const[2:], np.maximum(dbar[2:] - const[2:], 0.0)
            split = [(steady, None), (saw, held)]
        elif bounds.lag_sawtooth is not None and lag is not None:
            steady, saw = dbar.copy(), np.zeros_like(dbar)
            steady[-1], saw[-1] = const[-1], max(dbar[-1] - const[-1], 0.0)
            split = [(steady, None), (saw, bounds.lag_sawtooth)]
        for part, period in split:
            if not np.any(part > 0.0):
                continue
            if held is None:
                Z = sampled_disturbance(A, np.eye(len(idx)), part, tau, sawtooth=period)
            else:
                Z = held_disturbance(*held_split(A, lag), np.eye(len(idx)), part, held, tau,
                                     sawtooth=period is not None)
            G = np.zeros((n, Z.generators.shape[1]))
            G[list(idx)] = Z.generators
            parts.append(G)
    return Zonotope(np.zeros(n), np.hstack(parts))


def _design_flow(params: QuadrotorParameters, lag: float | None = None) -> np.ndarray:
    """``F`` (n, n): ``z' = F z`` of the design model with ``v`` held (Eqs. 20, 31)."""
    n = state_size(lag)
    F = np.zeros((n, n))
    for idx, A, B, iv in _axis_generators(params, lag):
        rows = list(idx)
        F[np.ix_(rows, rows)] = A
        F[np.ix_(rows, [iv])] = B
    return F


