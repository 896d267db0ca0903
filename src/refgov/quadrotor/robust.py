"""The quadrotor's robust design: sets that keep the envelope under bounded wind and model mismatch.

The nominal sets (:mod:`refgov.quadrotor.design`) are exact for the design model. Real flights
differ from it: a wind pushes the drone, and the rigid body is not the linearised model. This
module describes both as a bounded disturbance of the design model and builds sets that are
robustly invariant under it, with the generic tube of :mod:`refgov.core.sets.robust_lifted`.

**The disturbance model.** Between samples the design state obeys::

    z' = F_z z + d(t),   |d_c(t)| <= dbar_c   for each channel c,

where ``F_z`` is the pre-stabilised loop with ``v`` held (Eqs. 20, 31) and the six channels are
the derivatives of ``[v_x, theta, q]`` and ``[v_y, phi, p]``. Every measurable ``d`` within the
bounds is allowed (so gusts and steps too). A wind ``|w_x| <= wbar_x`` enters the velocity
channels as ``d_x w_x`` (drag on ``v - w``, Eqs. 4-5); the rigid body's difference from the
design model adds its own bounds (:mod:`refgov.quadrotor.mismatch`). The commanded rotor thrusts
may differ from Eq. (34)'s by an output disturbance bounded by ``eta_up`` and ``eta_down``.

**The sets.** Over one sample the disturbance moves the state by a point of the zonotope
``W = {int_0^Ts e^(F (Ts - s)) d(s) ds}`` (outer bound by
:func:`refgov.core.sets.robust.sampled_disturbance`), so ``z+ = A_z z + w``. Then

1. ``R``: the maximal robust output admissible set of ``z`` under the linear rows (pitch and
   roll, the torques thrusts in the band can give, and the body-rate limit ``|q|, |p| <=
   omega_max``) -- :func:`refgov.core.sets.robust_maximal_admissible_set`;
2. ``O``: the robust lifted set of :func:`refgov.core.sets.robust_lifted_admissible_set` in ``R`` under
   the thrust rows (Eq. 34), the angle and rate rows and, with ``coning_max``, the coning rows
   ``|q phi| <= coning_max``; the box rows of ``R`` hold on all of ``R`` and enter untightened.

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

The derivative bounds (:func:`derivative_bounds`) hold for the design model driven by *any*
disturbance within the bounds from a sample state in ``O``: they come from LPs over the flow of
``O``'s superset ``R`` inside a period plus the disturbance's reach, not from an assumption on
where the state is. That matters because the disturbance bounds themselves (the mismatch's)
hold only while the state stays in the region the sets keep (angles, rates, coning, speeds).
The exit argument: let ``t*`` be the first time after a sample ``a`` at which the state leaves
that region (widened by ``REGION_WIDENING``), and suppose ``t* < a + Ts``. On ``[a, t*]`` the
true disturbance is within its bounds; continue it past ``t*`` by any disturbance within them.
The resulting *virtual* trajectory has a bounded disturbance on the whole period, so the rows
at the instants hold for it, its derivatives obey the bounds, and the Taylor argument above
keeps it inside the region at every instant of the period; it equals the true trajectory up to
``t*``, which therefore is still strictly inside at ``t*``: a contradiction. So the envelope
holds at every instant, not only at the samples.

**The guarantee.** For a state in ``O`` and any disturbance within the bounds, the state at the
next sample is in ``O`` again (robust invariance, with the governor's fallback ``v+ = beta v``,
so kappa = 0 stays admissible), and the envelope holds at every instant in between. With
``model_mismatch = "nonlinear"`` this covers the rigid body of
:class:`refgov.flight.plants.nonlinear.NonlinearPlant` with its continuous inner loop (the default),
started at rest with yaw 0 at its altitude reference, with ``A = B = 0`` (the paper's runs); a
sampled inner loop, motor lag or other aerodynamics are outside the bounds.

What is protected against, :class:`~refgov.quadrotor.disturbance.DisturbanceSpec` (a wind as
flown, ``wind = "steps:2"``, or its box ``wind_max``, and the mismatch), is
:mod:`refgov.quadrotor.disturbance`, re-exported here.

This module is long because the robust design is one derivation, from the disturbance bounds
through the design bounds, the tube between samples and its derivative bounds to the sets, each
step's bound used by the next.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import time
from collections.abc import Callable, Iterator, Mapping
from typing import Any

import numpy as np

from refgov.base.errors import ConfigError, DisturbanceTooLargeError
from refgov.core.lifting import minimal_basis
from refgov.core.monomials import monomial_basis, monomial_bounds
from refgov.base.options import Lifting, choose
from refgov.quadrotor.closed_loop import design_system
from refgov.quadrotor.disturbance import DisturbanceSpec
from refgov.quadrotor.robust_model import (
    DisturbanceBounds,
    _axis_generators,
    _design_flow,
    _reach,
    intra_sample_map,
    state_size,
)
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.core.reproducible import bound_up, expm, matmul, solve
from refgov.quadrotor.thrust import (
    design_angle_bounds,
    design_thrust_bounds,
    mixing_matrix,
    rotor_thrust_polynomials,
    tilt_constraint_rows,
)
from refgov.core.sets import (
    QuadraticConstraint,
    Zonotope,
    quadratic_constraints,
    region_box_constraints,
    robust_lifted_admissible_set,
    robust_maximal_admissible_set,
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

#: The monomial ``q phi`` (design-state indices 2 and 5) of the coning row.
_CONING_EXPONENT = np.array([0, 0, 1, 0, 0, 1, 0, 0])


def _collective_share(params: QuadrotorParameters) -> np.ndarray:
    """``M_eff^-1[:, 0]``: each rotor's share of a change of the collective thrust."""
    return solve(mixing_matrix(params), np.array([1.0, 0.0, 0.0, 0.0]))


def _wind_bounds(params: QuadrotorParameters, wind_max: tuple[float, float]) -> DisturbanceBounds:
    """A wind ``|w| <= wbar`` per axis: ``d_x w_x`` on ``v_x'`` and ``d_y w_y`` on ``v_y'`` (drag
    on ``v - w``, Eqs. 4-5); and on the thrust, the altitude-holding term ``m (d_x theta w_x -
    d_y phi w_y)`` of Eq. (10) on the air-relative velocity, at most ``m (d_x theta_max wbar_x +
    d_y phi_max wbar_y)`` in the collective, times ``|M_eff^-1[i, 0]|`` in rotor i."""
    wx, wy = wind_max
    lon = np.array([params.d_x * wx, 0.0, 0.0])
    lat = np.array([params.d_y * wy, 0.0, 0.0])
    collective = params.m * (params.d_x * params.theta_max * wx + params.d_y * params.phi_max * wy)
    share = float(np.max(np.abs(_collective_share(params))))
    eta = share * collective
    return DisturbanceBounds(lon, lat, eta, eta, sources={"wind": {"lon": lon.tolist(),
                                                                   "lat": lat.tolist(), "eta_N": eta}})


def disturbance_bounds(params: QuadrotorParameters, spec: DisturbanceSpec,
                       region: Any = None) -> DisturbanceBounds:
    """The channel and thrust bounds of ``spec``: the wind's, plus the rigid body's mismatch over
    ``region`` (a :class:`refgov.quadrotor.mismatch.MismatchRegion`; required when
    ``spec.model_mismatch`` is ``"nonlinear"``, ignored otherwise)."""
    bounds = _wind_bounds(params, spec.wind_max)
    if spec.model_mismatch == "none":
        return bounds
    if region is None:
        raise ConfigError("the mismatch bounds need the region the robust sets keep (see design_bounds)")
    from refgov.quadrotor.mismatch import mismatch_bounds

    # The mismatch's bounds come from interval arithmetic, LAPACK and libm, whose last bits the
    # machine decides: rounded up onto a coarse grid, they are the same bounds everywhere.
    extra = mismatch_bounds(params, region)
    extra = dataclasses.replace(
        extra, lon=bound_up(extra.lon), lat=bound_up(extra.lat), eta_up=bound_up(extra.eta_up),
        eta_down=bound_up(extra.eta_down), lon_rate=bound_up(extra.lon_rate),
        lat_rate=bound_up(extra.lat_rate))
    return DisturbanceBounds(
        bounds.lon + extra.lon, bounds.lat + extra.lat, bounds.eta_up + extra.eta_up,
        bounds.eta_down + extra.eta_down, bounds.lon_rate + extra.lon_rate,
        bounds.lat_rate + extra.lat_rate, {**bounds.sources, **extra.sources},
    )


@dataclasses.dataclass(frozen=True)
class DesignBounds:
    """The disturbance bounds, the derivative bounds between samples and, with model mismatch,
    the region the mismatch bounds hold in and the coning row's margin (:func:`design_bounds`)."""

    bounds: DisturbanceBounds
    derivatives: Any
    region: Any = None
    coning_margin: float = 0.0


#: The relative widening of the mismatch region beyond the limits the sets keep (the exit
#: argument needs the bounds on a neighbourhood of the kept region).
REGION_WIDENING = 1e-6


def design_bounds(
    params: QuadrotorParameters, spec: DisturbanceSpec, polyhedron: Any, step: float,
    attempts: int = 8,
) -> DesignBounds:
    """The bounds a robust design uses, consistent with the region they hold in.

    ``polyhedron`` must contain the robust set ``O`` at the samples (the nominal ``O_inf,Z1``
    with the rate rows does: the disturbance set holds 0, so the robust set is a subset).
    Without model mismatch these are the wind's bounds and :func:`derivative_bounds`. With it,
    the mismatch bounds hold on the region of pitch and roll within the true limits, body rates
    within ``rate_max``, ``|q sin phi| <= min(coning_max, rate_max sin phi_max)`` (all kept at
    every instant by the rows) and
    speeds within ``V``; but ``V`` (the largest speed between samples) depends on the bounds.
    The function assumes a ``V``, computes the bounds on the region it defines and the largest
    speeds ``V'`` they allow (:func:`derivative_bounds`), and returns once ``V' <= V``, raising
    ``V`` otherwise. The channels' derivative bounds (for the curvature) come from
    :func:`refgov.quadrotor.mismatch.channel_rate_bounds` on the resulting rates.

    Raises
    ------
    ConfigError
        If no consistent ``V`` is found in ``attempts`` rounds.
    """
    from refgov.quadrotor.mismatch import InnerLoopGains, MismatchRegion, channel_rate_bounds

    extremes = tube_extremes(params, polyhedron)
    wind = _wind_bounds(params, spec.wind_max)
    deriv = derivative_bounds(params, spec, wind, extremes, step)
    if spec.model_mismatch == "none":
        return DesignBounds(wind, deriv)
    gains = InnerLoopGains()
    widen = 1.0 + REGION_WIDENING
    speeds = (1.1 * deriv.values[0] + 0.1, 1.1 * deriv.values[4] + 0.1)
    coning = bound_up(spec.rate_max * math.sin(params.phi_max))  # |q sin(phi)| in the box
    if spec.coning_max is not None:
        coning = min(coning, spec.coning_max)
    for _ in range(attempts):
        region = MismatchRegion(
            theta=params.theta_max * widen, phi=params.phi_max * widen, rate=spec.rate_max * widen,
            coning=coning * widen, vx=speeds[0], vy=speeds[1], wind=tuple(spec.wind_max),
        )
        bounds = disturbance_bounds(params, spec, region)
        full = dict(bounds.sources["mismatch"]["region"])
        full_region = MismatchRegion(**{**full, "wind": tuple(full["wind"])})
        deriv = derivative_bounds(params, spec, bounds, extremes, step)
        lon_rate, lat_rate = (bound_up(r) for r in channel_rate_bounds(params, full_region, gains,
                                                                        deriv.rates))
        bounds = dataclasses.replace(bounds, lon_rate=bounds.lon_rate + lon_rate,
                                     lat_rate=bounds.lat_rate + lat_rate)
        deriv = derivative_bounds(params, spec, bounds, extremes, step)
        implied = (float(deriv.values[0]), float(deriv.values[4]))
        if implied[0] <= speeds[0] and implied[1] <= speeds[1]:
            # g = q phi: |g''| <= |q''| |phi| + 2 |q'| |phi'| + |q| |phi''|.
            r, c = deriv.rates, deriv.curvature
            cone_curv = c[2] * region.phi + 2.0 * r[2] * r[5] + region.rate * c[5]
            margin = cone_curv * step * step / 8.0 if spec.coning_max is not None else 0.0
            return DesignBounds(bounds, deriv, full_region, margin)
        speeds = (max(implied[0], 1.2 * speeds[0]), max(implied[1], 1.2 * speeds[1]))
    raise ConfigError(
        "the robust design found no consistent speed bound for the model mismatch "
        f"(still growing after {attempts} rounds: {implied!r} m/s); lower the limits or the wind"
    )


# ---------------------------------------------------------------------------- derivative bounds
#: Points of the time grid over one sample period on which the tube's linear bounds are solved
#: (the spacing enters only the slack between grid points).
TUBE_GRID_POINTS = 11


@dataclasses.dataclass(frozen=True)
class TubeExtremes:
    """The design model's undisturbed flow from a polyhedron, over one sample period.

    ``value[j]``, ``rate[j]``, ``curvature[j]`` bound ``|z_j(tau)|``, ``|(F z(tau))_j|`` and
    ``|(F^2 z(tau))_j|`` for ``z(tau) = e^(F tau) z0``, ``z0`` in the polyhedron, at the grid
    points ``tau`` of ``[0, Ts]`` (one LP per entry, sign and point; the maximum over the grid).
    """

    value: np.ndarray
    rate: np.ndarray
    curvature: np.ndarray
    spacing: float


def tube_extremes(params: QuadrotorParameters, polyhedron: Any, points: int = TUBE_GRID_POINTS,
                  lag: float | None = None, flow: np.ndarray | None = None) -> TubeExtremes:
    """Solve the LPs of :class:`TubeExtremes` on ``points`` instants of ``[0, Ts]``; ``flow``:
    another design model's ``F`` (``z' = F z``, references held; ``M_tau = e^(F tau)``), e.g.
    the 3-D one (:mod:`refgov.quadrotor.robust_3d`), instead of the planar one."""
    from refgov.core.sets.lp import maximise_each

    F = _design_flow(params, lag) if flow is None else np.asarray(flow, dtype=float)
    n = F.shape[0]
    rows = []
    taus = np.linspace(0.0, params.Ts, points)
    for tau in taus:
        Mt = intra_sample_map(params, float(tau), lag) if flow is None else expm(F * float(tau))
        for order in (Mt, matmul(F, Mt), matmul(F, matmul(F, Mt))):
            rows += [order, -order]
    C = np.vstack(rows)
    # Rows come in pairs (c, -c): over a polyhedron symmetric about the origin they have the
    # same maximum, so only the first of each pair is solved.
    symmetric = polyhedron.central_partners() is not None
    solve_rows = np.arange(C.shape[0]).reshape(-1, 2, n)[:, 0].ravel() if symmetric else np.arange(C.shape[0])
    # Objectives scaled by a power of two near their largest entry, rescaled after (exact, the
    # same on every machine): with motor lag, F^2 has entries ~1/tau_m^2, which HiGHS does not
    # always solve as given (it ends "Not Set").
    Cs = C[solve_rows]
    peak = np.max(np.abs(Cs), axis=1)
    scale = np.ldexp(1.0, np.frexp(np.where(peak > 0.0, peak, 1.0))[1])
    solved = np.array([r.value for r in maximise_each(Cs / scale[:, None], polyhedron.H, polyhedron.h)]) * scale
    values = np.empty(C.shape[0])
    values[solve_rows] = solved
    if symmetric:
        pairs = np.arange(C.shape[0]).reshape(-1, 2, n)
        values[pairs[:, 1].ravel()] = values[pairs[:, 0].ravel()]
    per = values.reshape(points, 3, 2, n).max(axis=2).max(axis=0)  # (order, coordinate)
    return TubeExtremes(value=np.maximum(per[0], 0.0), rate=np.maximum(per[1], 0.0),
                        curvature=np.maximum(per[2], 0.0), spacing=float(taus[1] - taus[0]))


@dataclasses.dataclass(frozen=True)
class DerivativeBounds:
    """How large the state and the constraint functions get, and how fast they move, between
    samples (all absolute values; :func:`derivative_bounds`).

    Attributes
    ----------
    step : float
        The spacing ``h`` of the constraint instants, s.
    values, rates, curvature : ndarray, shape (8,)
        ``|z_j|``, ``|z_j'|`` and ``|z_j''|`` at every instant of a period (``curvature`` only
        for the smooth coordinates: pitch, roll, the body rates; 0 elsewhere).
    thrust_rate, thrust_rough, thrust_curvature : ndarray, shape (4,)
        Per rotor: ``|T'|``; the rough part's ``|T_r'|``; the smooth part's ``|T_s''|``.
    """

    step: float
    values: np.ndarray
    rates: np.ndarray
    curvature: np.ndarray
    thrust_rate: np.ndarray
    thrust_rough: np.ndarray
    thrust_curvature: np.ndarray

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


def state_tube_bounds(F: np.ndarray, W: Zonotope | None, dbar: np.ndarray, drate: np.ndarray,
                      extremes: TubeExtremes, smooth: list[int],
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``|z|``, ``|z'|`` and (for the ``smooth`` coordinates; 0 elsewhere) ``|z''|`` inside a
    period for ``z' = F z + d``, ``|d| <= dbar``, ``|d'| <= drate`` on the smooth channels, from
    a sample state in ``extremes``' polyhedron; ``W`` the disturbance's reach over ``Ts``
    (None: none). The first three bullets of :func:`derivative_bounds`' argument."""
    n = F.shape[0]
    absF = np.abs(F)
    G = W.generators if W is not None else np.zeros((n, 0))
    FG = matmul(F, G)
    supp = [np.abs(G).sum(axis=1), np.abs(FG).sum(axis=1), np.abs(matmul(F, FG)).sum(axis=1)]
    half = 0.5 * extremes.spacing
    if float(np.max(np.abs(np.linalg.eigvals(half * absF)))) >= 1.0:
        raise ConfigError("the tube's time grid is too coarse for the design model's speed")
    rates = solve(np.eye(n) - half * absF, extremes.rate + supp[1] + dbar)  # >= 0: Neumann
    values = extremes.value + supp[0] + half * rates
    curv = (extremes.curvature + supp[2] + matmul(absF, dbar) + drate
            + half * matmul(np.abs(matmul(F, F)), rates))
    curv = np.where(np.isin(np.arange(n), smooth), curv, 0.0)
    return values, rates, curv


def derivative_bounds(
    params: QuadrotorParameters, spec: DisturbanceSpec, bounds: DisturbanceBounds,
    extremes: TubeExtremes, step: float, lag: float | None = None,
) -> DerivativeBounds:
    """Bounds of the state, its derivatives and the thrusts' derivatives inside a period.

    **What they bound.** Take a sample state ``z0`` in ``O`` (so in the polyhedron of
    ``extremes``) and any disturbance ``d`` within ``bounds`` on the period. The state is
    ``z(tau) = e^(F tau) z0 + f(tau)`` with ``f(tau)`` in the reach ``F_tau``, which lies in
    ``F_Ts`` (the reach sets grow with ``tau``: a disturbance that is 0 first reaches every point
    of a shorter reach), and ``z' = F z + d``, ``z'' = F z' + d'``. So with ``G_k`` the grid
    maxima of ``extremes`` and ``s_k`` the support of ``F^k F_Ts`` per coordinate:

    - ``|z'| <= G_1 + s_1 + dbar + (Delta/2) |F| |z'|`` (the slack between grid points ``Delta``
      apart), solved as ``(I - (Delta/2)|F|)^-1 (G_1 + s_1 + dbar)``;
    - ``|z| <= G_0 + s_0 + (Delta/2) |z'|``;
    - ``|z''| <= G_2 + s_2 + |F| dbar + d' + (Delta/2) |F^2| |z'|`` for the smooth coordinates
      (``d'`` the channels' derivative bounds; the velocity channels may jump, so the velocities
      get no curvature);
    - a rotor thrust ``T = r + c.z + alpha theta v_x + beta phi v_y`` (Eq. 34, plus the wind's
      altitude-holding term ``s m (d_x theta w_x - d_y phi w_y)``, ``s = |M^-1[i, 0]|``): the
      rough part (every term with a velocity) moves at most ``|c_vx| |v_x'| + |c_vy| |v_y'| +
      |alpha| (|theta'| |v_x| + |theta| |v_x'|) + |beta| (...) + s m (d_x |theta'| wbar_x + d_y
      |phi'| wbar_y)``; the smooth part's curvature is at most ``sum_(j in theta, q, phi, p)
      |c_j| |z_j''|``.

    These hold for every disturbance within the bounds, whatever the state does: they need no
    assumption about where the state is between samples (the robust design's exit argument,
    module docstring, rests on that).

    With a motor ``lag`` the lag states (:data:`refgov.quadrotor.closed_loop.LAG_INDEX`) get
    values and rates but no curvature (their channel's derivative is not bounded; no row is
    written in them), and the thrust polynomials do not involve them. The rate coordinates'
    curvature then holds the lag channel's disturbance through ``|F| dbar`` (``q'' = a'``).
    """
    p = params
    n = state_size(lag)
    F = _design_flow(p, lag)
    (lon_idx, *_), (lat_idx, *_) = _axis_generators(p, lag)
    dbar = np.zeros(n)
    dbar[list(lon_idx)], dbar[list(lat_idx)] = bounds.lon, bounds.lat
    drate = np.zeros(n)
    drate[list(lon_idx)[:bounds.lon_rate.size]] = bounds.lon_rate  # the lag channel: none
    drate[list(lat_idx)[:bounds.lat_rate.size]] = bounds.lat_rate
    W = _reach(p, bounds, p.Ts, lag)
    smooth = [1, 2, 5, 6]
    values, rates, curv = state_tube_bounds(F, W, dbar, drate, extremes, smooth)
    linear, alpha, beta = _thrust_terms(p)
    linear = np.hstack([linear, np.zeros((4, n - 8))])
    share = np.abs(_collective_share(p))
    wx, wy = spec.wind_max
    rough = (np.abs(linear[:, 0]) * rates[0] + np.abs(linear[:, 4]) * rates[4]
             + np.abs(alpha) * (rates[1] * values[0] + values[1] * rates[0])
             + np.abs(beta) * (rates[5] * values[4] + values[5] * rates[4])
             + share * p.m * (p.d_x * rates[1] * wx + p.d_y * rates[5] * wy))
    smooth_rate = matmul(np.abs(linear[:, smooth]), rates[smooth])
    smooth_curv = matmul(np.abs(linear[:, smooth]), curv[smooth])
    return DerivativeBounds(step=step, values=values, rates=rates, curvature=curv,
                            thrust_rate=rough + smooth_rate, thrust_rough=rough,
                            thrust_curvature=smooth_curv)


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


@contextlib.contextmanager
def _in_terms_of(spec: DisturbanceSpec, lag: float | None = None) -> Iterator[None]:
    """Re-raise a :class:`DisturbanceTooLargeError` with what the user can change (``lag``:
    the motor time constant a tilt design carries)."""
    try:
        yield
    except DisturbanceTooLargeError as exc:
        scale = exc.largest_scale
        if spec.model_mismatch == "none":
            hint = ("a wind bound of about [" + ", ".join(f"{scale * w:.2g}" for w in spec.wind_max)
                    + "] m/s or less would pass this test")
        elif spec.inner_loop == "paper":
            hint = ("the mismatch bounds grow with the envelope: lower theta_max/phi_max, "
                    "rate_max_deg_s or the wind, or design for the tilt inner loop "
                    "(inner_loop = \"tilt\", e.g. with rate_max_deg_s = 75 and speed_max_mps = 3)")
        elif lag is not None:
            hint = (f"with motor lag (tau_m = {lag:g} s) the lag's compensation, the yaw lead and the "
                    "collective's lag error take thrust and grow with the rates (the design's progress "
                    "line gives them): lower the wind, rate_max_deg_s or speed_max_mps")
        elif spec.inner_rate_hz is None:
            hint = ("the tilt loop's bounds grow with the rates and speeds: lower rate_max_deg_s "
                    "or speed_max_mps, or the wind")
        else:  # the sampling's rate-channel term shrinks like 1 / inner_rate_hz
            hint = ("a sampled tilt loop adds a rate-channel term proportional to 1 / inner_rate_hz "
                    "(the design's progress line gives it): raise inner_rate_hz, or lower the wind, "
                    "rate_max_deg_s or speed_max_mps")
        raise DisturbanceTooLargeError(
            f"no robust design exists for {spec.describe()}: {exc}; {hint}", scale) from None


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
    refgov.base.errors.DisturbanceTooLargeError
        When no robust set exists for these bounds (its message names the largest scale of
        the disturbance that would fit).
    """
    if spec.inner_loop == "tilt":  # the heading-independent loop has its own rows and bounds
        from refgov.quadrotor.robust_tilt import compute_tilt_design

        return compute_tilt_design(params, spec, lifting, progress)
    lifting = choose(Lifting, lifting, "lifting").value
    say = progress or (lambda _msg: None)
    start = time.perf_counter()
    Ts, M = params.Ts, spec.intersample_points
    h_step = Ts / M
    A_z = design_system(params)
    E = np.eye(8)
    H1, h1 = _linear_rows(params, spec.rate_max)
    if spec.model_mismatch == "none":
        bounds = _wind_bounds(params, spec.wind_max)
        chosen = None
    else:
        # The mismatch bounds need the speeds first; the nominal R holds the robust one.
        say("nominal O_inf,Z1 (the region of the mismatch bounds)")
        nominal = robust_maximal_admissible_set(A_z, H1, h1, E, Zonotope(np.zeros(8), np.zeros((8, 0))))
        say("mismatch bounds")
        chosen = design_bounds(params, spec, nominal.polyhedron, h_step)
        bounds = chosen.bounds
    W = _reach(params, bounds, Ts)
    if W is None:
        W = Zonotope(np.zeros(8), np.zeros((8, 0)))

    say("robust O_inf,Z1")
    with _in_terms_of(spec):
        set_z1 = robust_maximal_admissible_set(A_z, H1, h1, E, W)
    region = set_z1.polyhedron
    lo, hi = region.coordinate_bounds()

    # Between samples: the tube's derivative bounds (module docstring).
    deriv = (design_bounds(params, spec, region, h_step) if chosen is None else chosen).derivatives
    mu = deriv.margins()
    mu_thrust, mu_angle, mu_rate = mu["thrust_N"], mu["angle_rad"], mu["rate_rad_s"]

    coeffs, exps = rotor_thrust_polynomials(params)
    if lifting == "full":
        basis = monomial_basis(8, 2)
    else:
        seeds = [np.eye(8, dtype=int), exps[exps.sum(axis=1) > 0]]
        if chosen is not None and spec.coning_max is not None:
            seeds.append(_CONING_EXPONENT[None, :])
        basis = minimal_basis(A_z, np.vstack(seeds))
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
        # The tilt polygon (thrust.tilt_constraint_rows): a row n . (theta, phi) has
        # |(n . (theta, phi))''| <= (|n_1| + |n_2|) max(|theta''|, |phi''|), so its margin is
        # (|n_1| + |n_2|) mu_angle.
        H_tilt, h_tilt = tilt_constraint_rows(params)
        for k, (row, limit) in enumerate(zip(H_tilt, h_tilt)):
            constraints.append(QuadraticConstraint(
                -limit, row.copy(), np.zeros((8, 8)), output_map=Mt, extra=F,
                margin=float(np.abs(row).sum()) * mu_angle, name=f"tilt side {k} @ {label}"))
        if chosen is not None and spec.coning_max is not None:  # the mismatch bounds rely on it
            for sign in (1.0, -1.0):
                Q = np.zeros((8, 8))
                Q[2, 5] = Q[5, 2] = 0.5 * sign
                constraints.append(QuadraticConstraint(
                    -spec.coning_max, np.zeros(8), Q, output_map=Mt, extra=F,
                    margin=chosen.coning_margin, name=f"{'+' if sign > 0 else '-'}q*phi @ {label}"))

    say("robust O_inf,Z")
    with _in_terms_of(spec):
        set_z = robust_lifted_admissible_set(A_z, basis, constraints, E, W, region,
                                             region_rows=region_box_constraints(region, basis))
    box_lo, box_hi = monomial_bounds(basis, lo, hi)
    info = RobustInfo(
        spec=spec,
        bounds=bounds,
        margins={"thrust_N": float(np.max(mu_thrust)), "angle_rad": float(mu_angle),
                 "rate_rad_s": float(mu_rate),
                 "coning_rad2_s": float(chosen.coning_margin) if chosen is not None else 0.0,
                 "speeds_mps": [float(deriv.values[0]), float(deriv.values[4])],
                 "seconds": time.perf_counter() - start},
        worst_margin_Z1=float(set_z1.worst_margin),
        worst_margin_Z=float(set_z.worst_margin),
    )
    return set_z1, set_z, box_lo, box_hi, info
