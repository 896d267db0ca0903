"""crazyflow's rotors against the design's thrust lag (``model_mismatch = "crazyflow"``).

**crazyflow 0.4.0's rotor law** (``crazyflow.dynamics.first_principles.dynamics.dynamics``, the
``Dynamics.first_principles`` model, parameters ``[cf2x_L250]`` of its ``params.toml`` read by
``crazyflow.dynamics.load_params``). Each rotor's speed ``w`` (RPM) follows the command ``c``
(RPM; refgov sends ``motor_force2rotor_vel`` of the commanded thrust, the inverse of its
``rpm2thrust``, after crazyflow's ``clip_rotor_vel_cmd`` to ``[thrust_min, thrust_max]``) as

    w' = a1 (c - w) + a2 (c^2 - w^2)   if c > w   (spin-up),
    w' = d1 (c - w) + d2 (c^2 - w^2)   otherwise  (spin-down),

``rotor_dyn_coef = [a1, a2, d1, d2]`` = ``[7.3556, 0, 0, 2.4444e-4]`` for the ``cf2x_L250``: it
spins up with the constant time constant ``1 / a1`` = 0.136 s and down with ``1 / (d2 (c + w))``,
which depends on the speeds: 0.244 s at ``thrust_min``, 0.106 s at hover, 0.088 s at
``thrust_max``. Its thrust is ``T(w) = k0 + k1 w + k2 w^2`` (``rpm2thrust``, ``k0 = 0``, ``k1 <
0``), its yaw torque ``Q(w) = c0 + c1 w + c2 w^2`` (``rpm2torque``), and the rotors add the
gyroscopic torque ``[q H, -p H, H']`` with ``H = I_p sum s_i w_i`` (rad/s; ``prop_inertia``,
``s_i`` the spins of its mixing matrix). crazyflow integrates all of it with its ``euler``
integrator at 500 Hz (``Sim(freq=500)``), each rotor command held over one step.

**Against the thrust lag the design carries** (``T' = (T_c - T) / tau``, :mod:`refgov.quadrotor.motor_lag`):
``a1 (c - w) + a2 (c^2 - w^2) = lam (c - w)`` with ``lam = a1 + a2 (c + w)`` (``d1 + d2 (c + w)``
spinning down), ``T_c - T = s (c - w)`` with the secant ``s = k1 + k2 (c + w)``, and the tangent
``T_w(w) = k1 + 2 k2 w = s - k2 (c - w)``, so exactly

    T' = T_w(w) w' = lam (T_c - T) - lam k2 (c - w)^2,
    r  = T' - (T_c - T) / tau = (lam - 1 / tau) (T_c - T) - lam k2 (c - w)^2.

- **the asymmetry**: ``lam`` is affine in ``c + w``, so over speeds in ``[w_lo, w_hi]`` (the
  thrusts the design keeps, ``[F, T_max]``) it lies between its values at ``c + w =
  2 w_lo`` and ``2 w_hi`` on each branch, exactly (:func:`lag_rates`). Spinning up ``T_c - T > 0``,
  down ``< 0``: with ``|T_c - T| <= G`` the term lies in ``[min(0, (lam_up_lo - 1/tau) G), max(0,
  (lam_up_hi - 1/tau) G)]`` up and ``[min(0, -(lam_dn_hi - 1/tau) G), max(0, (1/tau - lam_dn_lo)
  G)]`` down;
- **speed against thrust**: ``c - w = (T_c - T) / s`` and ``s >= k1 + 2 k2 w_lo > 0``, so the
  second term lies in ``[-lam k2 G^2 / s^2, 0]`` (RotorPy's ``-(sqrt(T_c) - sqrt(T))^2 / tau`` is
  its ``k1 = 0`` case); both terms are bounded together over pieces of ``c + w``
  (:func:`thrust_rate_residual`), so their worst cases are taken at the same speeds;
- **the gap** ``G``: ``w'`` has the sign of ``c - w`` (``lam > 0``), so over a hold of the
  command ``|T_c - T|`` only shrinks (crazyflow's Euler step keeps that while ``h lam < 1``: 0.023
  here), and ``G`` is the gap at the loop's samples, :func:`refgov.quadrotor.motor_lag.command_gap`.

**The nominal ``tau``** (:func:`nominal_tau`): the first term's size is ``G max |lam - 1/tau|``
over both branches' ranges, which ``1/tau`` at the middle of ``[lam_min, lam_max]`` minimises
(``tau = 2 / (lam_min + lam_max)``, the residual then ``G (lam_max - lam_min) / 2``); the second
term is of second order in ``G`` and left out of the choice. Any ``tau`` keeps the bound sound.

**The other terms** (:func:`rotor_torque_terms`): the yaw torque ``Q(w)`` is not ``rho T(w)``
(Eq. 33's one ratio, crazyflow's at hover): ``Q - rho T`` vanishes at hover and is bounded over
``[w_lo, w_hi]`` per rotor (a quadratic: its ends and vertex); the gyroscopic pitch and roll
torques are at most ``|(p, q)|_2 I_p |sum s_i w_i|``, ``|sum s_i w_i| <= 2 (w_hi - w_lo)`` (two
rotors of each spin), and ``H'`` at most ``I_p 4 lam_hi G / s_lo``; the body ``z`` drag (the
paper's model has none) is a force along the thrust axis, ``-m d_z (n . v) n``, i.e. a collective
error of at most ``d_z |v|``, which enters as the motors' collective error does.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from refgov.base.errors import ConfigError
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import mixing_matrix

__all__ = ["CF2X_L250", "CrazyflowRotorTerms", "CrazyflowRotors", "crazyflow_vehicle_mismatch", "design_terms", "lag_rates",
           "nominal_tau", "rotor_rate", "rotor_torque_terms", "thrust_rate_residual"]

RPM_TO_RAD_S = 2.0 * math.pi / 60.0
#: Relative tolerance of the vehicle check (as the crazyflow plant's).
MATCH_RTOL = 1e-6


@dataclasses.dataclass(frozen=True)
class CrazyflowRotors:
    """crazyflow's first-principles parameters of one vehicle (module docstring; RPM units).

    Attributes
    ----------
    mass : float
        kg.
    J : (float, float, float)
        Diagonal of the inertia, kg m^2.
    L : float
        Each rotor's distance to the body axes, m.
    thrust_min, thrust_max : float
        crazyflow's per-rotor command limits, N.
    rpm2thrust, rpm2torque : (float, float, float)
        ``T = k0 + k1 w + k2 w^2`` (N), ``Q = c0 + c1 w + c2 w^2`` (N m), ``w`` in RPM.
    rotor_dyn_coef : (float, float, float, float)
        ``[a1, a2, d1, d2]``.
    prop_inertia : float
        One propeller and motor, kg m^2.
    drag : (float, float, float)
        Diagonal of the body-frame drag matrix, N/(m/s) (negative).
    gravity : float
        m/s^2.
    """

    mass: float
    J: tuple[float, float, float]
    L: float
    thrust_min: float
    thrust_max: float
    rpm2thrust: tuple[float, float, float]
    rpm2torque: tuple[float, float, float]
    rotor_dyn_coef: tuple[float, float, float, float]
    prop_inertia: float
    drag: tuple[float, float, float]
    gravity: float = 9.81

    @classmethod
    def from_crazyflow(cls, cf: Mapping[str, Any]) -> CrazyflowRotors:
        """From crazyflow's ``load_params`` of a first-principles model (``thrust_min`` too)."""
        def flat(key: str) -> tuple[float, ...]:
            return tuple(float(x) for x in np.asarray(cf[key], dtype=float).reshape(-1))

        J = np.asarray(cf["J"], dtype=float)
        drag = np.asarray(cf["drag_matrix"], dtype=float)
        return cls(mass=flat("mass")[0], J=(float(J[0, 0]), float(J[1, 1]), float(J[2, 2])), L=flat("L")[0],
                   thrust_min=flat("thrust_min")[0], thrust_max=flat("thrust_max")[0],
                   rpm2thrust=flat("rpm2thrust"), rpm2torque=flat("rpm2torque"),  # type: ignore[arg-type]
                   rotor_dyn_coef=flat("rotor_dyn_coef"), prop_inertia=flat("prop_inertia")[0],  # type: ignore[arg-type]
                   drag=(float(drag[0, 0]), float(drag[1, 1]), float(drag[2, 2])),
                   gravity=-flat("gravity_vec")[2])

    def thrust(self, w: Any) -> Any:
        """``T(w)``, N, of rotor speeds ``w`` (RPM)."""
        k0, k1, k2 = self.rpm2thrust
        return k0 + k1 * w + k2 * w * w

    def torque(self, w: Any) -> Any:
        """``Q(w)``, N m, the yaw torque of rotor speeds ``w`` (RPM)."""
        c0, c1, c2 = self.rpm2torque
        return c0 + c1 * w + c2 * w * w

    def speed(self, thrust: float) -> float:
        """The rotor speed (RPM) of ``thrust`` (N): the larger root of ``T(w) = thrust``."""
        k0, k1, k2 = self.rpm2thrust
        return (-k1 + math.sqrt(k1 * k1 - 4.0 * k2 * (k0 - thrust))) / (2.0 * k2)

    @property
    def hover_thrust(self) -> float:
        """``m g / 4``, N."""
        return self.mass * self.gravity / 4.0

    def fields(self) -> dict[str, float]:
        """refgov's vehicle fields of it (as :func:`refgov.flight.plants.crazyflow_plant.crazyflie_fields`)."""
        hover = self.hover_thrust
        return {"m": self.mass, "J_xx": self.J[0], "J_yy": self.J[1], "J_zz": self.J[2],
                "l": math.sqrt(2.0) * self.L, "T_max": self.thrust_max,
                "rho": self.torque(self.speed(hover)) / hover,
                "d_x": -self.drag[0] / self.mass, "d_y": -self.drag[1] / self.mass}


#: crazyflow 0.4.0's ``cf2x_L250`` (``first_principles``); a test checks it against the installed
#: package.
CF2X_L250 = CrazyflowRotors(
    mass=0.0328, J=(1.68e-05, 1.68e-05, 2.98e-05), L=0.03253,
    thrust_min=0.012817578393224994, thrust_max=0.12,
    rpm2thrust=(0.0, -5.382196214637237e-07, 2.4582929831265485e-10),
    rpm2torque=(0.0, 1.410454111996297e-09, 1.4592584373980652e-12),
    rotor_dyn_coef=(7.355623702172756, 0.0, 0.0, 0.00024443862952110715),
    prop_inertia=3.452e-08, drag=(-0.014953790232821078, -0.014953790232821078, -0.013900090000325344),
    gravity=9.81,
)


def crazyflow_vehicle_mismatch(params: QuadrotorParameters, model: CrazyflowRotors = CF2X_L250) -> list[str]:
    """Where ``params`` is not crazyflow's vehicle: one phrase per differing field (empty if none).

    Parameters
    ----------
    params : QuadrotorParameters
    model : CrazyflowRotors

    Returns
    -------
    list of str
    """
    out = [] if params.layout == "x" else [f"layout {params.layout!r} (crazyflow's is 'x')"]
    for name, want in model.fields().items():
        have = float(getattr(params, name))
        if not math.isclose(have, want, rel_tol=MATCH_RTOL, abs_tol=0.0):
            out.append(f"{name} = {have:.6g} (crazyflow's {want:.6g})")
    return out


def rotor_rate(model: CrazyflowRotors, c: Any, w: Any) -> Any:
    """crazyflow's ``w'`` (RPM/s) at command ``c`` and speed ``w`` (RPM): its first-principles law."""
    a1, a2, d1, d2 = model.rotor_dyn_coef
    c, w = np.asarray(c, dtype=float), np.asarray(w, dtype=float)
    return np.where(c > w, a1 * (c - w) + a2 * (c * c - w * w), d1 * (c - w) + d2 * (c * c - w * w))


def lag_rates(model: CrazyflowRotors, thrust_lo: float, thrust_hi: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """``lam`` = ``a1 + a2 (c + w)`` (up) and ``d1 + d2 (c + w)`` (down) over speeds of thrusts in
    ``[thrust_lo, thrust_hi]``: ``((up_lo, up_hi), (down_lo, down_hi))``, 1/s (exact: affine)."""
    a1, a2, d1, d2 = model.rotor_dyn_coef
    u = (2.0 * model.speed(thrust_lo), 2.0 * model.speed(thrust_hi))
    up = sorted((a1 + a2 * u[0], a1 + a2 * u[1]))
    down = sorted((d1 + d2 * u[0], d1 + d2 * u[1]))
    if up[0] <= 0.0 or down[0] <= 0.0:
        raise ConfigError("crazyflow's rotor law does not converge on that thrust range (a rate <= 0)")
    return (up[0], up[1]), (down[0], down[1])


def nominal_tau(model: CrazyflowRotors, thrust_lo: float, thrust_hi: float) -> float:
    """The thrust lag's ``tau`` that minimises the asymmetry's bound: ``2 / (lam_min + lam_max)``
    over both branches (module docstring), s."""
    (ul, uh), (dl, dh) = lag_rates(model, thrust_lo, thrust_hi)
    return 2.0 / (min(ul, dl) + max(uh, dh))


#: Pieces of ``c + w``'s range and steps of the gap over which :func:`thrust_rate_residual`
#: bounds the two terms together.
PIECES = 64
GAP_STEPS = 16


def thrust_rate_residual(model: CrazyflowRotors, tau: float, thrust_lo: float, thrust_hi: float,
                         gap: Any) -> tuple[np.ndarray, np.ndarray]:
    """Bounds ``[r_lo, r_hi]`` of ``r = T' - (T_c - T) / tau`` per rotor (module docstring).

    ``r = (lam - 1/tau) g - lam k2 (g / s)^2`` with ``g = T_c - T``, ``lam`` and ``s`` affine in
    ``u = c + w``. For each sign of ``g`` it is concave in ``g``, so its least value over ``|g| <=
    G`` is at ``g = 0`` or ``g = +-G``, and its largest at most the first term's at ``+-G``. The
    range of ``u`` is cut into :data:`PIECES` pieces; on each, ``lam`` and ``s`` lie between their
    values at the ends (affine), so ``(lam - 1/tau) G - lam k2 G^2 / s^2`` is at least
    ``(lam_a - 1/tau) G - lam_b k2 G^2 / s_a^2`` (up; ``lam_a <= lam_b``, ``s_a`` the smaller
    secant) and ``-(lam_b - 1/tau) G - lam_b k2 G^2 / s_a^2`` (down). At ``|g| = G`` the speeds
    differ by ``G / s >= G / s_max``, so ``u`` is then at least that far inside its range. Sound for
    every piece count; the pieces only keep the two terms' worst cases at the same speeds.

    Parameters
    ----------
    model : CrazyflowRotors
    tau : float
        The design's thrust lag, s.
    thrust_lo, thrust_hi : float
        The thrusts (commanded and applied) the design keeps, N.
    gap : array_like
        Per rotor, the bound ``G`` of ``|T_c - T|``, N.

    Returns
    -------
    r_lo, r_hi : ndarray
        N/s, ``r_lo <= 0 <= r_hi``.
    """
    G = np.asarray(gap, dtype=float)[..., None]
    inv = 1.0 / float(tau)
    lag_rates(model, thrust_lo, thrust_hi)  # checks that the rates are positive
    a1, a2, d1, d2 = model.rotor_dyn_coef
    _, k1, k2 = model.rpm2thrust
    w_lo, w_hi = model.speed(thrust_lo), model.speed(thrust_hi)
    if k1 + 2.0 * k2 * w_lo <= 0.0:
        raise ConfigError("crazyflow's thrust curve is not increasing over that thrust range")
    frac = np.linspace(0.0, 1.0, PIECES + 1)

    def pieces(u_lo: Any, u_hi: Any) -> tuple[Any, ...]:
        u = u_lo + (u_hi - u_lo) * frac
        ua, ub = u[..., :-1], u[..., 1:]
        up = (a1 + a2 * ua, a1 + a2 * ub)
        dn = (d1 + d2 * ua, d1 + d2 * ub)
        return (k1 + k2 * ua, k1 + k2 * ub, np.minimum(*up), np.maximum(*up), np.minimum(*dn), np.maximum(*dn))

    # At |g| = G the speeds differ by at least G / s_max, which keeps c + w that far inside.
    inset = np.minimum(G / (k1 + 2.0 * k2 * w_hi), w_hi - w_lo)
    s_a, _, up_a, up_b, dn_a, dn_b = pieces(2.0 * w_lo + inset, 2.0 * w_hi - inset)
    up_low = (up_a - inv) * G - up_b * k2 * G * G / (s_a * s_a)
    dn_low = -(dn_b - inv) * G - dn_b * k2 * G * G / (s_a * s_a)
    lo = np.minimum(0.0, np.minimum(up_low, dn_low).min(axis=-1))
    # The largest value: for |g| in [g_j, g_j+1] (GAP_STEPS steps of G) the residual is at most
    # (lam - 1/tau) g_j+1 - lam_a k2 g_j^2 / s_b^2 (up; down with 1/tau - lam), u inset by g_j / s_max.
    hi = np.zeros(np.shape(G)[:-1])
    for j in range(GAP_STEPS):
        g0, g1 = G * j / GAP_STEPS, G * (j + 1) / GAP_STEPS
        step_in = np.minimum(g0 / (k1 + 2.0 * k2 * w_hi), w_hi - w_lo)
        _, s_b, up_a, up_b, dn_a, dn_b = pieces(2.0 * w_lo + step_in, 2.0 * w_hi - step_in)
        quad = k2 * g0 * g0 / (s_b * s_b)
        up = np.where(up_b > inv, (up_b - inv) * g1, (up_b - inv) * g0) - up_a * quad
        dn = np.where(dn_a < inv, (inv - dn_a) * g1, (inv - dn_a) * g0) - dn_a * quad
        hi = np.maximum(hi, np.maximum(up, dn).max(axis=-1))
    return lo, hi


@dataclasses.dataclass(frozen=True)
class CrazyflowRotorTerms:
    """What crazyflow's rotors add to the lagged, sampled tilt design (:func:`rotor_torque_terms`).

    Attributes
    ----------
    residual : (ndarray, ndarray)
        Per rotor ``[r_lo, r_hi]`` of the thrust-rate residual, N/s.
    lag_channel : float
        Its bound on each lag channel (constant, not a sawtooth), rad/s^3.
    collective : float
        What it and the body ``z`` drag add to the collective's error, m/s^2.
    yaw_error : float
        What it, the yaw torque curve and ``H'`` add to the yaw torque's error over ``J_zz``, rad/s^2.
    rate_channel : float
        The gyroscopic pitch and roll torques on each rate channel, rad/s^2.
    tau : float
        The design's thrust lag, s.
    thrust_range : (float, float)
        ``[w_lo, w_hi]``'s thrusts, N.
    """

    residual: tuple[np.ndarray, np.ndarray]
    lag_channel: float
    collective: float
    yaw_error: float
    rate_channel: float
    tau: float
    thrust_range: tuple[float, float]


def _mixed(row: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """``max |row . r|`` over the box ``lo <= r <= hi``."""
    a, b = row * lo, row * hi
    return float(max(np.sum(np.maximum(a, b)), -np.sum(np.minimum(a, b))))


def rotor_torque_terms(params: QuadrotorParameters, model: CrazyflowRotors, tau: float,
                       thrust_range: tuple[float, float], gap: np.ndarray, nz: float, pq: float,
                       speed: float) -> CrazyflowRotorTerms:
    """Bound what crazyflow's rotors add to the design's thrust lag (module docstring).

    The residual ``r`` moves the applied wrench by ``M r`` (``M`` Eq. 32's matrix): the lag states
    ``t'' = (G (q', p') - f) / n_z`` by at most ``|J^-1 (M r)_(1, 2)|_2 / n_z^2``; the collective and
    the yaw torque, whose errors obey ``e' = -e / tau + ...``, by ``tau`` times ``|(M r)_0| / m``
    and ``|(M r)_3| / J_zz``. Each row's bound uses ``r``'s box per rotor.

    Parameters
    ----------
    params : QuadrotorParameters
    model : CrazyflowRotors
    tau : float
        The design's thrust lag, s.
    thrust_range : (float, float)
        The thrusts the design keeps, N.
    gap : ndarray, shape (4,)
        Per rotor the bound of ``|T_c - T|`` at the loop's samples, N.
    nz : float
        The region's least ``n_z``.
    pq : float
        The region's bound of ``|(p, q)|_2``, rad/s.
    speed : float
        The region's bound of ``|v|``, m/s.

    Returns
    -------
    CrazyflowRotorTerms
    """
    lo_T, hi_T = thrust_range
    lo, hi = thrust_rate_residual(model, tau, lo_T, hi_T, gap)
    M = mixing_matrix(params)
    lag_channel = math.hypot(_mixed(M[1], lo, hi) / params.J_xx, _mixed(M[2], lo, hi) / params.J_yy) / (nz * nz)
    collective = tau * _mixed(M[0], lo, hi) / params.m - model.drag[2] / model.mass * speed
    w_lo, w_hi = model.speed(lo_T), model.speed(hi_T)
    # Q - rho T per rotor over [w_lo, w_hi]: a quadratic, so its ends and (if inside) its vertex.
    e = lambda w: model.torque(w) - params.rho * model.thrust(w)  # noqa: E731
    points = [w_lo, w_hi]
    qa = model.rpm2torque[2] - params.rho * model.rpm2thrust[2]
    qb = model.rpm2torque[1] - params.rho * model.rpm2thrust[1]
    if qa != 0.0 and w_lo < -qb / (2.0 * qa) < w_hi:
        points.append(-qb / (2.0 * qa))
    vals = [e(w) for w in points]
    curve = 2.0 * (max(vals) - min(vals))  # two rotors of each spin: (e2 + e4) - (e1 + e3)
    (_, uh), (_, dh) = lag_rates(model, lo_T, hi_T)
    s_lo = model.rpm2thrust[1] + 2.0 * model.rpm2thrust[2] * w_lo
    h_dot = model.prop_inertia * 4.0 * max(uh, dh) * float(np.max(gap)) / s_lo * RPM_TO_RAD_S
    yaw = (tau * _mixed(M[3], lo, hi) + curve + h_dot) / params.J_zz
    H = model.prop_inertia * 2.0 * (w_hi - w_lo) * RPM_TO_RAD_S
    rate = pq * H / min(params.J_xx, params.J_yy) / (nz * nz)
    return CrazyflowRotorTerms(residual=(lo, hi), lag_channel=float(lag_channel), collective=float(collective),
                               yaw_error=float(yaw), rate_channel=float(rate), tau=float(tau),
                               thrust_range=(float(lo_T), float(hi_T)))


#: The design's choices for crazyflow's rotors: the lowest rotor thrust its rows keep (a share of
#: the hover thrust; the spin-down rate ``d2 (c + w)`` falls with the speed, and the residual with
#: the range of rates) and the lag rows' share of the torque bound (the command gap grows with it).
THRUST_FLOOR = 0.4
LAG_SPREAD = 0.05


def design_terms(params: QuadrotorParameters, region: Any, tau: float, floor: float, gap: tuple[float, float],
                 rho: tuple[float, float], errors: Any, yaw_error: float, collective_error: float,
                 model: CrazyflowRotors = CF2X_L250) -> CrazyflowRotorTerms:
    """:func:`rotor_torque_terms` at a design's region and assumed errors (the tilt design's fixed
    point, :mod:`refgov.quadrotor.robust_tilt`): the command gap of
    :func:`refgov.quadrotor.motor_lag.command_gap`, thrusts in ``[floor, T_max]``.

    Parameters
    ----------
    params : QuadrotorParameters
    region : refgov.quadrotor.mismatch.MismatchRegion
    tau : float
        The design's thrust lag (the vehicle's ``tau_m``), s.
    floor : float
        The lowest thrust the design's rows keep, N.
    gap, rho : (float, float)
        ``|u - a|`` at the samples and the held-torque jerk per axis.
    errors : refgov.quadrotor.motor_lag.LagErrors
    yaw_error, collective_error : float
        The assumed yaw torque error over ``J_zz`` (rad/s^2) and collective error (m/s^2).
    model : CrazyflowRotors

    Returns
    -------
    CrazyflowRotorTerms
    """
    from refgov.quadrotor.motor_lag import command_gap

    G = command_gap(params, tau, gap, rho, errors, yaw_error, collective_error)
    nz = math.cos(region.theta) * math.cos(region.phi)
    speed = math.sqrt(region.vx ** 2 + region.vy ** 2 + region.vz ** 2)
    return rotor_torque_terms(params, model, tau, (float(floor), params.T_max), G, nz,
                              region.rate * math.sqrt(2.0), speed)
