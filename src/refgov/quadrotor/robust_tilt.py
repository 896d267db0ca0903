"""The robust design for the rigid body flown by the tilt loop (``inner_loop = "tilt"``).

Same design model, gains and sets code as :mod:`refgov.quadrotor.robust`, in the tilt
coordinates of :mod:`refgov.quadrotor.tilt_loop`, with the bounds of
:mod:`refgov.quadrotor.tilt_mismatch`. What differs is the rows that keep the region:

- **tilt polygon** (in ``R``): ``(cos g, sin g) . t <= tan(a_max) cos(delta / 2)`` for headings
  ``g`` on a grid of spacing ``delta`` over ``[-psi_bar, psi_bar]`` and its three quarter turns
  (``a_max`` the smaller of the design's pitch and roll limits, margins subtracted). A heading
  between two grid points is a nonnegative combination of their unit vectors with weights
  summing to at most ``1 / cos(delta / 2)``, so ``|Rz(-psi) t|_inf <= tan(a_max)`` for every
  ``|psi| <= psi_bar``; and ``Rz(-psi) t = (tan theta, -tan phi / cos theta)``, so Euler
  ``|theta|, |phi| <= a_max``. (With ``psi_bar >= 45 deg`` the polygon is the inscribed 16-gon
  of the disc ``|t| <= tan(a_max)``.)
- **rate disc** (in ``R``): the 16-gon inscribed in ``|t'|_2 <= omega``, which keeps ``|(p,
  q)|_2 <= omega`` (the gnomonic map's singular values are at least 1);
- **true tilt** (in ``R``, with a ``tilt_max``): the 16-gon inscribed in ``|t|_2 <= tan(tilt)``,
  exact in these coordinates (``|t|`` is the tangent of the thrust axis' angle from the vertical);
- **speed rows** (in ``R``, with ``speed_max_mps``): ``|v_x|, |v_y| <= V``;
- the **torque rows** of the nominal design;
- **thrust rows** (in ``O``): per rotor and side, Eq. (34) in ``z`` plus the tilt compensation
  ``M^-1[i, 0] m g (z_1^2 + z_5^2) / 2``, plus ``alpha_i u_lon + beta_i u_lat`` at the four
  vertices of the ``(alpha_i, beta_i)`` box (the row is linear in them), tightened by ``eta``;
- the polygon and disc rows again in ``O`` at the intersample instants, as the angle and rate
  rows of the paper-loop design.

The region's speeds, yaw and altitude bounds come from the same fixed point as
:func:`refgov.quadrotor.robust.design_bounds` (speeds assumed, bounds computed, speeds they
imply checked), and the exit argument of :mod:`refgov.quadrotor.robust` applies unchanged: the
bounds hold on the region widened by ``REGION_WIDENING`` and every row is kept at every instant
by the Taylor margins between the constraint instants (:func:`_thrust_margin`).

**A sampled inner loop** (``inner_rate_hz``): the design model holds the torque laws between the
loop's samples (:func:`refgov.quadrotor.robust_model.held_split`, exact), so the reach carries only
what the held law leaves: in the rate channels the drift of ``t''`` under held torques, a sawtooth
of height ``h D`` (0 at each sample, :mod:`refgov.quadrotor.sampled_loop`), and with a lag the lag
channels' ``eps_h`` (:func:`refgov.quadrotor.motor_lag.sampled_lag_terms`). The yaw and altitude
loops take the sampling's terms as inputs, within the fixed point (which then also assumes
``|t''|`` and ``|v_h'|`` and checks them). The derivative bounds and the fixed point keep the
continuous model with the law's motion as a disturbance, ``delta = h (U + D)``: the same
trajectories obey it too, so its bounds hold for them, and the Taylor margins need no more.
``delta`` may jump at the inner samples, so a rate coordinate is ``w + int delta``: its rows keep
``w``'s Taylor margin (``(F z')_j``'s bound) plus ``delta h / 2``, and so do the thrust rows' rate
terms.

**Motor lag** (a vehicle with ``tau_m``): the design state gains the lag states ``a_lon =
t_x''``, ``a_lat = -t_y''`` (:func:`refgov.quadrotor.closed_loop.lagged_closed_loop_matrices`,
10 coordinates), exact with the tilt loop's leads, which cost thrust: the lead's share of the
commanded torques (``tau_m |rho|``, ``rho`` the held-torque drift) and of the yaw torque enter
the thrust rows' bands; the collective's lag error enters the altitude loop and the velocity
residuals (:mod:`refgov.quadrotor.motor_lag`). The rows stay those of the *commanded* thrusts: a
rotor's applied thrust is a convex combination of its past commands and its start (the hover
thrust), so commands kept in ``[0, T_max]`` keep it there too; rows keep each lag state near its
law (:func:`_lag_rows`). The fixed point then also assumes ``|t''|``, ``|v_h'|`` and the
collective's lag error, and checks them.

**Motor lag and a sampled loop together**: the leads are computed at the loop's samples and held,
so the lag states are exact there only. Between samples the lag channels carry a disturbance that
is 0 at each sample and grows at most linearly (:func:`refgov.quadrotor.motor_lag.sampled_lag_terms`:
the held command's drift and the lead's own drift; against the continuous law, the law's rate
too), a sawtooth bound of the held model's reach; the yaw torque's error and the collective's
(``(tau_m + h) sup |c_c'|``) enter the yaw and altitude loops. The fixed point also assumes the
yaw torque's error and ``|a'|``.

What the guarantee covers: the rigid body of :class:`refgov.flight.plants.nonlinear.NonlinearPlant`
with ``inner_loop = "tilt"`` (continuous, or sampled at the design's ``inner_rate_hz`` with its
commands held; with or without the vehicle's first-order motors ``tau_m``), ``A = B = 0``,
started at rest with yaw 0 at its altitude reference (and the motors at the hover thrust), in
any horizontal wind within ``wind_max``; RotorPy's lagged rotor speeds with
``model_mismatch = "rotorpy"`` (:func:`refgov.quadrotor.motor_lag.rotor_speed_terms`); crazyflow's
Crazyflie with ``model_mismatch = "crazyflow"`` (:mod:`refgov.quadrotor.crazyflow_rotors`: its
rotor law's residual against ``tau_m``, a constant on the lag channels; no design of it exists yet).

This module is long because the tilt design's fixed point couples the speed, sampling and motor-lag
bounds, each assumed and checked against what the others imply, before the sets are built.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from refgov.base.errors import ConfigError
from refgov.base.options import Lifting, choose
from refgov.core.lifting import minimal_basis
from refgov.core.monomials import monomial_basis, monomial_bounds
from refgov.core.reproducible import bound_up
from refgov.core.sets import (
    QuadraticConstraint,
    Zonotope,
    quadratic_constraints,
    region_box_constraints,
    robust_lifted_admissible_set,
    robust_maximal_admissible_set,
)
from refgov.quadrotor import robust
from refgov.quadrotor.robust_model import intra_sample_map, sampled_design_system
from refgov.quadrotor.closed_loop import LAG_INDEX, design_system
from refgov.quadrotor.control import wrench_polynomial
from refgov.quadrotor.disturbance import DisturbanceSpec
from refgov.quadrotor.mismatch import InnerLoopGains
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import (
    design_angle_bounds, design_tilt_bound, mixer_inverse_magnitudes, rotor_thrust_polynomials, tilt_polygon_rows, torque_bounds,
    torque_constraint_rows,
)
from refgov.quadrotor.sampled_loop import inner_period, law_rate_bounds, sampled_loop_bounds
from refgov.quadrotor.tilt_loop import TILT_YAW_GAINS
from refgov.quadrotor.motor_lag import lag_errors, rotor_speed_terms, sampled_lag_terms
from refgov.quadrotor import crazyflow_rotors
from refgov.quadrotor.tilt_mismatch import TiltBounds, body_accel_bound, held_torque_drift, tilt_bounds

__all__ = ["compute_tilt_design", "design_lag", "tilt_gains", "tilt_region_rows"]

#: Sides of the rate disc's inscribed polygon (and of the tilt polygon when it is a disc).
DISC_SIDES = 16
#: Headings per quarter of the tilt polygon's arc ``[-psi_bar, psi_bar]``.
ARC_PIECES = 4
#: Rounds of the speed fixed point.
SPEED_ROUNDS = 12
#: With lagged rotor speeds (``model_mismatch = "rotorpy"``): the lowest rotor thrust the sets
#: keep, as a share of the hover thrust, and the lag rows' share of the torque bound. The speed
#: lag's residual grows like ``(command gap)^2 / floor``, and the gap with the lag rows' bound.
SPEED_LAG_FLOOR = 0.4
SPEED_LAG_SPREAD = 0.02


def design_lag(params: QuadrotorParameters, spec: DisturbanceSpec | None) -> float | None:
    """The motor lag a robust design carries as states: the vehicle's ``tau_m`` for a tilt-loop
    design, else None (the 8-coordinate design state)."""
    if spec is None or spec.inner_loop != "tilt":
        return None
    return params.tau_m


def _padded(H: np.ndarray, n: int) -> np.ndarray:
    """Rows over the 8 paper coordinates as rows over an ``n``-coordinate design state."""
    return np.hstack([H, np.zeros((H.shape[0], n - H.shape[1]))])


#: With motor lag, how far the lag states may be from the law, as a fraction of the torque
#: rows' bound (a design choice: the rows only shrink the sets, any value keeps them sound).
LAG_SPREAD = 0.1


def _lag_rows(params: QuadrotorParameters, share: float = LAG_SPREAD) -> tuple[np.ndarray, np.ndarray]:
    """With motor lag, rows that keep each lag state near the law: ``|a_lon - u_lon(z)| <=
    share b_2 / J_yy`` and ``|a_lat - u_lat(z)| <= share b_1 / J_xx`` (``b`` the torque rows'
    bounds, :func:`refgov.quadrotor.thrust.torque_bounds`; ``u`` the laws, Eqs. 19, 29).

    No other row bounds the lag states (alone, the rate rows let ``|a|`` reach hundreds of
    rad/s^2, and the held-torque drift grows with ``|a|``). Between samples ``a`` follows ``u``
    (``a' = (u - a) / tau_m``); at a sample a new reference moves ``u``, so the rows also limit
    how far the governor moves the reference in one step. Any row keeps the sets sound.
    """
    b1, b2 = torque_bounds(params)
    u_lon, u_lat = _torque_laws(params)
    H = np.zeros((4, 10))
    for k, (law, idx) in enumerate(((u_lon, LAG_INDEX[0]), (u_lat, LAG_INDEX[1]))):
        if law[0] != 0.0 or np.any(law[9:] != 0.0):
            raise ConfigError("the motor-lag rows need torque laws linear in z (no theta v_x, phi v_y terms)")
        row = np.zeros(10)
        row[:8] = -law[1:9]  # the laws are linear in z (no constant, no products: Eq. 11)
        row[idx] = 1.0
        H[2 * k], H[2 * k + 1] = row, -row
    spread = share * np.array([b2 / params.J_yy] * 2 + [b1 / params.J_xx] * 2)
    return H, spread


def tilt_gains() -> InnerLoopGains:
    """The loops the tilt design is derived for: the plant's altitude gains, the tilt yaw gains."""
    return InnerLoopGains(k_psi=TILT_YAW_GAINS[0], k_r=TILT_YAW_GAINS[1])


def polygon_angles(psi_bar: float) -> tuple[np.ndarray, float]:
    """The tilt polygon's half set of normal angles and their spacing ``delta`` (the other half
    is their negatives): a ``DISC_SIDES``-gon when the yaw bound reaches 45 deg, else
    ``ARC_PIECES`` pieces of ``[-psi_bar, psi_bar]`` about each axis (module docstring)."""
    if psi_bar >= math.pi / 4:
        return np.arange(DISC_SIDES // 2) * 2.0 * math.pi / DISC_SIDES, 2.0 * math.pi / DISC_SIDES
    base = np.linspace(-psi_bar, psi_bar, ARC_PIECES + 1)
    return np.concatenate([base + k * math.pi / 2.0 for k in range(2)]), 2.0 * psi_bar / ARC_PIECES


def _polygon_rows(radius: float, psi_bar: float) -> tuple[np.ndarray, np.ndarray]:
    """The tilt polygon over ``z`` (module docstring); ``(t_x, t_y) = (z_1, -z_5)``."""
    angles, delta = polygon_angles(psi_bar)
    half = np.zeros((angles.size, 8))
    half[:, 1] = np.cos(angles)
    half[:, 5] = -np.sin(angles)
    # The other half turn as exact negatives: the rows are symmetric about the origin bit for bit.
    H = np.vstack([half, -half])
    return H, np.full(H.shape[0], radius * math.cos(delta / 2.0))


def _disc_rows(radius: float) -> tuple[np.ndarray, np.ndarray]:
    """The 16-gon inscribed in ``|(z_2, z_6)|_2 <= radius`` (the tilt rates)."""
    angles = np.arange(DISC_SIDES // 2) * 2.0 * math.pi / DISC_SIDES
    half = np.zeros((DISC_SIDES // 2, 8))
    half[:, 2], half[:, 6] = np.cos(angles), np.sin(angles)
    return np.vstack([half, -half]), np.full(DISC_SIDES, radius * math.cos(math.pi / DISC_SIDES))  # symmetric, bit for bit


def _tan_limit(params: QuadrotorParameters) -> float:
    """``tan(a_max)``, ``a_max`` the smaller of the design's pitch and roll limits."""
    return math.tan(min(design_angle_bounds(params)))


def _true_tilt_rows(params: QuadrotorParameters) -> tuple[np.ndarray, np.ndarray]:
    """With a tilt limit ``t``: the 16-gon inscribed in ``|(z_1, z_5)|_2 <= tan(t)``.

    In the tilt coordinates this is exact for any yaw: ``|t|_2 = |n_h| / n_z = tan`` of the
    angle between the thrust axis and the vertical, the true tilt. (The polygon is symmetric
    under ``t_y -> -t_y``, so it is the same over ``(z_1, z_5) = (t_x, -t_y)``.)
    """
    t = design_tilt_bound(params)
    if t is None:
        return np.zeros((0, 8)), np.zeros(0)
    return tilt_polygon_rows(math.tan(t))


def tilt_region_rows(params: QuadrotorParameters, omega: float, psi_bar: float,
                     speed_max: float | None) -> tuple[np.ndarray, np.ndarray]:
    """``R``'s rows over ``z``: tilt polygon, rate disc, torque rows, speed rows (module docstring).

    Parameters
    ----------
    params : QuadrotorParameters
    omega : float
        Rate limit, rad/s.
    psi_bar : float
        Yaw bound of the region, rad.
    speed_max : float or None
        Speed limit, m/s (None: no rows).

    Returns
    -------
    H, h : ndarray
    """
    parts = [_polygon_rows(_tan_limit(params), psi_bar), _disc_rows(omega), _true_tilt_rows(params),
             torque_constraint_rows(params)]
    if speed_max is not None:
        Hv = np.zeros((4, 8))
        Hv[0, 0], Hv[1, 0], Hv[2, 4], Hv[3, 4] = 1.0, -1.0, 1.0, -1.0
        parts.append((Hv, np.full(4, float(speed_max))))
    return np.vstack([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


def _rounded(b: TiltBounds) -> TiltBounds:
    """The bounds rounded outward onto :func:`bound_up`'s grid (same on every machine)."""
    def outward(interval: np.ndarray) -> np.ndarray:
        return np.stack([-bound_up(-interval[:, 0]), bound_up(interval[:, 1])], axis=1)

    return dataclasses.replace(b, vx=float(bound_up(b.vx)), vy=float(bound_up(b.vy)),
                               alpha=outward(b.alpha), beta=outward(b.beta),
                               eta_up=bound_up(b.eta_up), eta_down=bound_up(b.eta_down))


def _bounds_of(params: QuadrotorParameters, spec: DisturbanceSpec, fb: TiltBounds,
               sampled: tuple[float, float] = (0.0, 0.0),
               lag: tuple[float, float] | None = None,
               sawtooth: float | None = None) -> robust.DisturbanceBounds:
    """The design model's channel bounds: the wind's ``d w`` plus the velocity residuals, and a
    sampled loop's rate-channel term ``delta`` (lon, lat; :mod:`refgov.quadrotor.sampled_loop`).
    With a motor lag, ``lag = (d_lon, d_lat)``: the lag channels' disturbance bounds (0 with the
    tilt loop's leads, :mod:`refgov.quadrotor.motor_lag`; the collective's error is in ``fb``'s
    velocity residuals, through the altitude command's bound)."""
    wx, wy = spec.wind_max
    lon = np.array([params.d_x * wx + fb.vx, 0.0, float(sampled[0])])
    lat = np.array([params.d_y * wy + fb.vy, 0.0, float(sampled[1])])
    if lag is not None:
        lon, lat = np.append(lon, float(lag[0])), np.append(lat, float(lag[1]))
    sources = {"wind": {"lon": [params.d_x * wx, 0.0, 0.0], "lat": [params.d_y * wy, 0.0, 0.0]},
               "mismatch": {"inner_loop": "tilt", "lon": [fb.vx, 0.0, 0.0], "lat": [fb.vy, 0.0, 0.0],
                            "eta_up_N": fb.eta_up.tolist(), "eta_down_N": fb.eta_down.tolist(),
                            "collective_mps2": list(fb.collective), "yaw_accel_rad_s2": fb.yaw_accel,
                            "region": robust._plain(dataclasses.asdict(fb.region))}}
    if lag is not None:
        sources["motor_lag"] = {"tau_m_s": params.tau_m, "lon": [0.0, 0.0, 0.0, float(lag[0])],
                                "lat": [0.0, 0.0, 0.0, float(lag[1])]}
    if spec.inner_rate_hz is not None:
        sources["sampled_inner_loop"] = {"inner_rate_hz": spec.inner_rate_hz,
                                         "lon": [0.0, 0.0, float(sampled[0])],
                                         "lat": [0.0, 0.0, float(sampled[1])]}
    return robust.DisturbanceBounds(lon, lat, float(np.max(fb.eta_up)), float(np.max(fb.eta_down)),
                                    sources=sources, lag_sawtooth=sawtooth)


def _held_bounds(bounds: robust.DisturbanceBounds, rate: tuple[float, float],
                 period: float) -> robust.DisturbanceBounds:
    """The reach's bounds for the held design model of a loop sampled every ``period`` s: the
    continuous model's, with the rate channel (or with a lag the lag channel) replaced by what the
    held law leaves, ``rate`` (lon, lat), a sawtooth's height (:class:`robust.DisturbanceBounds`)."""
    lon, lat = bounds.lon.copy(), bounds.lat.copy()
    lon[2:], lat[2:] = 0.0, 0.0
    lon[-1], lat[-1] = float(rate[0]), float(rate[1])
    if bounds.steady is not None:  # constant parts between the velocity and the last channel stay
        lon[2:-1] += bounds.steady[0][2:-1]
        lat[2:-1] += bounds.steady[1][2:-1]
    sources = {**bounds.sources, "held_law": {"period_s": float(period), "lon": lon.tolist(), "lat": lat.tolist()}}
    return dataclasses.replace(bounds, lon=lon, lat=lat, lag_sawtooth=None, held_period=float(period),
                               sources=sources)


def _with_steady(bounds: robust.DisturbanceBounds, rate: float, lag: float) -> robust.DisturbanceBounds:
    """``bounds`` with constant parts ``rate`` on the rate channels and ``lag`` (already in the
    entries) on the lag channels: crazyflow's gyroscopic torques and rotor residual."""
    lon, lat = bounds.lon.copy(), bounds.lat.copy()
    lon[2] += rate
    lat[2] += rate
    steady = np.array([0.0, 0.0, rate, lag])
    sources = {**bounds.sources, "crazyflow_rotors": {"rate_channel": rate, "lag_channel": lag}}
    return dataclasses.replace(bounds, lon=lon, lat=lat, steady=(steady, steady.copy()), sources=sources)


def design_dynamics(params: QuadrotorParameters, spec: DisturbanceSpec) -> np.ndarray:
    """``A_z`` of a tilt-loop design: the held model when the loop is sampled (``inner_rate_hz``;
    :func:`refgov.quadrotor.robust_model.sampled_design_system`), else
    :func:`refgov.quadrotor.closed_loop.design_system`."""
    lag = design_lag(params, spec)
    if spec.inner_rate_hz is None:
        return design_system(params, lag)
    return sampled_design_system(params, lag, inner_period(params, spec.inner_rate_hz))


def _thrust_margin(poly: np.ndarray, deriv: Any, h: float) -> float:
    """The Taylor margin ``kappa h^2 / 8 + L_r h / 2`` of one thrust row between instants.

    ``poly`` is over the 13 monomials ``(1, z_0..z_7, z_1 z_0, z_5 z_4, z_1^2, z_5^2)``. Rough
    part (the velocities may jump): ``|c_vx| |v_x'| + |c_vy| |v_y'| + |alpha| (|z_1'| |v_x| +
    |z_1| |v_x'|) + ...``; smooth part: the linear angle and rate terms' curvature plus the
    squares' ``|(z^2)''| <= 2 (|z'|^2 + |z| |z''|)``.
    """
    r, c, v = deriv.rates, deriv.curvature, deriv.values
    lin = poly[1:9]
    al, be, s1, s5 = poly[9], poly[10], poly[11], poly[12]
    rough = (abs(lin[0]) * r[0] + abs(lin[4]) * r[4] + abs(al) * (r[1] * v[0] + v[1] * r[0])
             + abs(be) * (r[5] * v[4] + v[5] * r[4]))
    curv = (sum(abs(lin[j]) * c[j] for j in (1, 2, 5, 6))
            + 2.0 * abs(s1) * (r[1] ** 2 + v[1] * c[1]) + 2.0 * abs(s5) * (r[5] ** 2 + v[5] * c[5]))
    return float(curv * h * h / 8.0 + rough * h / 2.0)


def _torque_laws(params: QuadrotorParameters) -> tuple[np.ndarray, np.ndarray]:
    """``u_lon``, ``u_lat`` (Eqs. 19, 29 over the inertia) over the 11 design monomials."""
    W = wrench_polynomial(params).coefficients
    return W[2] / params.J_yy, W[1] / params.J_xx


def _thrust_rows(params: QuadrotorParameters, fb: TiltBounds) -> tuple[list[tuple[int, np.ndarray]], np.ndarray]:
    """Per rotor the four vertex polynomials of the ``(alpha_i, beta_i)`` box over the 13
    monomials, and those exponents.

    (One row at the box's centre widened by ``w_alpha sup|u_lon| + w_beta sup|u_lat|`` was
    tried: the torque laws' bound over the tube is so large that the lower thrust row fails.)
    """
    coeffs, exps = rotor_thrust_polynomials(params)
    squares = np.zeros((2, 8), dtype=int)
    squares[0, 1], squares[1, 5] = 2, 2
    exps13 = np.vstack([exps, squares])
    share = robust._collective_share(params)  # BLAS-free: the same rows on every machine
    W = wrench_polynomial(params).coefficients
    u_lon, u_lat = W[2] / params.J_yy, W[1] / params.J_xx
    rows = []
    for i in range(4):
        base = np.concatenate([coeffs[i], [share[i] * params.m * params.g / 2.0] * 2])
        for a_v in fb.alpha[i]:
            for b_v in fb.beta[i]:
                rows.append((i, base + np.concatenate([a_v * u_lon + b_v * u_lat, [0.0, 0.0]])))
    return rows, exps13


def compute_tilt_design(
    params: QuadrotorParameters,
    spec: DisturbanceSpec,
    lifting: str | Lifting = "full",
    progress: Callable[[str], None] | None = None,
) -> tuple[Any, Any, np.ndarray, np.ndarray, robust.RobustInfo]:
    """The robust ``R`` and ``O`` for the tilt loop; as :func:`refgov.quadrotor.robust.compute_robust_design`.

    Parameters
    ----------
    params : QuadrotorParameters
    spec : DisturbanceSpec
        With ``inner_loop = "tilt"``.
    lifting : {"full", "minimal"}
    progress : callable, optional
        ``progress(message)`` at each stage.

    Returns
    -------
    set_z1, set_z, box_lower, box_upper, info
        As :func:`refgov.quadrotor.robust.compute_robust_design`.

    Raises
    ------
    refgov.base.errors.DisturbanceTooLargeError
        When no robust set exists (the message names the stage and the largest scale that fits).
    ConfigError
        When the speeds find no fixed point, or the plant has aerodynamic torques (``A``, ``B``).
    """
    lifting = choose(Lifting, lifting, "lifting").value
    if np.any(params.A) or np.any(params.B):
        raise ConfigError("the tilt loop's design is derived for A = B = 0 (no aerodynamic torques).")
    say = progress or (lambda _msg: None)
    start = time.perf_counter()
    period = None if spec.inner_rate_hz is None else inner_period(params, spec.inner_rate_hz)
    lag = design_lag(params, spec)
    speeds_lag = spec.model_mismatch == "rotorpy"  # RotorPy's motors: lagged rotor speeds
    if speeds_lag and (lag is None or period is None):
        raise ConfigError("model_mismatch = \"rotorpy\" needs the vehicle's tau_m (RotorPy's default motors: "
                          "tau_m = 0.005) and an inner_rate_hz")
    floor = SPEED_LAG_FLOOR * params.hover_thrust if speeds_lag else 0.0
    spread_share = SPEED_LAG_SPREAD if speeds_lag else LAG_SPREAD
    speed_terms = None
    # crazyflow's Crazyflie: its rotor law against the thrust lag, a constant residual (crazyflow_rotors).
    rotors = spec.model_mismatch == "crazyflow"
    cf_terms = None
    first_round = ""  # the lag's first estimates, for the message when they do not settle
    if rotors:
        if lag is None or period is None:
            raise ConfigError("model_mismatch = \"crazyflow\" needs the vehicle's tau_m (examples/crazyflie-guarantee.toml) "
                              "and an inner_rate_hz")
        bad = crazyflow_rotors.crazyflow_vehicle_mismatch(params)
        if bad:
            raise ConfigError(f"model_mismatch = \"crazyflow\" is for crazyflow's cf2x_L250, and this vehicle is not it: "
                              f"{'; '.join(bad[:2])}{'' if len(bad) <= 2 else f' and {len(bad) - 2} more'}")
        floor = crazyflow_rotors.THRUST_FLOOR * params.hover_thrust
        spread_share = crazyflow_rotors.LAG_SPREAD
    gains = tilt_gains()
    omega, Ts, M = spec.rate_max, params.Ts, spec.intersample_points
    h = Ts / M
    # A sampled loop: the design model holds the laws between the loop's samples (exact), and
    # the reach carries only what the held law leaves (_held_bounds).
    A_z = design_dynamics(params, spec)
    n = A_z.shape[0]
    E = np.eye(n)
    widen = 1.0 + robust.REGION_WIDENING
    # The yaw bound depends on the angles and rates only: a first pass at any speeds gives it
    # (rounded up onto bound_up's grid, a wider heading range: the same rows on every machine).
    psi_bar = float(bound_up(tilt_bounds(params, omega, spec.wind_max, (1.0, 1.0), gains, widen).region.psi))
    H1, h1 = tilt_region_rows(params, omega, psi_bar, spec.speed_max_mps)
    H1 = _padded(H1, n)
    if lag is not None:
        H_lag, h_lag = _lag_rows(params, spread_share)
        H1, h1 = np.vstack([H1, H_lag]), np.concatenate([h1, h_lag])
        spread = (float(h_lag[0]), float(h_lag[2]))  # |a - u(z)| per axis, kept by those rows
        share = mixer_inverse_magnitudes(params)
    say("nominal O_inf,Z1 (the region of the mismatch bounds)")
    nominal = robust_maximal_admissible_set(A_z, H1, h1, E, Zonotope(np.zeros(n), np.zeros((n, 0))))
    extremes = robust.tube_extremes(params, nominal.polyhedron, lag=lag)
    wind_only = robust._wind_bounds(params, spec.wind_max)
    if lag is not None:
        wind_only = dataclasses.replace(wind_only, lon=np.append(wind_only.lon, 0.0),
                                        lat=np.append(wind_only.lat, 0.0))
    deriv = robust.derivative_bounds(params, spec, wind_only, extremes, h, lag=lag)
    speeds = (1.1 * deriv.values[0] + 0.1, 1.1 * deriv.values[4] + 0.1)
    # A sampled loop's assumptions: |t''| per component, |v_h'|, and the rate-channel term delta.
    accel = float(bound_up(1.1 * max(deriv.rates[2], deriv.rates[6])))
    horizontal = float(bound_up(1.1 * math.hypot(deriv.rates[0], deriv.rates[4])))
    delta = (0.0, 0.0)
    sampled = None
    # A motor lag's assumptions: |t''| and |v_h'| (accel, horizontal, as above) and the
    # collective's lag error, grown until what they imply is within them.
    lag_assumed = 0.0
    lag_terms = None
    # Sampled and lagged: the yaw torque's error e_r and |a'| (the lag states' rate), assumed too.
    yaw_input = 0.0
    lag_rate = 0.0 if lag is None else float(bound_up(1.1 * max(deriv.rates[i] for i in LAG_INDEX)))
    say("mismatch bounds")
    for _ in range(SPEED_ROUNDS):
        if period is None or lag is not None:
            try:
                fb = _rounded(tilt_bounds(params, omega, spec.wind_max, speeds, gains, widen,
                                          extra_inputs=(yaw_input, lag_assumed)))
            except ConfigError as exc:  # the yaw bound past 90 deg: the lag's errors grew without end
                if lag is None:
                    raise
                raise ConfigError(f"the motor lag's bounds do not settle (tau_m = {lag:g} s): with the collective's "
                                  f"error assumed {lag_assumed:.3g} m/s^2 and the yaw torque's {yaw_input:.3g} rad/s^2 "
                                  f"the yaw loop's bound fails ({exc}){first_round}") from None
        else:
            fb, sampled = sampled_loop_bounds(params, omega, spec.wind_max, speeds, gains, widen,
                                              period, accel, horizontal)
            fb = _rounded(fb)
        if lag is not None:
            errors = lag_errors(params, fb.region, gains, lag, (horizontal, horizontal), fb.yaw_accel,
                                body_accel_bound(params, fb.region, accel), hold=period or 0.0)
            # The law asks for t'' = u - tau_m rho (the lag states' drift compensated, exact:
            # tilt_loop.TiltLaw): no lag-channel residual; the commanded torques differ from
            # the law's by J (q', p')-changes of at most |G^-1| n_z tau_m |rho| <= tau_m |rho|,
            # and the yaw torque by its lead (motor_lag).
            rho = held_torque_drift(params, fb.region, accel, fb.yaw_accel)
            extra_torque = lag * math.hypot(*rho)
            # Rounded up: the same rows on every machine.
            eta = bound_up(extra_torque * (share[:, 1] * params.J_xx + share[:, 2] * params.J_yy)
                           + share[:, 3] * params.J_zz * errors.yaw_lead)
            fb = dataclasses.replace(fb, eta_up=fb.eta_up + eta, eta_down=fb.eta_down + eta)
            lag_terms = (0.0, 0.0)
            if period is not None:
                sampled_lag = sampled_lag_terms(
                    params, fb.region, law_rate_bounds(params, deriv.rates[:8]), spread,
                    lag, period, accel, lag_rate, rho, errors, gains, fb.yaw_accel, yaw_input)
                lag_terms = tuple(float(bound_up(x)) for x in sampled_lag.lag_channel)
                held_terms = tuple(float(bound_up(x)) for x in sampled_lag.held_channel)
                need_yaw = sampled_lag.yaw_error
                if speeds_lag:  # the residual is a sawtooth too: 0 at the samples, then linear
                    speed_terms = rotor_speed_terms(params, fb.region, lag, period, floor, sampled_lag.gap, rho,
                                                    errors, yaw_input, lag_assumed)
                    extra = speed_terms.lag_channel
                    lag_terms = (float(bound_up(lag_terms[0] + extra)), float(bound_up(lag_terms[1] + extra)))
                    held_terms = (float(bound_up(held_terms[0] + extra)), float(bound_up(held_terms[1] + extra)))
                    need_yaw += speed_terms.yaw_error
                if rotors:  # a constant residual on the lag channels (not 0 at the samples)
                    cf_terms = crazyflow_rotors.design_terms(params, fb.region, lag, floor, sampled_lag.gap, rho,
                                                             errors, yaw_input, lag_assumed)
                    extra = cf_terms.lag_channel
                    lag_terms = (float(bound_up(lag_terms[0] + extra)), float(bound_up(lag_terms[1] + extra)))
                    held_terms = (float(bound_up(held_terms[0] + extra)), float(bound_up(held_terms[1] + extra)))
                    need_yaw += cf_terms.yaw_error
            if not first_round:
                first_round = (f"; first estimates: the collective's lag error {errors.collective:.3g} m/s^2, the yaw "
                               f"lead {errors.yaw_lead:.3g} rad/s^2" + ("" if cf_terms is None else
                               f", crazyflow's rotors {cf_terms.collective:.3g} m/s^2 on the collective, "
                               f"{cf_terms.yaw_error:.3g} rad/s^2 on the yaw torque, {cf_terms.lag_channel:.4g} "
                               f"rad/s^3 on the lag channels"))
        bounds = _bounds_of(params, spec, fb, delta, lag_terms, None if lag is None else period)
        if cf_terms is not None:
            bounds = _with_steady(bounds, float(bound_up(cf_terms.rate_channel)), float(bound_up(cf_terms.lag_channel)))
        deriv = robust.derivative_bounds(params, spec, bounds, extremes, h, lag=lag)
        implied = (float(deriv.values[0]), float(deriv.values[4]))
        settled = implied[0] <= speeds[0] and implied[1] <= speeds[1]
        if lag is not None:
            need_accel = float(max(deriv.rates[2], deriv.rates[6]))
            need_horizontal = float(max(deriv.rates[0], deriv.rates[4]))
            collective = errors.collective + (0.0 if speed_terms is None else speed_terms.collective)
            collective += 0.0 if cf_terms is None else cf_terms.collective
            settled = (settled and need_accel <= accel and need_horizontal <= horizontal
                       and collective <= lag_assumed)
            accel = float(bound_up(max(accel, 1.02 * need_accel)))
            horizontal = float(bound_up(max(horizontal, 1.02 * need_horizontal)))
            lag_assumed = float(bound_up(max(lag_assumed, 1.02 * collective)))
            if period is not None:
                need_rate = float(max(deriv.rates[i] for i in LAG_INDEX))
                settled = settled and need_yaw <= yaw_input and need_rate <= lag_rate
                yaw_input = float(bound_up(max(yaw_input, 1.02 * need_yaw)))
                lag_rate = float(bound_up(max(lag_rate, 1.02 * need_rate)))
        if sampled is not None:
            U = law_rate_bounds(params, deriv.rates)
            need = (period * (U[0] + sampled.drift[0]), period * (U[1] + sampled.drift[1]))
            need_accel = float(max(deriv.rates[2], deriv.rates[6]))
            need_horizontal = math.hypot(deriv.rates[0], deriv.rates[4])
            settled = (settled and need[0] <= delta[0] and need[1] <= delta[1] and need_accel <= accel
                       and need_horizontal <= horizontal)
            # Grow the assumptions past what they imply (rounded up: the same rows on every machine).
            # In the round that settles, delta may still grow by up to 2 %: the reach keeps the
            # delta it was built with (>= what is needed), the margins below the grown one.
            delta = (float(bound_up(max(delta[0], 1.02 * need[0]))), float(bound_up(max(delta[1], 1.02 * need[1]))))
            accel = float(bound_up(max(accel, 1.02 * need_accel)))
            horizontal = float(bound_up(max(horizontal, 1.02 * need_horizontal)))
        if settled:
            break
        speeds = (max(implied[0], speeds[0]), max(implied[1], speeds[1]))
    else:
        raise ConfigError("the tilt design found no consistent speed bound (still growing after "
                          f"{SPEED_ROUNDS} rounds: {implied!r} m/s); set speed_max_mps or lower the wind{first_round}")
    if sampled is not None:
        say(f"sampled inner loop (h = {period:g} s): rate-channel term {delta[0]:.3g} / {delta[1]:.3g} "
            f"rad/s^2 (held-torque drift {sampled.drift[0]:.4g} / {sampled.drift[1]:.4g} rad/s^3, "
            f"|t''| <= {accel:.4g} rad/s^2)")
    if lag_terms is not None:
        say(f"motor lag (tau_m = {lag:g} s): compensated drift up to {extra_torque / lag:.3g} rad/s^3 "
            f"and yaw lead {errors.yaw_lead:.3g} rad/s^2 ({float(np.max(eta)):.3g} N per rotor), collective "
            f"error {lag_assumed:.3g} m/s^2 (|t''| <= {accel:.4g} rad/s^2)"
            + ("" if period is None else f"; sampled at h = {period:g} s: lag-channel terms {lag_terms[0]:.4g} / "
               f"{lag_terms[1]:.4g} rad/s^3 ({held_terms[0]:.4g} / {held_terms[1]:.4g} against the held law), yaw torque error {yaw_input:.3g} rad/s^2")
            + ("" if speed_terms is None else f"; rotor speeds lagged and led: thrust floor {floor:.3g} N, "
               f"command gap <= {float(np.max(speed_terms.thrust_gap)):.3g} N (speed command's excess "
               f"{float(np.max(speed_terms.command_excess)):.3g} N), thrust-rate residual <= "
               f"{float(np.max(speed_terms.thrust_rate)):.3g} N/s ({speed_terms.lag_channel:.4g} rad/s^3 of the lag terms)")
            + ("" if cf_terms is None else f"; crazyflow's rotors: residual {float(np.min(cf_terms.residual[0])):.3g} to "
               f"{float(np.max(cf_terms.residual[1])):.3g} N/s ({cf_terms.lag_channel:.4g} rad/s^3 of the lag terms), "
               f"collective {cf_terms.collective:.3g} m/s^2, yaw {cf_terms.yaw_error:.3g} rad/s^2, gyroscopic "
               f"{cf_terms.rate_channel:.3g} rad/s^2"))
    # The reach of the held model: what the held law leaves in the rate (lag) channels.
    if period is None:
        reach_bounds = bounds
    elif lag is None:
        reach_bounds = _held_bounds(bounds, tuple(float(bound_up(period * d)) for d in sampled.drift), period)
    else:
        reach_bounds = _held_bounds(bounds, held_terms, period)
    W = robust._reach(params, reach_bounds, Ts, lag)
    say("robust O_inf,Z1")
    with robust._in_terms_of(spec, lag):
        set_z1 = robust_maximal_admissible_set(A_z, H1, h1, E, W)
    region = set_z1.polyhedron
    lo, hi = region.coordinate_bounds()
    deriv = robust.derivative_bounds(params, spec, bounds, robust.tube_extremes(params, region, lag=lag), h,
                                     lag=lag)
    mu_angle = max(deriv.curvature[1], deriv.curvature[5]) * h * h / 8.0
    # A rate coordinate is w + int(delta): w'' = (F z')_j (its curvature, delta' left out) and
    # the integral of |d| <= delta leaves its chord by at most delta h / 2 (delta may jump).
    mu_rate = max(deriv.curvature[2], deriv.curvature[6]) * h * h / 8.0 + max(delta) * h / 2.0
    rows, exps13 = _thrust_rows(params, fb)
    exps13 = np.hstack([exps13, np.zeros((exps13.shape[0], n - 8), dtype=exps13.dtype)])
    if lifting == "full":
        basis = monomial_basis(n, 2)
    else:
        basis = minimal_basis(A_z, np.vstack([np.eye(n, dtype=int), exps13[exps13.sum(axis=1) > 0]]))
    Ha, ha = _polygon_rows(_tan_limit(params), psi_bar)
    Ht, ht = _true_tilt_rows(params)
    Ha, ha = _padded(np.vstack([Ha, Ht]), n), np.concatenate([ha, ht])
    Hr, hr = _disc_rows(omega)
    Hr = _padded(Hr, n)
    constraints: list[QuadraticConstraint] = []
    mu_thrust = 0.0
    for j, tau in enumerate([j * h for j in range(M)] + [Ts]):
        Mt = None if j == 0 else intra_sample_map(params, tau, lag, period)
        F = robust._reach(params, reach_bounds, tau, lag)
        label = "Ts-" if j == M else f"{j}/{M}"
        for i, poly in rows:
            mu = _thrust_margin(poly, deriv, h) + (abs(poly[3]) * delta[0] + abs(poly[7]) * delta[1]) * h / 2.0
            mu_thrust = max(mu_thrust, mu)
            excess = 0.0 if speed_terms is None else float(speed_terms.command_excess[i])
            up = quadratic_constraints(poly, exps13, -np.inf, params.T_max, output_map=Mt, extra=F,
                                       margin=float(fb.eta_up[i]) + mu + excess)
            down = quadratic_constraints(poly, exps13, floor, np.inf, output_map=Mt, extra=F,
                                         margin=float(fb.eta_down[i]) + mu)
            constraints += [dataclasses.replace(c, name=f"T{i + 1} <= max @ {label}") for c in up]
            constraints += [dataclasses.replace(c, name=f"T{i + 1} >= min @ {label}") for c in down]
        if j == M:
            continue
        # A unit row over two coordinates moves at most sqrt(2) times their common bound.
        for H, hh, mu, name in ((Ha, ha, mu_angle, "tilt"), (Hr, hr, mu_rate, "tilt rate")):
            for k, (row, b) in enumerate(zip(H, hh)):
                constraints.append(QuadraticConstraint(-b, row, np.zeros((n, n)), output_map=Mt, extra=F,
                                                       margin=mu * math.sqrt(2.0),
                                                       name=f"{name} {k} @ {label}"))
    say("robust O_inf,Z")
    with robust._in_terms_of(spec, lag):
        set_z = robust_lifted_admissible_set(A_z, basis, constraints, E, W, region,
                                             region_rows=region_box_constraints(region, basis))
    box_lo, box_hi = monomial_bounds(basis, lo, hi)
    info = robust.RobustInfo(
        spec=spec, bounds=reach_bounds,
        margins={"thrust_N": mu_thrust, "angle_rad": float(mu_angle), "rate_rad_s": float(mu_rate),
                 "coning_rad2_s": 0.0, "speeds_mps": [float(deriv.values[0]), float(deriv.values[4])],
                 "psi_bar_rad": float(fb.region.psi), "r_bar_rad_s": float(fb.region.r),
                 **({} if lag_terms is None else {"motor_lag": {
                     "tau_m_s": lag, "compensated_drift_rad_s3": extra_torque / lag,
                     "compensation_thrust_N": float(np.max(eta)),
                     "collective_error_mps2": lag_assumed, "yaw_lead_rad_s2": errors.yaw_lead,
                     "tilt_accel_rad_s2": accel,
                     **({} if period is None else {
                         "inner_period_s": period, "lag_channel_rad_s3": [float(x) for x in lag_terms],
                         "held_lag_channel_rad_s3": [float(x) for x in held_terms],
                         "yaw_torque_error_rad_s2": yaw_input, "lag_rate_rad_s3": lag_rate}),
                     **({} if speed_terms is None else {"rotor_speed": {
                         "thrust_floor_N": floor, "command_gap_N": float(np.max(speed_terms.thrust_gap)),
                         "command_excess_N": float(np.max(speed_terms.command_excess)),
                         "thrust_rate_residual_N_s": float(np.max(speed_terms.thrust_rate)),
                         "lag_channel_rad_s3": speed_terms.lag_channel,
                         "collective_mps2": speed_terms.collective, "yaw_error_rad_s2": speed_terms.yaw_error}}),
                     **({} if cf_terms is None else {"crazyflow_rotors": {
                         "thrust_floor_N": floor, "residual_N_s": [float(np.min(cf_terms.residual[0])),
                                                                   float(np.max(cf_terms.residual[1]))],
                         "lag_channel_rad_s3": cf_terms.lag_channel, "collective_mps2": cf_terms.collective,
                         "yaw_error_rad_s2": cf_terms.yaw_error, "rate_channel_rad_s2": cf_terms.rate_channel}})}}),
                 **({} if sampled is None else {"sampled_inner_loop": {
                     "period_s": sampled.period, "rate_channel_rad_s2": [float(bounds.lon[2]), float(bounds.lat[2])],
                     "held_rate_channel_rad_s2": [float(reach_bounds.lon[2]), float(reach_bounds.lat[2])],
                     "held_torque_drift_rad_s3": list(sampled.drift), "tilt_accel_rad_s2": accel,
                     "yaw_input_rad_s2": sampled.yaw_input, "vertical_input_mps2": sampled.vertical_input}}),
                 "seconds": time.perf_counter() - start},
        worst_margin_Z1=float(set_z1.worst_margin), worst_margin_Z=float(set_z.worst_margin),
    )
    return set_z1, set_z, box_lo, box_hi, info
