"""The 3-D design's robust sets: horizontal wind on the virtual-acceleration model.

The nominal 3-D sets (:mod:`refgov.quadrotor.design_3d_sets`) are exact for the 3-D design model
in still air, at the samples. This module builds sets that hold for every horizontal wind within
a box ``|w_x| <= wbar_x``, ``|w_y| <= wbar_y`` (any time course) at every instant, with the
planar robust design's machinery (:mod:`refgov.quadrotor.robust`: the sampled disturbance, the
tube's derivative bounds; :mod:`refgov.core.sets`: the robust MOAS and the robust lifted tube).

**The disturbance.** The 3-D model's translation is ``v' = mu - g e3 - D (v - w)`` with the
paper's drag ``D = diag(d_x, d_y, 0)`` on the air-relative velocity (Eqs. 4-5), so between
samples the design state ``z`` (12, :data:`refgov.quadrotor.design_3d.STATE_NAMES_3D`) obeys::

    z' = F z + d(t),   d = (d_x w_x) e_(v_x) + (d_y w_y) e_(v_y),

with ``F`` the loop with ``v`` held (Eqs. 20, 31 and the vertical loop). The horizontal blocks of
``F`` are the planar design's, so the disturbance's reach over ``tau`` is the planar one
(:func:`refgov.quadrotor.robust._reach`, a rigorous outer zonotope of
:func:`refgov.core.sets.sampled_disturbance`) with zeros on the vertical channel. Nothing else
moves: the controller does not see the wind (the torques are the paper's, over ``z``), the
collective is ``m |mu|`` with ``mu`` from the state (the vertical loop), and without vertical drag
in the model a vertical wind does not enter at all. So unlike the planar design (whose Eq. 10
holds altitude with the drag on the air-relative velocity) the thrusts carry no output
disturbance: ``eta = 0``.

**The sets.** With ``W`` the reach over ``Ts``, ``z+ = A_z z + w``:

1. ``R``: the robust MOAS (:func:`refgov.core.sets.robust_maximal_admissible_set`) of the 3-D
   linear rows (:func:`refgov.quadrotor.design_3d.linear_constraint_rows_3d`: the pitch, roll and
   tilt cones, the linear thrust rows) and ``|q|, |p| <= rate_max`` on the chain rates;
2. ``O``: the robust lifted tube (:func:`refgov.core.sets.robust_lifted_admissible_set`) inside
   ``R`` of those rows and the quadratic thrust rows
   (:func:`refgov.quadrotor.design_3d.thrust_band_polynomials`) at the instants ``tau_j = j h``,
   ``h = Ts / M``, on the state ``M_tau z + f`` (``M_tau = e^(F tau)``, ``f`` in the reach over
   ``tau``); the thrust rows, which depend on the held ``v``, also at the left limit ``Ts``.

**Between the instants** (``M = intersample_points``). As in :mod:`refgov.quadrotor.robust`, a
function ``g = g_s + g_r`` with ``|g_s''| <= kappa`` and ``|g_r'| <= L`` on ``[a, a + h]`` obeys
``g(t) <= max(g(a), g(a + h)) + kappa h^2 / 8 + L h / 2``. Here the rough coordinates are
``v_x, v_y`` (a gust makes their derivative jump); ``theta, q, phi, p, v_z, w, w'`` are smooth
(their second derivatives are bounded: the wind enters them only through ``|F| dbar``); the
references are held. The bounds of ``|z|``, ``|z'|``, ``|z''|`` inside a period come from LPs over
the flow of ``R`` plus the reach (:func:`refgov.quadrotor.robust.state_tube_bounds`), for any wind
within the bound. Then:

- a **linear row** ``c . z <= b`` (the cones, the rates, the linear thrust rows) takes the margin
  ``mu_c = (|c_s| . |z_s''|) h^2 / 8 + (|c_r| . |z_r'|) h / 2`` (``s``: smooth, ``r``: rough);
- a **rotor thrust** ``T_i = w_i m |mu| + s_i . z``, ``mu = g [theta, -phi, 1 + w]`` smooth. With
  ``N = |mu|``, ``N'' = (|mu'|^2 + mu . mu'') / N - (mu . mu')^2 / N^3``, so ``|N''| <= |mu''| +
  |mu'|^2 / N``, and ``N >= mu_z = g (1 + w) >= g (1 - max |w|)``: if that is positive, ``N``
  joins the smooth part with ``kappa_N = |mu''| + |mu'|^2 / N_min``; in any case it may join the
  rough part with ``L_N = |mu'|`` (``|N'| <= |mu'|``), and the smaller of the two margins
  ``mu_N`` is taken (the sets allow ``w`` down to -1, free fall, where ``N`` has no curvature
  bound). Third, ``N = mu_z + e`` with ``mu_z`` linear in ``w`` (joining ``s_i``'s linear row)
  and ``e = N - mu_z``, ``e' = mu_h . mu_h' / N - mu_z' (1 - mu_z / N)``: the cone rows hold at
  every instant (their own margins), so ``|mu_h| / N <= sin(tilt)`` and ``1 - mu_z / N <= 1 -
  cos(tilt)`` with ``tan(tilt)`` the cones' largest (:func:`tilt_tangent_3d`), and ``|e'| <=
  sin(tilt) |mu_h'| + (1 - cos(tilt)) |mu_z'|``, a rough part. The smallest of the three
  margins is ``mu_T,i``. The ceiling's quadratic row and its linear part are written on the
  ceiling tightened by it, ``T_hi - mu_T,i``: at each instant they give ``T_i <= T_hi - mu_T,i``
  exactly (the proof of :mod:`refgov.quadrotor.design_3d`, row 5, for every point of the reach),
  and between the instants the Taylor bound keeps ``T_i <= T_hi``. The floor is the linear row
  (``floor = "linear"``), a linear row like the others: ``T_i >= w_i m mu_z + s_i >= T_lo``.

No region assumption is needed (the wind's bound holds whatever the state does), so the
guarantee is: from a state in ``O``, for every horizontal wind within the box, the state at the
next sample is in ``O`` (with the governor's fallback ``v+ = beta v``), and the 3-D model's
envelope (rotor band, pitch, roll, tilt, chain rates) holds at every instant in between.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from refgov.base.errors import ConfigError, DisturbanceTooLargeError
from refgov.base.options import Lifting, choose
from refgov.core.lifting import minimal_basis
from refgov.core.monomials import monomial_basis, monomial_bounds
from refgov.core.reproducible import expm
from refgov.core.sets import (
    QuadraticConstraint,
    Zonotope,
    quadratic_constraints,
    region_box_constraints,
    robust_lifted_admissible_set,
    robust_maximal_admissible_set,
    sampled_disturbance,
)
from refgov.quadrotor import robust
from refgov.quadrotor.design_3d import (
    N3,
    S_VERT,
    Z_VERT,
    design_system_3d,
    linear_constraint_rows_3d,
    plant_closed_loop_3d,
    thrust_band_polynomials,
    thrust_split,
)
from refgov.quadrotor.disturbance import DisturbanceSpec
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import design_angle_bounds, design_thrust_bounds, design_tilt_bound

__all__ = [
    "ROUGH_3D",
    "SMOOTH_3D",
    "Intersample3D",
    "check_spec_3d",
    "compute_robust_design_3d",
    "derivative_bounds_3d",
    "design_flow_3d",
    "intra_sample_map_3d",
    "linear_rows_3d",
    "reach_3d",
    "tilt_tangent_3d",
    "wind_bounds_3d",
]

#: Design-state positions whose second derivative is bounded (the Taylor parabola's part).
SMOOTH_3D: tuple[int, ...] = (1, 2, 5, 6, 8, 9, 10)
#: ... and those a gust may make jump in slope: ``v_x``, ``v_y``.
ROUGH_3D: tuple[int, ...] = (0, 4)
_W = 9


def check_spec_3d(spec: DisturbanceSpec, params: QuadrotorParameters | None = None) -> None:
    """What the robust 3-D designs cover: horizontal wind on the 3-D design model, or with
    ``model_mismatch = "nonlinear"`` on the rigid body under the 3-D inner loop
    (:func:`refgov.quadrotor.robust_rigid_3d.check_rigid_spec_3d`, for ``params`` when given).

    Raises
    ------
    ConfigError
        RotorPy's mismatch, a sampled inner loop, or what the rigid-body design refuses.
    """
    if spec.model_mismatch == "nonlinear":
        from refgov.quadrotor.robust_rigid_3d import check_rigid_spec_3d

        check_rigid_spec_3d(params if params is not None else QuadrotorParameters(), spec)
        return
    if spec.model_mismatch != "none" or spec.inner_loop != "paper" or spec.inner_rate_hz is not None:
        raise ConfigError("The robust 3-D design covers horizontal wind on the 3-D design model "
                          "(model_mismatch = \"none\") and the rigid body under the 3-D inner loop "
                          f"(model_mismatch = \"nonlinear\"), not {spec.describe()}.")


def wind_bounds_3d(params: QuadrotorParameters, wind_max: tuple[float, float]) -> robust.DisturbanceBounds:
    """``d_x wbar_x`` on ``v_x'``, ``d_y wbar_y`` on ``v_y'`` (drag on ``v - w``, Eqs. 4-5); no
    thrust disturbance (module docstring)."""
    wx, wy = wind_max
    lon = np.array([params.d_x * wx, 0.0, 0.0])
    lat = np.array([params.d_y * wy, 0.0, 0.0])
    return robust.DisturbanceBounds(lon, lat, 0.0, 0.0, sources={"wind": {
        "lon": lon.tolist(), "lat": lat.tolist(), "eta_N": 0.0}})


def design_flow_3d(params: QuadrotorParameters) -> np.ndarray:
    """``F`` (12, 12): ``z' = F z`` of the 3-D design model with ``v`` held (the planar block is
    :func:`refgov.quadrotor.robust._design_flow`, then the vertical loop)."""
    F = np.zeros((N3, N3))
    F[:8, :8] = robust._design_flow(params)
    Fs, Gs = plant_closed_loop_3d(params)
    F[np.ix_(Z_VERT, Z_VERT)] = Fs[np.ix_(S_VERT, S_VERT)]
    F[list(Z_VERT), 11] = Gs[list(S_VERT), 2]
    return F


def intra_sample_map_3d(params: QuadrotorParameters, tau: float) -> np.ndarray:
    """``M_tau = e^(F tau)`` (12, 12): the design state at ``t_k + tau`` from the one at ``t_k``,
    ``v`` held."""
    return expm(design_flow_3d(params) * float(tau))


def reach_3d(params: QuadrotorParameters, bounds: robust.DisturbanceBounds, tau: float,
             vertical: float = 0.0) -> Zonotope:
    """The wind's reach over ``tau`` in 3-D design coordinates: the planar reach, and on the
    vertical channel the reach of ``|d_z| <= vertical`` on ``v_z'`` through the vertical loop
    (0 by default: the design model has no vertical disturbance; the rigid body's,
    :mod:`refgov.quadrotor.mismatch_3d`, does). ``{0}`` for ``tau = 0`` or none."""
    planar = robust._reach(params, bounds, tau)
    blocks = [] if planar is None else [np.vstack([planar.generators,
                                                   np.zeros((N3 - 8, planar.generators.shape[1]))])]
    if vertical > 0.0 and tau > 0.0:
        idx = list(Z_VERT)
        A_v = design_flow_3d(params)[np.ix_(idx, idx)]
        Zv = sampled_disturbance(A_v, np.eye(3), np.array([float(vertical), 0.0, 0.0]), float(tau))
        G = np.zeros((N3, Zv.generators.shape[1]))
        G[idx] = Zv.generators
        blocks.append(G)
    if not blocks:
        return Zonotope(np.zeros(N3), np.zeros((N3, 0)))
    return Zonotope(np.zeros(N3), np.hstack(blocks))


def linear_rows_3d(params: QuadrotorParameters, rate_max: float, floor: str = "linear",
                   ) -> tuple[np.ndarray, np.ndarray]:
    """``R``'s rows: :func:`refgov.quadrotor.design_3d.linear_constraint_rows_3d`, then
    ``|q|, |p| <= rate_max`` (rad/s)."""
    H, h = linear_constraint_rows_3d(params, floor)
    H_rate = np.zeros((4, N3))
    H_rate[0, 2], H_rate[1, 2], H_rate[2, 6], H_rate[3, 6] = 1.0, -1.0, 1.0, -1.0
    return np.vstack([H, H_rate]), np.concatenate([h, np.full(4, float(rate_max))])


class Intersample3D:
    """The tube's bounds inside a period and the margins they give (module docstring).

    Attributes
    ----------
    values, rates, curvature : ndarray, shape (12,)
        ``|z|``, ``|z'|``, ``|z''|`` (the last for :data:`SMOOTH_3D` only) at every instant of a
        period, for every wind within the bound.
    step : float
        The spacing ``h`` of the constraint instants, s.
    thrust : ndarray, shape (4,)
        ``mu_T,i``: each rotor thrust's margin, N.
    """

    def __init__(self, params: QuadrotorParameters, values: np.ndarray, rates: np.ndarray,
                 curvature: np.ndarray, step: float) -> None:
        self.values, self.rates, self.curvature, self.step = values, rates, curvature, float(step)
        self._params = params
        self.thrust = self.thrust_margins(thrust_split(params)[1])

    def thrust_margins(self, S: np.ndarray) -> np.ndarray:
        """``mu_T,i`` of the thrusts ``T_i = w_i m |mu| + S_i . z`` (4,), N: the design's
        :func:`~refgov.quadrotor.design_3d.thrust_split`, or another torque share ``S`` (4, 12)."""
        params, values, rates, curvature = self._params, self.values, self.rates, self.curvature
        g, h = params.g, self.step
        ang = [1, 5, _W]
        mu_rate = g * math.sqrt(float(np.sum(rates[ang] ** 2)))  # |mu'|
        mu_curv = g * math.sqrt(float(np.sum(curvature[ang] ** 2)))  # |mu''|
        mu_h_rate = g * math.sqrt(float(rates[1] ** 2 + rates[5] ** 2))  # |mu_h'|
        tilt = math.atan(tilt_tangent_3d(params))
        w = thrust_split(params)[0]
        thrust = []
        for i in range(4):
            vertical = S[i].copy()
            vertical[_W] += w[i] * params.m * g  # w_i m mu_z + s_i: linear in z
            collective = w[i] * params.m
            options = [  # |mu| split three ways (module docstring); each is sound
                self.row_margin(vertical) + collective * h / 2.0 * (
                    math.sin(tilt) * mu_h_rate + (1.0 - math.cos(tilt)) * g * rates[_W]),
                self.row_margin(S[i]) + collective * mu_rate * h / 2.0,
            ]
            floor = 1.0 - float(values[_W])  # |mu| >= mu_z >= g (1 - max |w|)
            if floor > 0.0:
                options.append(self.row_margin(S[i]) + collective * (
                    mu_curv + mu_rate ** 2 / (g * floor)) * h * h / 8.0)
            thrust.append(min(options))
        return np.array(thrust)

    def _smooth(self, c: np.ndarray) -> float:
        s = list(SMOOTH_3D)
        return float(np.abs(c[s]) @ self.curvature[s])

    def _rough(self, c: np.ndarray) -> float:
        r = list(ROUGH_3D)
        return float(np.abs(c[r]) @ self.rates[r])

    def row_margin(self, c: np.ndarray) -> float:
        """``mu_c`` of a linear row ``c . z <= b`` (module docstring)."""
        h = self.step
        return self._smooth(c) * h * h / 8.0 + self._rough(c) * h / 2.0


def tilt_tangent_3d(params: QuadrotorParameters) -> float:
    """The largest ``tan(tilt) = |mu_h| / mu_z`` the cone rows allow: ``sqrt(tan^2(theta_max) +
    tan^2(phi_max))`` (the corners of the pitch and roll cones), or ``tan(tilt_max)`` (the
    polygon lies in that disc) if smaller; the design limits."""
    theta_lim, phi_lim = design_angle_bounds(params)
    k = math.hypot(math.tan(theta_lim), math.tan(phi_lim))
    tilt = design_tilt_bound(params)
    return k if tilt is None else min(k, math.tan(tilt))


def derivative_bounds_3d(params: QuadrotorParameters, bounds: robust.DisturbanceBounds,
                         region: Any, step: float, vertical: float = 0.0,
                         extremes: Any = None) -> Intersample3D:
    """:class:`Intersample3D` from the flow of ``region`` (a polyhedron holding ``O`` at the
    samples, e.g. ``R``) over one period plus the reach over ``Ts``; ``vertical``: a bound on
    ``v_z'``'s disturbance (:func:`reach_3d`), which may jump, so ``v_z`` then gets no curvature
    (no row has a ``v_z`` term); ``extremes``: the flow's LPs if already solved."""
    F = design_flow_3d(params)
    if extremes is None:
        extremes = robust.tube_extremes(params, region, flow=F)
    dbar = np.zeros(N3)
    dbar[[0, 1, 2]], dbar[[4, 5, 6]] = bounds.lon, bounds.lat
    dbar[Z_VERT[0]] = float(vertical)
    smooth = [j for j in SMOOTH_3D if not (vertical > 0.0 and j == Z_VERT[0])]
    values, rates, curv = robust.state_tube_bounds(F, reach_3d(params, bounds, params.Ts, vertical), dbar,
                                                   np.zeros(N3), extremes, smooth)
    return Intersample3D(params, values, rates, curv, step)


def compute_robust_design_3d(
    params: QuadrotorParameters,
    spec: DisturbanceSpec,
    lifting: str | Lifting = "minimal",
    progress: Callable[[str], None] | None = None,
    floor: str = "linear",
) -> Any:
    """The robust 3-D sets ``R`` (``O_inf,Z1``) and ``O`` (``O_inf,Z``) for ``spec``'s wind box.

    Returns
    -------
    refgov.quadrotor.design_3d_sets.Design3D
        With ``robust`` (:class:`refgov.quadrotor.robust.RobustInfo`): the spec, the bounds, the
        margins between the instants and the worst margin left.

    Raises
    ------
    ConfigError
        A spec other than wind (:func:`check_spec_3d`), a bad lifting, a floor other than
        ``"linear"`` (the exact floor's rows are not tightened here).
    refgov.base.errors.DisturbanceTooLargeError
        No robust set for this wind (the message names the largest wind that would pass).
    """
    if spec.model_mismatch == "nonlinear":
        from refgov.quadrotor.robust_rigid_3d import compute_rigid_design_3d

        return compute_rigid_design_3d(params, spec, lifting, progress, floor)
    check_spec_3d(spec)
    if floor != "linear":
        raise ConfigError(f"the robust 3-D design takes the linear thrust floor, got floor = {floor!r}")
    lifting = choose(Lifting, lifting, "lifting").value
    say = progress or (lambda _msg: None)
    start = time.perf_counter()
    bounds = wind_bounds_3d(params, spec.wind_max)
    H1, h1 = linear_rows_3d(params, spec.rate_max, floor)
    n_angle = h1.size - 8 - 4  # the cones; then per rotor floor, ceiling; then the rates
    return robust_sets_3d(params, spec, lifting, say, floor, H1, h1, n_angle, bounds, start=start)


def _stacked(polys: list[Any]) -> Any:
    """The outputs of several polynomials over ``z`` as one (their exponents merged)."""
    from refgov.core.polynomials import Polynomial

    exps = np.unique(np.vstack([p.exponents for p in polys]), axis=0)
    index = {tuple(e): k for k, e in enumerate(exps)}
    rows = []
    for p in polys:
        C = np.zeros((p.coefficients.shape[0], exps.shape[0]))
        for k, e in enumerate(p.exponents):
            C[:, index[tuple(e)]] += p.coefficients[:, k]
        rows.append(C)
    return Polynomial(np.vstack(rows), exps)


@contextlib.contextmanager
def _explained(spec: DisturbanceSpec, hint: str) -> Iterator[None]:
    """Re-raise a :class:`DisturbanceTooLargeError` with ``hint``."""
    try:
        yield
    except DisturbanceTooLargeError as exc:
        raise DisturbanceTooLargeError(f"no robust design exists for {spec.describe()}: {exc}; {hint}",
                                       exc.largest_scale) from None


def robust_sets_3d(params: QuadrotorParameters, spec: DisturbanceSpec, lifting: str, say: Callable[[str], None],
                   floor: str, H1: np.ndarray, h1: np.ndarray, first_thrust: int,
                   bounds: robust.DisturbanceBounds, vertical: float = 0.0, eta: np.ndarray | None = None,
                   margins_info: dict[str, Any] | None = None, start: float | None = None,
                   hint: str | None = None, splits: list[np.ndarray] | None = None,
                   rate_rows: list[int] | None = None) -> Any:
    """The robust 3-D sets of rows ``H1 z <= h1`` (``R``'s; the 8 linear thrust rows, floor and
    ceiling per rotor, at ``first_thrust``) under ``bounds`` (and ``vertical`` on ``v_z'``,
    :func:`reach_3d`), each rotor's thrust band tightened by ``eta`` (N, shape (4,): an output
    disturbance of the thrusts, :mod:`refgov.quadrotor.mismatch_3d`) on top of the margins
    between the instants (module docstring). The steps of :func:`compute_robust_design_3d`.
    ``hint``: what a :class:`~refgov.base.errors.DisturbanceTooLargeError` tells the user to
    change (default: the planar design's, :func:`refgov.quadrotor.robust._in_terms_of`).
    ``splits``: torque shares ``S`` (each (4, 12)) whose thrusts ``w_i m |mu| + S_i . z`` must
    all keep the band tightened by ``eta`` (the vertices of an interval of torque gains,
    :mod:`refgov.quadrotor.robust_rigid_3d`); then the design's own thrust rows keep only their
    margins between the instants, and each split adds its quadratic and linear thrust rows.
    ``rate_rows``: the rows reported as the rate rows' margin (default: the last four).

    Returns
    -------
    refgov.quadrotor.design_3d_sets.Design3D

    Raises
    ------
    refgov.base.errors.DisturbanceTooLargeError
        No robust set.
    """
    from refgov.quadrotor.design_3d_sets import Design3D, _admissible

    start = time.perf_counter() if start is None else start
    Ts, M = params.Ts, spec.intersample_points
    h_step = Ts / M
    A = design_system_3d(params)
    E = np.eye(N3)
    eta = np.zeros(4) if eta is None else np.asarray(eta, dtype=float)
    W = reach_3d(params, bounds, Ts, vertical)
    extra_rows: list[tuple[np.ndarray, float, float]] = []  # (row, bound, margin): the splits' linear rows

    def explained() -> Any:
        return robust._in_terms_of(spec) if hint is None else _explained(spec, hint)

    say("robust O_inf,Z1 (3-D)")
    with explained():
        set_z1 = robust_maximal_admissible_set(A, H1, h1, E, W)
    seconds_z1 = time.perf_counter() - start
    region = set_z1.polyhedron
    lo, hi = region.coordinate_bounds()

    say("margins between samples (3-D)")
    between = derivative_bounds_3d(params, bounds, region, h_step, vertical)
    mu_T = between.thrust
    T_lo, T_hi = design_thrust_bounds(params)
    w_share = thrust_split(params)[0]
    mg = params.m * params.g
    vertex_eta = splits is not None
    bands = []  # (polynomial, linear rows, their margins) per split
    for S in ([thrust_split(params)[1]] if splits is None else splits):
        mu_S = between.thrust_margins(S)
        bands.append(thrust_band_polynomials(params, floor, band=(T_lo + mu_S + eta, T_hi - mu_S - eta),
                                             split=(w_share, S)))
        if vertex_eta:
            for i in range(4):  # the floor's and the ceiling's linear parts, as linear_constraint_rows_3d
                collective = np.zeros(N3)
                collective[_W] = w_share[i] * mg
                extra_rows.append((-(S[i] + collective), w_share[i] * mg - T_lo,
                                   between.row_margin(S[i] + collective) + eta[i]))
                extra_rows.append((S[i] + collective, T_hi - w_share[i] * mg,
                                   max(between.row_margin(S[i] + collective), mu_S[i]) + eta[i]))
    band = bands[0] if len(bands) == 1 else _stacked(bands)
    if lifting == "full":
        basis = monomial_basis(N3, 2)
    else:
        basis = minimal_basis(A, np.vstack([np.eye(N3, dtype=int),
                                            band.exponents[band.exponents.sum(axis=1) > 0]]))
    n_angle = first_thrust
    margins = np.array([between.row_margin(c) for c in H1])
    for i in range(4):  # the ceiling's linear part, which the quadratic leans on: tightened band
        margins[n_angle + 2 * i + 1] = max(margins[n_angle + 2 * i + 1], mu_T[i])
        if eta[i] > 0.0 and not vertex_eta:  # the thrusts' output disturbance, on both linear rows
            margins[n_angle + 2 * i] += eta[i]
            margins[n_angle + 2 * i + 1] += eta[i]
    thrust_rows = [n_angle + k for k in range(8)]
    constraints: list[QuadraticConstraint] = []
    instants = [j * h_step for j in range(M)] + [Ts]  # the last: the left limit, thrust only
    for j, tau in enumerate(instants):
        Mt = None if j == 0 else intra_sample_map_3d(params, tau)
        F = None if j == 0 else reach_3d(params, bounds, tau, vertical)
        label = "Ts-" if j == M else f"{j}/{M}"
        for k, con in enumerate(quadratic_constraints(band.coefficients, band.exponents, -np.inf, 0.0,
                                                      output_map=Mt, extra=F)):
            constraints.append(dataclasses.replace(con, name=f"quadratic thrust {k} @ {label}"))
        rows = thrust_rows if j == M else range(h1.size)
        for r in rows:
            constraints.append(QuadraticConstraint(-h1[r], H1[r].copy(), np.zeros((N3, N3)), output_map=Mt,
                                                   extra=F, margin=float(margins[r]),
                                                   name=f"linear row {r} @ {label}"))
        for k, (row, b, mu) in enumerate(extra_rows):
            constraints.append(QuadraticConstraint(-b, row.copy(), np.zeros((N3, N3)), output_map=Mt,
                                                   extra=F, margin=float(mu), name=f"split thrust row {k} @ {label}"))

    say("robust O_inf,Z (3-D)")
    start_z = time.perf_counter()
    with explained():
        set_z = robust_lifted_admissible_set(A, basis, constraints, E, W, region,
                                             region_rows=region_box_constraints(region, basis))
    box_lo, box_hi = monomial_bounds(basis, lo, hi)
    info = robust.RobustInfo(
        spec=spec, bounds=bounds,
        margins={"thrust_N": float(np.max(mu_T)), "angle_rad": float(np.max(margins[:n_angle])),
                 "rate_rad_s": float(np.max(margins[-4:] if rate_rows is None else margins[rate_rows])),
                 "linear_thrust_N": float(np.max(margins[n_angle:n_angle + 8])),
                 "speeds_mps": [float(between.values[0]), float(between.values[4])],
                 **(margins_info or {}),
                 "seconds": time.perf_counter() - start},
        worst_margin_Z1=float(set_z1.worst_margin), worst_margin_Z=float(set_z.worst_margin))
    Z1 = _admissible("Z1", set_z1, A, np.eye(N3, dtype=int), params, seconds_z1)
    Z = _admissible("Z", set_z, set_z.lifted_matrix, set_z.basis.exponents, params,
                    time.perf_counter() - start_z)
    return Design3D(params, lifting, Z1, Z, box_lo, box_hi, floor=floor, robust=info)
