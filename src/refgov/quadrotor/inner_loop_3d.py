"""The rigid-body inner loop that realises the 3-D design model (docs/design-3d.md section 6).

The 3-D design (:mod:`refgov.quadrotor.design_3d`) is the linear closed loop ``s' = F s + G v``
over ``s = [x, y, v_x, theta, q, v_y, phi, p, z, v_z, w, w']``, ``v = [v_lon, v_lat, v_zr]``
(:func:`~refgov.quadrotor.design_3d.plant_closed_loop_3d`), whose ``theta = mu_x / g`` and
``phi = -mu_y / g`` are chains in the thrust acceleration ``mu``, and whose ``w = a_z / g`` and
``w'`` are the vertical channel's autopilot states. This module is the law that makes a rigid
body (ZYX Euler angles, body rates, ``v' = c n - g e3 - K v``, ``J Omega' = -Omega x J Omega +
tau - A R^T v - B Omega``, ``n = R e3``, ``K = R D R^T``) follow that model.

**Coordinates.** With ``t = n_h / n_z`` (the tangents of the tilt,
:func:`refgov.quadrotor.tilt_loop.tilt_coordinates`) and the controller states ``w, w'``:

    theta = (1 + w) t_x,   q = theta' = w' t_x + (1 + w) t_x'
    phi = -(1 + w) t_y,    p = phi'   = -(w' t_y + (1 + w) t_y')

(:func:`chain_state`). The altitude, the velocities and the positions are the rigid body's.

**The law** (:class:`InnerLoop3D`), every term exact:

- ``w, w'`` are integrated by the design's own row, ``w'' = -K_z . [v_z, w, w'] + k_zr v_zr``
  (:func:`~refgov.quadrotor.design_3d.vertical_loop_gains`).
- The collective ``c = (g (1 + w) + (K v)_z) / n_z`` makes ``v_z' = g w`` (the model's row).
- The chains: the model asks ``theta'' = u_lon``, ``phi'' = u_lat`` (rows 4 and 7 of ``F s + G
  v``). Differentiating ``theta = (1 + w) t_x`` twice, ``theta'' = w'' t_x + 2 w' t_x' + (1 + w)
  t_x''``, so the law asks ``t_x'' = (u_lon - w'' t_x - 2 w' t_x') / (1 + w)`` and ``t_y'' =
  -(u_lat + w'' t_y + 2 w' t_y') / (1 + w)``. From ``n_z t = n_h``, ``n' = R (q, -p, 0)`` and
  ``n'' = R (q', -p', 0) + R (Omega x (q, -p, 0))``: ``n_z t'' = G (q', p') + P R (Omega x (q,
  -p, 0)) - 2 n_z' t'``, ``P = [I_2, -t]``, ``G = P [R e1, -R e2]``, a 2x2 system for the body
  angular accelerations (invertible for ``|theta|, |phi| < 90 deg``), the same as
  :mod:`refgov.quadrotor.tilt_loop`'s. Then ``tau = J Omega' + Omega x J Omega + A R^T v + B
  Omega``.
- The yaw (``yaw = "hold"``, the default) holds the Euler yaw, ``psi'' = -k_psi psi - k_r psi'``
  (``psi' = (q sin(phi) + r cos(phi)) / cos(theta)`` differentiated once more gives ``r'``), so
  that the body's pitch and roll are the thrust axis's at zero yaw, the angles the design's rows
  bound; ``r'`` is held within :data:`YAW_ACCEL_MAX` (the yaw torque is the rotors' thrust too).
  With ``yaw = "rate"`` it is the tilt loop's linear law on the body rate, ``r' = -k_psi psi -
  k_r r`` (:data:`refgov.quadrotor.tilt_loop.TILT_YAW_GAINS`, no clip): the yaw the Euler
  kinematics let through is then bounded by the loop's L1 gains
  (:func:`refgov.quadrotor.mismatch.yaw_altitude_bounds`), which the rigid-body robust design
  needs (:mod:`refgov.quadrotor.mismatch_3d`; the clip of ``"hold"`` has no such bound).

So ``theta, q, phi, p, z, v_z, w, w'`` obey the model's rows exactly (to the integrator), the
first-order division by ``1 + w`` of docs/design-3d.md section 6 made exact. **What is not
exact** is the horizontal translation: ``v_x' = g theta - d_x v_x + delta_x`` with

    delta = (K v)_z t - (K v)_h + diag(d_x, d_y) v_h

(:func:`translation_residual`): the rotor drag rotated by the attitude and yaw, and its vertical
part times the tilt (second order in the tilt times the speed; 0 without drag). The collective
differs from the model's ``m |mu|`` by ``m (K v)_z / n_z`` (the vertical drag the model leaves
out), and the torques are those that turn the thrust axis (about ``J u / (1 + w)`` to first
order), not the model's ``J u`` (docs/design-3d.md section 5). They are bounded, for the
``yaw = "rate"`` law, by :mod:`refgov.quadrotor.mismatch_3d`, and the rigid-body robust design
(:mod:`refgov.quadrotor.robust_rigid_3d`) takes them as its disturbance; with the nominal design
they are what the violations on the rigid body measure.

**Why the drag stays in the translation.** Chain coordinates that carry it (``theta = (1 + w)
t_x + delta_x / g``) make every row exact, the translation too, but move the mismatch into the
angles: the rows then bound ``t_x + delta_x / (g (1 + w))``, not the tilt. Measured on the
default vehicle, governed, that gave 388 violating samples on the ``dive`` (worst 7.5 deg past
the pitch limit) against these coordinates' numbers in docs/design-3d.md section 6: an error in
the state is seen and corrected by the governor at the next sample, an error in the output map
never is.
Rotor saturation (the clip to ``[0, T_max]``), ``1 + w`` below :data:`MIN_COLLECTIVE_SHARE`
(the divisor held there) and a tilt past :data:`TILT_CEILING` (60 deg, a wall the law puts on
``|t|``) are outside the model too. Measured, the governed helix and dive reach none of them
(``1 + w`` at least 0.74 and 0.49, tilt at most 33 deg, no rotor clipped); the level climb
reaches ``1 + w = 0.19``, where there is no tilt to steer and the held divisor changes nothing.
"""

from __future__ import annotations

import math

import numpy as np

from refgov.base.errors import ConfigError
from refgov.quadrotor.design_3d import N3, plant_closed_loop_3d, vertical_loop_gains
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.tilt_loop import TILT_YAW_GAINS, rotation_zyx, tilt_coordinates

__all__ = [
    "InnerLoop3D",
    "MIN_COLLECTIVE_SHARE",
    "TILT_CEILING",
    "YAW_ACCEL_MAX",
    "YAW_GAINS_3D",
    "YAW_LAWS",
    "chain_acceleration",
    "chain_state",
    "native_from_chain",
    "translation_residual",
]

#: The smallest ``1 + w`` the chain law divides by: below it (a descent accelerating at more than
#: 0.8 g) the tilt a horizontal acceleration needs grows as ``1 / (1 + w)`` and the law holds the
#: divisor there (inexact: outside the model; module docstring for what the flights reach).
MIN_COLLECTIVE_SHARE: float = 0.2
#: The tilt the loop keeps the body under, rad: a wall on ``|t|`` at ``tan`` of it (what an
#: autopilot's tilt limit does; PX4's ``MPC_TILTMAX_AIR`` is 45 deg). Past every envelope limit,
#: it acts only on a flight already outside the envelope (an ungoverned dive whose ``1 + w`` nears
#: 0 asks ``t = theta / (1 + w)`` to tip the body over).
TILT_CEILING: float = math.radians(60.0)
#: The wall's stiffness and damping, 1/s^2 and 1/s (a double pole at -20 rad/s).
_WALL_GAINS: tuple[float, float] = (400.0, 40.0)
#: Yaw-loop gains ``(k_psi, k_r)`` on the Euler yaw (1/s^2, 1/s): a double pole at -4 rad/s.
YAW_GAINS_3D: tuple[float, float] = (16.0, 8.0)
#: The largest body yaw acceleration the yaw law asks for, rad/s^2 (J_zz r' = 9e-3 N m, 0.56 N of
#: rotor imbalance on the default vehicle: holding the Euler yaw through a violent attitude
#: change would otherwise take the rotors' thrust).
YAW_ACCEL_MAX: float = 2.0
#: The yaw laws (module docstring): hold the Euler yaw (clipped), or the tilt loop's rate law.
YAW_LAWS: tuple[str, ...] = ("hold", "rate")
#: Positions in the native state ``[x, y, z, v_x, v_y, v_z, phi, theta, psi, p, q, r]``.
_Z, _VX, _VY, _VZ, _PHI, _THETA, _PSI, _P, _Q, _R = 2, 3, 4, 5, 6, 7, 8, 9, 10, 11


def chain_state(X: np.ndarray, zeta: np.ndarray) -> np.ndarray:
    """The 3-D design's plant state ``s`` (12,) at native state ``X`` (12,) and controller
    states ``zeta = (w, w')`` (module docstring's coordinates)."""
    t, t_dot, *_ = tilt_coordinates(X)
    w, wd = float(zeta[0]), float(zeta[1])
    one = 1.0 + w
    return np.array([X[0], X[1], X[_VX], one * t[0], wd * t[0] + one * t_dot[0], X[_VY],
                     -one * t[1], -(wd * t[1] + one * t_dot[1]), X[_Z], X[_VZ], w, wd], dtype=float)


def native_from_chain(s: np.ndarray, psi: float = 0.0, r: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`chain_state` at yaw ``psi`` and yaw rate ``r``: ``(X (12,), zeta (2,))``.

    Raises
    ------
    ConfigError
        If ``s`` is not 12 numbers, or ``1 + w <= 0`` (no thrust axis: the chain coordinates
        say nothing of the attitude).
    """
    s = np.asarray(s, dtype=float)
    if s.shape != (N3,):
        raise ConfigError(f"a 3-D design state has 12 entries, got shape {s.shape}")
    w, wd = float(s[10]), float(s[11])
    one = 1.0 + w
    if not one > 0.0:
        raise ConfigError(f"the 3-D design state has 1 + w = {one:g} <= 0: no thrust axis to start from")
    t = np.array([s[3], -s[6]]) / one
    t_dot = (np.array([s[4], -s[7]]) - wd * t) / one
    # n = (t, 1) / |(t, 1)| and its rate; n = R e3 fixes pitch and roll at the given yaw.
    ext = np.array([t[0], t[1], 1.0])
    norm = float(np.linalg.norm(ext))
    n = ext / norm
    e_dot = np.array([t_dot[0], t_dot[1], 0.0])
    n_dot = (e_dot - n * float(n @ e_dot)) / norm
    c, sn = math.cos(psi), math.sin(psi)
    b = np.array([c * n[0] + sn * n[1], -sn * n[0] + c * n[1], n[2]])  # Rz(psi)^T n = Ry Rx e3
    phi = math.asin(max(-1.0, min(1.0, -b[1])))
    theta = math.atan2(b[0], b[2])
    body = rotation_zyx(phi, theta, psi).T @ n_dot  # (q, -p, 0)
    X = np.array([s[0], s[1], s[8], s[2], s[5], s[9], phi, theta, psi, -body[1], body[0], r], dtype=float)
    return X, np.array([w, wd])


def translation_residual(params: QuadrotorParameters, X: np.ndarray) -> np.ndarray:
    """``delta = (K v)_z t - (K v)_h + diag(d_x, d_y) v_h`` (2,), m/s^2: the rigid body's
    horizontal acceleration under :class:`InnerLoop3D` minus the model's ``g [theta, -phi] -
    diag(d_x, d_y) v_h`` (module docstring)."""
    t, _, _, _, R = tilt_coordinates(X)
    v = np.asarray(X[[_VX, _VY, _VZ]], dtype=float)
    Kv = R @ (np.array([params.d_x, params.d_y, 0.0]) * (R.T @ v))
    return Kv[2] * t - Kv[:2] + np.array([params.d_x, params.d_y]) * v[:2]


def _body_drag_torque(params: QuadrotorParameters, X: np.ndarray, R: np.ndarray) -> np.ndarray:
    """``A R^T v + B Omega`` (3,), N m: the aerodynamic torques of the rigid body (still air)."""
    v = np.asarray(X[[_VX, _VY, _VZ]], dtype=float)
    omega = np.asarray(X[[_P, _Q, _R]], dtype=float)
    return np.asarray(params.A, dtype=float) @ (R.T @ v) + np.asarray(params.B, dtype=float) @ omega


def _gyroscopic(params: QuadrotorParameters, X: np.ndarray) -> np.ndarray:
    """``Omega x J Omega`` (3,), N m (J diagonal)."""
    p = params
    pr, q, r = float(X[_P]), float(X[_Q]), float(X[_R])
    return np.array([q * r * (p.J_zz - p.J_yy), r * pr * (p.J_xx - p.J_zz), pr * q * (p.J_yy - p.J_xx)])


def _tilt_system(X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """``(t, t', G, c0, n_z)`` with ``n_z t'' = G (q', p') + c0`` (module docstring)."""
    pr, q, r = float(X[_P]), float(X[_Q]), float(X[_R])
    t, t_dot, n, n_dot, R = tilt_coordinates(X)
    P = np.array([[1.0, 0.0, -t[0]], [0.0, 1.0, -t[1]]])
    G = P @ np.column_stack([R[:, 0], -R[:, 1]])
    c0 = P @ (R @ np.array([r * pr, r * q, -(pr * pr + q * q)])) - 2.0 * n_dot[2] * t_dot
    return t, t_dot, G, c0, float(n[2])


def _yaw_acceleration(X: np.ndarray) -> tuple[np.ndarray, float, float]:
    """``psi'' = row . Omega' + free`` and ``psi'`` at native state ``X`` (12,) (ZYX Euler
    kinematics: ``psi' = (q sin(phi) + r cos(phi)) / cos(theta)``, differentiated once more)."""
    phi, theta = float(X[_PHI]), float(X[_THETA])
    pr, q, r = float(X[_P]), float(X[_Q]), float(X[_R])
    sf, cf, ct, tt = math.sin(phi), math.cos(phi), math.cos(theta), math.tan(theta)
    psi_dot = (q * sf + r * cf) / ct
    phi_dot = pr + (q * sf + r * cf) * tt
    theta_dot = q * cf - r * sf
    free = (q * cf - r * sf) * phi_dot / ct + psi_dot * tt * theta_dot
    return np.array([0.0, sf / ct, cf / ct]), free, psi_dot


def chain_acceleration(params: QuadrotorParameters, X: np.ndarray, zeta: np.ndarray, w_ddot: float,
                       torques: np.ndarray) -> np.ndarray:
    """``(theta'', phi'')`` (2,) of :func:`chain_state` that body torques ``torques`` (3,) give
    at native state ``X`` (12,), controller states ``zeta`` and ``w'' = w_ddot`` on the rigid
    body in still air (Euler's equation with the aerodynamic torques, then the module
    docstring's ``theta'' = w'' t_x + 2 w' t_x' + (1 + w) t_x''``)."""
    R = rotation_zyx(float(X[_PHI]), float(X[_THETA]), float(X[_PSI]))
    J = np.array([params.J_xx, params.J_yy, params.J_zz])
    omega_dot = (np.asarray(torques, dtype=float) - _gyroscopic(params, X) - _body_drag_torque(params, X, R)) / J
    t, t_dot, G, c0, n_z = _tilt_system(X)
    t_ddot = (G @ np.array([omega_dot[1], omega_dot[0]]) + c0) / n_z
    w, wd = float(zeta[0]), float(zeta[1])
    one = 1.0 + w
    return np.array([w_ddot * t[0] + 2.0 * wd * t_dot[0] + one * t_ddot[0],
                     -(w_ddot * t[1] + 2.0 * wd * t_dot[1] + one * t_ddot[1])])


def _tilt_wall(t: np.ndarray, t_dot: np.ndarray, t_ddot: np.ndarray) -> np.ndarray:
    """``t''`` with its outward part capped past :data:`TILT_CEILING`: beyond ``|t| = tan(ceiling)``
    the outward acceleration is at most ``-k (|t| - tan(ceiling)) - d (t' . t/|t|)``."""
    size = float(np.hypot(t[0], t[1]))
    excess = size - math.tan(TILT_CEILING)
    if excess <= 0.0:
        return t_ddot
    out = t / size
    k, d = _WALL_GAINS
    along = float(out @ t_ddot)
    capped = min(along, -k * excess - d * float(out @ t_dot))
    return t_ddot + (capped - along) * out


class InnerLoop3D:
    """The law of the module docstring: the collective and body torques that make a rigid body
    follow the 3-D design model, and the rates of its controller states ``w, w'``.

    Parameters
    ----------
    params : QuadrotorParameters
    k_psi, k_r : float, optional
        Yaw-loop gains, 1/s^2 and 1/s (default :data:`YAW_GAINS_3D` for ``"hold"``,
        :data:`refgov.quadrotor.tilt_loop.TILT_YAW_GAINS` for ``"rate"``).
    yaw : {"hold", "rate"}
        The yaw law (module docstring).

    Raises
    ------
    ConfigError
        For a vehicle with a motor lag (``tau_m``): the 3-D design has no lag states, and a
        lagged torque breaks the exact chain; an unknown ``yaw``.
    """

    def __init__(self, params: QuadrotorParameters, k_psi: float | None = None,
                 k_r: float | None = None, yaw: str = "hold") -> None:
        if params.tau_m is not None:
            raise ConfigError("The 3-D inner loop has no motor-lag states: fly the 3-D design on a "
                              "vehicle without tau_m (the lagged design is planar).")
        if yaw not in YAW_LAWS:
            raise ConfigError(f"the 3-D inner loop's yaw law must be one of {', '.join(YAW_LAWS)}, got {yaw!r}")
        self.params = params
        self.yaw = yaw
        gains = YAW_GAINS_3D if yaw == "hold" else TILT_YAW_GAINS
        self.k_psi = float(gains[0] if k_psi is None else k_psi)
        self.k_r = float(gains[1] if k_r is None else k_r)
        self._F, self._G = plant_closed_loop_3d(params)
        self._J = np.array([params.J_xx, params.J_yy, params.J_zz])
        self._vertical = vertical_loop_gains(params)

    def model_rates(self, s: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``F s + G v`` (12,): the 3-D design model's derivative at ``s`` (12,), ``v`` (3,)."""
        return self._F @ s + self._G @ np.asarray(v, dtype=float)

    def zeta_rate(self, X: np.ndarray, zeta: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``(w', w'')`` (2,): the vertical loop's row at the measured ``v_z``."""
        K_z, k_zr = self._vertical
        w, wd = float(zeta[0]), float(zeta[1])
        return np.array([wd, k_zr * float(v[2]) - K_z[0] * float(X[_VZ]) - K_z[1] * w - K_z[2] * wd])

    def wrench(self, X: np.ndarray, zeta: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``[m c, tau_1, tau_2, tau_3]`` (N, N m) at native state ``X`` (12,), controller
        states ``zeta`` (2,) and reference ``v = [v_lon, v_lat, v_zr]`` (3,)."""
        p = self.params
        X = np.asarray(X, dtype=float)
        w, wd = float(zeta[0]), float(zeta[1])
        rates = self.model_rates(chain_state(X, zeta), v)
        u_lon, u_lat, w_ddot = rates[4], rates[7], rates[11]
        t, t_dot, G, c0, n_z = _tilt_system(X)
        one = max(1.0 + w, MIN_COLLECTIVE_SHARE)
        t_ddot = np.array([(u_lon - w_ddot * t[0] - 2.0 * wd * t_dot[0]) / one,
                           -(u_lat + w_ddot * t[1] + 2.0 * wd * t_dot[1]) / one])
        t_ddot = _tilt_wall(t, t_dot, t_ddot)
        q_dot, p_dot = np.linalg.solve(G, n_z * t_ddot - c0)
        if self.yaw == "rate":  # the tilt loop's law on the body rate (no clip)
            r_dot = -self.k_psi * float(X[_PSI]) - self.k_r * float(X[_R])
        else:  # psi'' = row . Omega' + free; row[0] = 0, so r' follows from q'
            row, free, psi_dot = _yaw_acceleration(X)
            want = -self.k_psi * float(X[_PSI]) - self.k_r * psi_dot - free - row[1] * q_dot
            r_dot = min(max(want / row[2], -YAW_ACCEL_MAX), YAW_ACCEL_MAX)
        R = rotation_zyx(float(X[_PHI]), float(X[_THETA]), float(X[_PSI]))
        tau = self._J * np.array([p_dot, q_dot, r_dot]) + _gyroscopic(p, X) + _body_drag_torque(p, X, R)
        v_w = np.asarray(X[[_VX, _VY, _VZ]], dtype=float)
        drag_z = float(R[2] @ (np.array([p.d_x, p.d_y, 0.0]) * (R.T @ v_w)))
        c = (p.g * (1.0 + w) + drag_z) / max(R[2, 2], 1e-3)
        return np.array([p.m * c, tau[0], tau[1], tau[2]])
