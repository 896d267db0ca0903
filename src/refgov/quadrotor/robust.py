"""The quadrotor's robust design: sets that keep the envelope under bounded wind and model mismatch.

The nominal sets (:mod:`refgov.quadrotor.design`) are exact for the design model. Real flights
differ from it: a wind pushes the drone, and the rigid body is not the linearised model. This
module describes both as a bounded disturbance of the design model and builds sets that are
robustly invariant under it, with the generic tube of :mod:`refgov.sets.robust_lifted`.

**The disturbance model.** Between samples the design state obeys

    z' = F_z z + d(t),   |d_c(t)| <= dbar_c   for each channel c,

where ``F_z`` is the pre-stabilised loop with ``v`` held (Eqs. 20, 31) and the six channels are
the derivatives of ``[v_x, theta, q]`` and ``[v_y, phi, p]``. Every measurable ``d`` within the
bounds is allowed (so gusts and steps too). A wind ``|w_x| <= wbar_x`` enters the velocity
channels as ``d_x w_x`` (drag on ``v - w``, Eqs. 4-5); the rigid body's difference from the
design model adds its own bounds (:mod:`refgov.quadrotor.mismatch`). The commanded rotor thrusts
may differ from Eq. (34)'s by an output disturbance bounded by ``eta_up`` and ``eta_down``.

**The sets.** Over one sample the disturbance moves the state by a point of the zonotope
``W = {int_0^Ts e^(F (Ts - s)) d(s) ds}`` (outer bound by
:func:`refgov.sets.robust.sampled_disturbance`), so ``z+ = A_z z + w``. Then

1. ``R``: the maximal robust output admissible set of ``z`` under the linear rows (pitch and
   roll, the torques thrusts in the band can give, and the body-rate limit ``|q|, |p| <=
   omega_max``) -- :func:`refgov.sets.robust_maximal_admissible_set`;
2. ``O``: the robust lifted set of :func:`refgov.sets.robust_lifted_admissible_set` in ``R`` under
   the thrust rows (Eq. 34), the angle and rate rows and the box rows of ``R``.

**Between samples.** Each row is imposed at the instants ``tau_j = j h``, ``h = Ts / M``,
``j = 0 .. M-1`` of every sample period (``M = intersample_points``), on the state
``M_tau z + f`` reached from the sample with ``v`` held (``M_tau = e^(F_z tau)``) for every
``f`` of the disturbance's reach over ``tau`` (its zonotope ``F_tau``); the thrust rows, which
depend on the held ``v``, also at the left limit ``tau = Ts`` of the period. Between two of these
instants a constraint value ``g(t)`` is bounded by a two-sided Taylor argument: write
``g = g_s + g_r`` with ``|g_s''| <= kappa`` (the smooth part: angles, rates, their images in the
thrust) and ``|g_r'| <= L_r`` (the rough part: the velocities, whose derivative a wind or a gust
may make jump); then on ``[a, a + h]``

    g(t) <= max(g(a), g(a + h)) + kappa h^2 / 8 + L_r h / 2

(the parabola bound for ``g_s``; for ``g_r``, ``|r(t) - interpolation| <= 2 L h lambda (1 -
lambda) <= L h / 2``). So every row carries the margin ``mu_g = kappa_g h^2/8 + L_r,g h/2``.
The derivative bounds hold while the state is in a region ``Omega'`` slightly larger than the
envelope (every limit loosened by ``delta_g = h sup|g'|``, :func:`derivative_bounds`). The state
cannot leave ``Omega'`` inside a period: at a first exit time ``t*`` after an instant ``a``,
``g(t*) <= g(a) + (t* - a) sup|g'| < delta_g``, a contradiction. So the envelope holds at every
instant, not only at the samples.

**The guarantee.** For a state in ``O`` and any disturbance within the bounds, the state at the
next sample is in ``O`` again (robust invariance, with the governor's fallback ``v+ = beta v``,
so kappa = 0 stays admissible), and the envelope holds at every instant in between.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import scipy.linalg

from refgov.errors import ConfigError
from refgov.lifting import minimal_basis, monomial_basis, monomial_bounds
from refgov.options import Lifting, MismatchModel, choose
from refgov.quadrotor.closed_loop import closed_loop_matrices, design_system
from refgov.quadrotor.model import Z_LAT, Z_LON
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import (
    design_angle_bounds,
    design_thrust_bounds,
    mixing_matrix,
    rotor_thrust_polynomials,
    torque_bounds,
)
from refgov.sets import (
    QuadraticConstraint,
    Zonotope,
    quadratic_constraints,
    region_box_constraints,
    robust_lifted_admissible_set,
    robust_maximal_admissible_set,
    sampled_disturbance,
)

__all__ = [
    "DisturbanceBounds",
    "DisturbanceSpec",
    "RobustInfo",
    "compute_robust_design",
    "derivative_bounds",
    "disturbance_bounds",
    "intra_sample_map",
]

_DEFAULT_RATE_MAX_DEG_S = 220.0
_DEFAULT_INTERSAMPLE_POINTS = 2


def _finite(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ConfigError(f"'disturbance.{name}' must be a number, got {value!r}.")
    out = float(value)
    if not math.isfinite(out):
        raise ConfigError(f"'disturbance.{name}' must be finite, got {value!r}.")
    return out


@dataclasses.dataclass(frozen=True)
class DisturbanceSpec:
    """What a robust design protects against (the ``[disturbance]`` table of a config file).

    Parameters
    ----------
    wind_max : (float, float)
        ``(wbar_x, wbar_y)``, m/s: the design holds for every horizontal wind with
        ``|w_x| <= wbar_x`` and ``|w_y| <= wbar_y`` (any time course: steady, gusts, steps).
    model_mismatch : {"none", "nonlinear"}
        ``"nonlinear"`` also bounds what the design model leaves out of the full rigid body
        (:mod:`refgov.quadrotor.mismatch`), so the envelope holds on the nonlinear plant.
    rate_max_deg_s : float
        Body-rate limit ``|p|, |q| <= rate_max`` the robust sets also keep, deg/s (default 220,
        an autopilot's usual limit). It bounds how fast the angles can move between samples
        and is part of the region where the mismatch bounds hold.
    intersample_points : int
        Instants per sample period at which every constraint is imposed (at least 1: the sample
        itself); the margin between them shrinks like ``1 / intersample_points``.

    Raises
    ------
    ConfigError
        On a negative, non-finite or malformed value (one sentence naming the key).
    """

    wind_max: tuple[float, float] = (0.0, 0.0)
    model_mismatch: str = "none"
    rate_max_deg_s: float = _DEFAULT_RATE_MAX_DEG_S
    intersample_points: int = _DEFAULT_INTERSAMPLE_POINTS

    def __post_init__(self) -> None:
        wind = self.wind_max
        if isinstance(wind, (str, bytes)) or not isinstance(wind, (list, tuple, np.ndarray)) or len(wind) != 2:
            raise ConfigError(f"'disturbance.wind_max' must be two numbers [wx, wy] in m/s, got {wind!r}.")
        pair = tuple(_finite(f"wind_max[{i}]", w) for i, w in enumerate(wind))
        if min(pair) < 0.0:
            raise ConfigError(f"'disturbance.wind_max' must be >= 0, got {list(pair)!r}.")
        object.__setattr__(self, "wind_max", pair)
        object.__setattr__(self, "model_mismatch",
                           choose(MismatchModel, self.model_mismatch, "disturbance.model_mismatch").value)
        rate = _finite("rate_max_deg_s", self.rate_max_deg_s)
        if not rate > 0.0:
            raise ConfigError(f"'disturbance.rate_max_deg_s' must be positive, got {rate!r}.")
        object.__setattr__(self, "rate_max_deg_s", rate)
        points = self.intersample_points
        if isinstance(points, bool) or not isinstance(points, (int, np.integer)) or not 1 <= points <= 64:
            raise ConfigError(f"'disturbance.intersample_points' must be an integer in [1, 64], got {points!r}.")
        object.__setattr__(self, "intersample_points", int(points))

    @property
    def is_none(self) -> bool:
        """Whether nothing is protected against (the nominal design)."""
        return self.wind_max == (0.0, 0.0) and self.model_mismatch == "none"

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> DisturbanceSpec:
        """Validate a ``[disturbance]`` table (unknown keys are errors)."""
        if not isinstance(data, Mapping):
            raise ConfigError("[disturbance] must be a table.")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(str(k) for k in data if k not in known)
        if unknown:
            raise ConfigError(
                f"Unknown [disturbance] key(s): {', '.join(unknown)} (known: {', '.join(sorted(known))})."
            )
        return cls(**dict(data))

    def to_dict(self) -> dict[str, Any]:
        """Plain values (JSON/TOML friendly); ``from_mapping(to_dict())`` is exact."""
        return {"wind_max": list(self.wind_max), "model_mismatch": self.model_mismatch,
                "rate_max_deg_s": self.rate_max_deg_s, "intersample_points": self.intersample_points}

    def fingerprint(self) -> str:
        """sha256 of the canonical table (for cache keys)."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

    @property
    def rate_max(self) -> float:
        """The body-rate limit, rad/s."""
        return math.radians(self.rate_max_deg_s)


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
    """

    lon: np.ndarray
    lat: np.ndarray
    eta_up: float
    eta_down: float
    lon_rate: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    lat_rate: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    sources: dict[str, Any] = dataclasses.field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain values."""
        return {"lon": self.lon.tolist(), "lat": self.lat.tolist(), "eta_up_N": self.eta_up,
                "eta_down_N": self.eta_down, "lon_rate": self.lon_rate.tolist(),
                "lat_rate": self.lat_rate.tolist(), "sources": self.sources}


def _wind_bounds(params: QuadrotorParameters, wind_max: tuple[float, float]) -> DisturbanceBounds:
    """A wind ``|w| <= wbar`` per axis: ``d_x w_x`` on ``v_x'`` and ``d_y w_y`` on ``v_y'`` (drag
    on ``v - w``, Eqs. 4-5); and on the thrust, the altitude-holding term ``m (d_x theta w_x -
    d_y phi w_y)`` of Eq. (10) on the air-relative velocity, at most ``m (d_x theta_max wbar_x +
    d_y phi_max wbar_y)`` in the collective, times ``|M_eff^-1[i, 0]|`` in rotor i."""
    wx, wy = wind_max
    lon = np.array([params.d_x * wx, 0.0, 0.0])
    lat = np.array([params.d_y * wy, 0.0, 0.0])
    collective = params.m * (params.d_x * params.theta_max * wx + params.d_y * params.phi_max * wy)
    share = float(np.max(np.abs(np.linalg.inv(mixing_matrix(params))[:, 0])))
    eta = share * collective
    return DisturbanceBounds(lon, lat, eta, eta, sources={"wind": {"lon": lon.tolist(),
                                                                   "lat": lat.tolist(), "eta_N": eta}})


def disturbance_bounds(params: QuadrotorParameters, spec: DisturbanceSpec) -> DisturbanceBounds:
    """The channel and thrust bounds of ``spec`` (wind, plus the rigid body's mismatch)."""
    bounds = _wind_bounds(params, spec.wind_max)
    if spec.model_mismatch == "none":
        return bounds
    from refgov.quadrotor.mismatch import mismatch_bounds

    extra = mismatch_bounds(params, spec)
    return DisturbanceBounds(
        bounds.lon + extra.lon, bounds.lat + extra.lat, bounds.eta_up + extra.eta_up,
        bounds.eta_down + extra.eta_down, bounds.lon_rate + extra.lon_rate,
        bounds.lat_rate + extra.lat_rate, {**bounds.sources, **extra.sources},
    )


# ---------------------------------------------------------------------------- the design model
def _axis_generators(params: QuadrotorParameters) -> list[tuple[tuple[int, ...], np.ndarray, np.ndarray, int]]:
    """Per axis: design-state indices of ``X``, ``A``, ``B`` (continuous, Eqs. 20, 31), reference index."""
    A_lon, B_lon, A_lat, B_lat = closed_loop_matrices(params)
    return [(Z_LON, A_lon, B_lon, 3), (Z_LAT, A_lat, B_lat, 7)]


def intra_sample_map(params: QuadrotorParameters, tau: float) -> np.ndarray:
    """``M_tau`` (8, 8): the design state at ``t_k + tau`` from the one at ``t_k``, ``v`` held.

    Each axis is ``expm([[A, B], [0, 0]] tau)`` on ``[X; v]`` (the reference does not decay
    inside a sample; the fallback ``v+ = beta v`` acts at the samples).
    """
    M = np.zeros((8, 8))
    for idx, A, B, iv in _axis_generators(params):
        block = np.zeros((4, 4))
        block[:3, :3], block[:3, 3:] = A, B
        E = scipy.linalg.expm(block * float(tau))
        rows = list(idx) + [iv]
        M[np.ix_(rows, rows)] = E
    return M


def _reach(params: QuadrotorParameters, bounds: DisturbanceBounds, tau: float) -> Zonotope | None:
    """The disturbance's reach over ``tau`` in design-state coordinates (None if zero)."""
    if tau <= 0.0 or not (np.any(bounds.lon > 0.0) or np.any(bounds.lat > 0.0)):
        return None
    parts = []
    for (idx, A, _, _), dbar in zip(_axis_generators(params), (bounds.lon, bounds.lat)):
        if np.any(dbar > 0.0):
            Z = sampled_disturbance(A, np.eye(3), dbar, tau)
            G = np.zeros((8, Z.generators.shape[1]))
            G[list(idx)] = Z.generators
            parts.append(G)
    return Zonotope(np.zeros(8), np.hstack(parts))


# ---------------------------------------------------------------------------- derivative bounds
@dataclasses.dataclass(frozen=True)
class DerivativeBounds:
    """Bounds of how fast the constraint functions move between samples (all absolute values).

    Attributes
    ----------
    step : float
        The spacing ``h`` of the instants, s.
    rates : ndarray, shape (8,)
        ``|z_j'|`` on ``Omega'`` (0 for the held references).
    curvature : ndarray, shape (8,)
        ``|z_j''|`` for the smooth coordinates (pitch, roll and the body rates; 0 elsewhere).
    thrust_rate, thrust_rough, thrust_curvature : ndarray, shape (4,)
        Per rotor: ``|T'|``; the rough part's ``|T_r'|``; the smooth part's ``|T_s''|``.
    looseness : dict
        ``delta`` of ``Omega'`` per kind (``angle_rad``, ``rate_rad_s``, ``thrust_N``).
    """

    step: float
    rates: np.ndarray
    curvature: np.ndarray
    thrust_rate: np.ndarray
    thrust_rough: np.ndarray
    thrust_curvature: np.ndarray
    looseness: dict[str, float]

    def margins(self) -> dict[str, Any]:
        """``mu = kappa h^2/8 + L_r h/2`` per constraint kind (module docstring)."""
        h = self.step
        return {
            "angle_rad": float(max(self.curvature[1], self.curvature[5]) * h * h / 8.0),
            "rate_rad_s": float(max(self.curvature[2], self.curvature[6]) * h * h / 8.0),
            "thrust_N": self.thrust_curvature * h * h / 8.0 + self.thrust_rough * h / 2.0,
        }


def _thrust_terms(params: QuadrotorParameters) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. (34)'s rotor thrusts as ``r + c.z + alpha theta v_x + beta phi v_y``: (c, alpha, beta)."""
    coeffs, exps = rotor_thrust_polynomials(params)
    linear = np.zeros((4, 8))
    alpha = np.zeros(4)
    beta = np.zeros(4)
    for k, e in enumerate(exps):
        if e.sum() == 1:
            linear[:, int(np.flatnonzero(e)[0])] += coeffs[:, k]
        elif e[0] == 1 and e[1] == 1:
            alpha += coeffs[:, k]
        elif e[4] == 1 and e[5] == 1:
            beta += coeffs[:, k]
    return linear, alpha, beta


def derivative_bounds(
    params: QuadrotorParameters, spec: DisturbanceSpec, bounds: DisturbanceBounds,
    velocity_box: tuple[float, float], step: float, rounds: int = 6,
) -> DerivativeBounds:
    """Bounds of the constraint functions' derivatives on the loosened envelope ``Omega'``.

    ``Omega'``: pitch and roll within the true limits plus ``delta_angle``, body rates within
    ``omega + delta_rate``, rotor thrusts within the design band widened by ``delta_thrust``
    (so the torques within what such thrusts give, :func:`refgov.quadrotor.thrust.torque_bounds`
    on the wider band), velocities within ``velocity_box`` plus what one period can add. On it,
    for the design model plus the disturbance channels:

    - ``|theta'| <= |q| + dbar_theta``, ``|theta''| <= |q'| + rate bound of the theta channel``
      (Eq. 7); likewise roll (Eq. 6);
    - ``|q'| <= min(torque route, state route) + dbar_q``: ``(tau2 + aerodynamic pitch torque) /
      J_yy`` (Eq. 9), or ``sum_j |F_qj| |z_j|`` with ``F_q`` the closed loop's q row (Eq. 20);
      ``|q''| <= sum_j |F_qj| |z_j'| + rate bound of the q channel`` (the references are held);
    - ``|v_x'| <= g |theta| + d_x |v_x| + dbar_vx`` (Eq. 4 and the channel);
    - a rotor thrust ``T = r + c.z + alpha theta v_x + beta phi v_y`` (Eq. 34, plus the wind's
      altitude-holding term ``s m (d_x theta w_x - d_y phi w_y)`` with ``w`` held, ``s =
      |M^-1[i, 0]|``): the rough part (every term with a velocity) moves at most
      ``|c_vx| |v_x'| + |c_vy| |v_y'| + |alpha| (|theta'| |v_x| + |theta| |v_x'|) + |beta| (...)
      + s m (d_x |theta'| wbar_x + d_y |phi'| wbar_y)``; the smooth part's curvature is at most
      ``sum_(j in theta, q, phi, p) |c_j| |z_j''|``.

    ``delta_g = h sup|g'|`` (the exit argument of the module docstring), and the bounds depend on
    the deltas: both are iterated ``rounds`` times from zero looseness (the map is monotone, so
    the iterates increase to its fixed point; the last round's bounds are used with the last
    deltas, which are at least the fixed point's: checked).
    """
    p = params
    omega = spec.rate_max
    from refgov.quadrotor.closed_loop import plant_closed_loop

    Fs, Gs = plant_closed_loop(p)
    Fq_lon = np.abs(np.concatenate([Fs[4, [2, 3, 4]], Gs[4, :1]]))  # q' over [v_x, theta, q, v_lon]
    Fq_lat = np.abs(np.concatenate([Fs[7, [5, 6, 7]], Gs[7, 1:]]))  # p' over [v_y, phi, p, v_lat]
    linear, alpha, beta = _thrust_terms(p)
    share = np.abs(np.linalg.inv(mixing_matrix(p))[:, 0])
    wx, wy = spec.wind_max
    A, B = np.abs(p.A), np.abs(p.B)
    M_eff = mixing_matrix(p)
    T_lo, T_hi = design_thrust_bounds(p)
    d_angle = d_rate = d_thrust = 0.0
    d_vx = d_vy = 0.0
    for _ in range(rounds):
        th, ph = p.theta_max + d_angle, p.phi_max + d_angle
        w_rate = omega + d_rate
        vx, vy = velocity_box[0] + d_vx, velocity_box[1] + d_vy
        lo, hi = T_lo - d_thrust, T_hi + d_thrust
        tau = [hi * np.clip(M_eff[i], 0.0, None).sum() + lo * np.clip(M_eff[i], None, 0.0).sum()
               for i in (1, 2)]
        cross = th * vx + ph * vy
        aero_roll = A[0, 0] * vx + A[0, 1] * vy + A[0, 2] * cross + (B[0, 0] + B[0, 1]) * w_rate
        aero_pitch = A[1, 0] * vx + A[1, 1] * vy + A[1, 2] * cross + (B[1, 0] + B[1, 1]) * w_rate
        # vref bounds: a held reference is at most what the region allows; use the state route's
        # reference column only through the torque route when it is larger (see below).
        rates = np.zeros(8)
        rates[0] = p.g * th + p.d_x * vx + bounds.lon[0]
        rates[4] = p.g * ph + p.d_y * vy + bounds.lat[0]
        rates[1] = w_rate + bounds.lon[1]
        rates[5] = w_rate + bounds.lat[1]
        rates[2] = (tau[1] + aero_pitch) / p.J_yy + bounds.lon[2]
        rates[6] = (tau[0] + aero_roll) / p.J_xx + bounds.lat[2]
        curv = np.zeros(8)
        curv[1] = rates[2] + bounds.lon_rate[1]
        curv[5] = rates[6] + bounds.lat_rate[1]
        curv[2] = Fq_lon[:3] @ rates[[0, 1, 2]] + bounds.lon_rate[2]
        curv[6] = Fq_lat[:3] @ rates[[4, 5, 6]] + bounds.lat_rate[2]
        rough = (np.abs(linear[:, 0]) * rates[0] + np.abs(linear[:, 4]) * rates[4]
                 + np.abs(alpha) * (rates[1] * vx + th * rates[0])
                 + np.abs(beta) * (rates[5] * vy + ph * rates[4])
                 + share * p.m * (p.d_x * rates[1] * wx + p.d_y * rates[5] * wy))
        smooth_rate = np.abs(linear[:, [1, 2, 5, 6]]) @ rates[[1, 2, 5, 6]]
        thrust_rate = rough + smooth_rate
        smooth_curv = np.abs(linear[:, [1, 2, 5, 6]]) @ curv[[1, 2, 5, 6]]
        new = (step * max(rates[1], rates[5]), step * max(rates[2], rates[6]),
               step * float(np.max(thrust_rate)), params.Ts * rates[0], params.Ts * rates[4])
        d_angle, d_rate, d_thrust, d_vx, d_vy = new
    return DerivativeBounds(
        step=step, rates=rates, curvature=curv, thrust_rate=thrust_rate, thrust_rough=rough,
        thrust_curvature=smooth_curv,
        looseness={"angle_rad": d_angle, "rate_rad_s": d_rate, "thrust_N": d_thrust,
                   "v_x_mps": d_vx, "v_y_mps": d_vy},
    )


# ---------------------------------------------------------------------------- the design
@dataclasses.dataclass(frozen=True)
class RobustInfo:
    """What a robust design was computed for and what it cost.

    Attributes
    ----------
    spec : DisturbanceSpec
    bounds : DisturbanceBounds
    margins : dict
        The inter-sample margins per constraint kind (``thrust_N``, ``angle_rad``, ``rate_rad_s``).
    worst_margin_Z1, worst_margin_Z : float
        The smallest fraction of a row's margin at the origin the disturbance leaves.
    """

    spec: DisturbanceSpec
    bounds: DisturbanceBounds
    margins: dict[str, float]
    worst_margin_Z1: float
    worst_margin_Z: float

    def to_dict(self) -> dict[str, Any]:
        """Plain values (``refgov design --json``'s ``disturbance``)."""
        return _plain({"spec": self.spec.to_dict(), "bounds": self.bounds.to_dict(),
                       "intersample_margins": self.margins, "worst_margin_Z1": self.worst_margin_Z1,
                       "worst_margin_Z": self.worst_margin_Z})

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RobustInfo:
        """Inverse of :meth:`to_dict` (a cached design)."""
        b = data["bounds"]
        bounds = DisturbanceBounds(np.array(b["lon"]), np.array(b["lat"]), float(b["eta_up_N"]),
                                   float(b["eta_down_N"]), np.array(b["lon_rate"]),
                                   np.array(b["lat_rate"]), dict(b["sources"]))
        return cls(DisturbanceSpec.from_mapping(data["spec"]), bounds,
                   dict(data["intersample_margins"]), float(data["worst_margin_Z1"]),
                   float(data["worst_margin_Z"]))


def _plain(value: Any) -> Any:
    """JSON-ready copies of numpy scalars and arrays inside dicts and lists."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def _linear_rows(params: QuadrotorParameters, omega: float) -> tuple[np.ndarray, np.ndarray]:
    """``R``'s rows over ``z``: pitch/roll (design limits), the torque rows, ``|q|, |p| <= omega``."""
    from refgov.quadrotor.design import linear_constraint_rows

    H1, h1 = linear_constraint_rows(params)
    H_rate = np.zeros((4, 8))
    H_rate[0, 2], H_rate[1, 2], H_rate[2, 6], H_rate[3, 6] = 1.0, -1.0, 1.0, -1.0
    return np.vstack([H1, H_rate]), np.concatenate([h1, np.full(4, omega)])


def compute_robust_design(
    params: QuadrotorParameters,
    spec: DisturbanceSpec,
    lifting: str | Lifting = "full",
    progress: Callable[[str], None] | None = None,
) -> tuple[Any, Any, np.ndarray, np.ndarray, RobustInfo]:
    """The robust ``R`` and ``O`` (module docstring), with what they cost.

    Returns
    -------
    set_z1 : RobustMOASResult
    set_z : RobustLiftedResult
    box_lower, box_upper : ndarray
        ``R``'s bounding box over the lifted coordinates (interval products).
    info : RobustInfo

    Raises
    ------
    refgov.errors.DisturbanceTooLargeError
        When no robust set exists for these bounds (its message names the largest scale of
        the disturbance that would fit).
    """
    lifting = choose(Lifting, lifting, "lifting").value
    say = progress or (lambda _msg: None)
    start = time.perf_counter()
    bounds = disturbance_bounds(params, spec)
    Ts, M = params.Ts, spec.intersample_points
    A_z = design_system(params)
    E = np.eye(8)
    W = _reach(params, bounds, Ts)
    if W is None:
        W = Zonotope(np.zeros(8), np.zeros((8, 0)))

    say("robust O_inf,Z1")
    H1, h1 = _linear_rows(params, spec.rate_max)
    set_z1 = robust_maximal_admissible_set(A_z, H1, h1, E, W)
    region = set_z1.polyhedron
    lo, hi = region.coordinate_bounds()

    # Between samples: derivative bounds on the loosened envelope (module docstring).
    h_step = Ts / M
    deriv = derivative_bounds(params, spec, bounds, (max(abs(lo[0]), hi[0]), max(abs(lo[4]), hi[4])),
                              h_step)
    mu = deriv.margins()
    mu_thrust, mu_angle, mu_rate = mu["thrust_N"], mu["angle_rad"], mu["rate_rad_s"]

    coeffs, exps = rotor_thrust_polynomials(params)
    if lifting == "full":
        basis = monomial_basis(8, 2)
    else:
        basis = minimal_basis(A_z, np.vstack([np.eye(8, dtype=int), exps[exps.sum(axis=1) > 0]]))
    T_lo, T_hi = design_thrust_bounds(params)
    theta_lim, phi_lim = design_angle_bounds(params)
    omega = spec.rate_max
    constraints: list[QuadraticConstraint] = []
    instants = [j * h_step for j in range(M)] + [Ts]  # the last: the left limit, thrust only
    for j, tau in enumerate(instants):
        Mt = None if j == 0 else intra_sample_map(params, tau)
        F = _reach(params, bounds, tau)
        label = "Ts-" if j == M else f"{j}/{M}"
        for i in range(4):  # each rotor, upper then lower side (margins differ)
            up = quadratic_constraints(coeffs[i], exps, -np.inf, T_hi, output_map=Mt, extra=F,
                                       margin=bounds.eta_up + mu_thrust[i])
            down = quadratic_constraints(coeffs[i], exps, T_lo, np.inf, output_map=Mt, extra=F,
                                         margin=bounds.eta_down + mu_thrust[i])
            constraints += [dataclasses.replace(c, name=f"T{i + 1} <= max @ {label}") for c in up]
            constraints += [dataclasses.replace(c, name=f"T{i + 1} >= min @ {label}") for c in down]
        if j == M:
            continue  # the state rows' right end is the next sample's row
        for index, limit, margin, name in ((1, theta_lim, mu_angle, "theta"), (5, phi_lim, mu_angle, "phi"),
                                           (2, omega, mu_rate, "q"), (6, omega, mu_rate, "p")):
            for sign in (1.0, -1.0):
                row = np.zeros(8)
                row[index] = sign
                constraints.append(QuadraticConstraint(
                    -limit, row, np.zeros((8, 8)), output_map=Mt, extra=F, margin=margin,
                    name=f"{'+' if sign > 0 else '-'}{name} @ {label}"))
    constraints += region_box_constraints(region, basis)

    say("robust O_inf,Z")
    set_z = robust_lifted_admissible_set(A_z, basis, constraints, E, W, region)
    box_lo, box_hi = monomial_bounds(basis, lo, hi)
    info = RobustInfo(
        spec=spec,
        bounds=bounds,
        margins={"thrust_N": float(np.max(mu_thrust)), "angle_rad": float(mu_angle),
                 "rate_rad_s": float(mu_rate), "looseness": deriv.looseness,
                 "seconds": time.perf_counter() - start},
        worst_margin_Z1=float(set_z1.worst_margin),
        worst_margin_Z=float(set_z.worst_margin),
    )
    return set_z1, set_z, box_lo, box_hi, info
