"""Full nonlinear rigid-body quadrotor with the paper's controller in the loop (docs/design.md section 8).

The design model (Eqs. 2-9) linearises the rotation, holds altitude and yaw by assumption and
takes the collective thrust from Eq. (10). This plant drops those assumptions:

- attitude as ZYX Euler angles ``(phi, theta, psi)`` with the exact rotation matrix
  ``R = Rz(psi) Ry(theta) Rx(phi)`` (Eq. 1 is its small-angle form) and the exact Euler-rate
  kinematics ``[phi', theta', psi'] = W(phi, theta) Omega``;
- translation ``v' = -g e3 + c R e3 - R D R^T v`` with ``D = diag(d_x, d_y, 0)`` (the paper's
  model of Sec. II-A with C = 0);
- rotation ``J Omega' = -Omega x J Omega + tau - A R^T v - B Omega`` (tau_G = 0);
- each rotor thrust saturated at ``[0, T_max]`` after the mixing of Eq. (33): the commanded
  wrench is inverted to rotor thrusts, clipped, and the applied wrench recomputed (Eq. 32);
- altitude and yaw held by their own loops (below);
- with a motor time constant ``tau_m`` (a vehicle parameter, None by default), each applied
  rotor thrust lags the clipped command, ``T' = (T_c - T) / tau_m`` (four more states, started
  at hover): identical lags commute with the mixer, so the applied wrench lags the commanded one.

The inner loop (the paper's torques, Eqs. 11, 19, 29, and the altitude/yaw loops) sees the state
an autopilot measures, mapped to the design convention: ZYX Euler pitch and roll, body rates
``q`` and ``p``, world-frame velocities. It runs either *continuously* inside the ODE (the design
model's own assumption; default) or *sampled* at ``inner_rate_hz`` with its outputs held (as on a
real autopilot, e.g. 1 kHz). The governor always runs every ``Ts`` on the sampled state.

Altitude loop (``thrust_law``):

- ``"tilt-compensated"`` (default, what an autopilot does): the exact counterpart of Eq. (10),
  ``c = (g + (R D R^T v)_z + a_z) / (R_33)`` with ``a_z = k_z (z_ref - z) - k_vz v_z``: it
  cancels the vertical drag and the tilt exactly, so ``v_z' = a_z``.
- ``"eq10"``: the paper's ``c = g - d_x theta v_x + d_y phi v_y`` (Eq. 10) plus ``a_z``.

A 3-D reference's altitude (:meth:`NonlinearPlant.hold_vertical`, every ``Ts``) enters the
altitude loop with its feedforward, the paper's style: ``a_z = a_zc + k_z (z_c - z) + k_vz (v_zc -
v_z)``; with the tilt-compensated law ``v_z' = a_z`` exactly, so the altitude error obeys
``e'' + k_vz e' + k_z e = 0`` between the held samples. Without one, ``z_c = z_ref`` and
``v_zc = a_zc = 0``.

Yaw loop: ``tau_3 = (Eq. 10's tau_3) + J_zz (-k_psi psi - k_r r)``.

Attitude loop (``inner_loop``): ``"paper"`` (default) as above; ``"tilt"``, the
heading-independent loop of :mod:`refgov.quadrotor.tilt_loop` (exact in the tilt coordinates,
which the governor then sees), the one the robust design at 25 deg is derived for.

Rates (``rate_feedback``): the paper's ``p, q`` are body rates (default, a gyro) or the Euler
rates ``phi' , theta'``; they differ by ``q sin(phi) tan(theta)`` at combined roll and pitch.

Default gains: ``k_z = 9 1/s^2``, ``k_vz = 6 1/s`` (double pole at -3 rad/s),
``k_psi = 16 1/s^2``, ``k_r = 8 1/s`` (double pole at -4 rad/s).

Native state (12,): ``[x, y, z, v_x, v_y, v_z, phi, theta, psi, p, q, r]`` (world position and
velocity, ZYX Euler angles, body rates).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from refgov.base.errors import ConfigError, RefgovError
from refgov.base.options import InnerLoopLaw, RateFeedback, ThrustLaw, choose, values
from refgov.flight.plants.base import FlightRecord, PlantInterval, record_from_intervals
from refgov.quadrotor.control import wrench_polynomial
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import mixing_matrix
from refgov.quadrotor.tilt_loop import TILT_YAW_GAINS, TiltLaw, tilt_acceleration, tilt_design_state

__all__ = ["NonlinearPlant", "THRUST_LAWS", "euler_rotation", "native_to_engine", "engine_to_native"]

THRUST_LAWS: tuple[str, ...] = values(ThrustLaw)
#: What the inner loop feeds back as ``p, q``: the body rates (a gyro, default) or the Euler rates.
RATE_FEEDBACKS: tuple[str, ...] = values(RateFeedback)


def _rotation_zyx(phi: float, theta: float, psi: float) -> tuple[tuple[float, float, float], ...]:
    """Body-to-inertial rotation ``R = Rz(psi) Ry(theta) Rx(phi)`` as nested tuples (hot path)."""
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    sp, cp = math.sin(psi), math.cos(psi)
    return ((cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf),
            (sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf),
            (-st, ct * sf, ct * cf))


def euler_rotation(phi: float, theta: float, psi: float) -> np.ndarray:
    """``R = Rz(psi) Ry(theta) Rx(phi)`` (body to world, ZYX Euler angles in rad), shape (3, 3).

    Its small-angle form with ``psi = 0`` is Eq. (1).
    """
    return np.array(_rotation_zyx(phi, theta, psi))


def native_to_engine(X: np.ndarray) -> np.ndarray:
    """Native state(s) ``(..., 12)`` to the engine's ``[x, y, v_x, theta, q, v_y, phi, p]`` ``(..., 8)``."""
    X = np.asarray(X, dtype=float)
    return X[..., [0, 1, 3, 7, 10, 4, 6, 9]]


def engine_to_native(s: np.ndarray, z: float = 0.0) -> np.ndarray:
    """Engine state ``s`` (8,) to a native state (12,) at altitude ``z`` (m), ``v_z = psi = r = 0``."""
    s = np.asarray(s, dtype=float)
    X = np.zeros(12)
    X[[0, 1, 3, 7, 10, 4, 6, 9]] = s
    X[2] = z
    return X


def _positive(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ConfigError(f"'{name}' must be a number, got {value!r}.")
    out = float(value)
    if not (math.isfinite(out) and out > 0.0):
        raise ConfigError(f"'{name}' must be positive and finite, got {value!r}.")
    return out


class InnerLoop:
    """The vehicle's inner loop: the paper's torques plus the altitude and yaw loops.

    Shared by :class:`NonlinearPlant` and the RotorPy plant, so that both fly the same
    controller. Parameters as in :class:`NonlinearPlant` (module docstring for the laws and gains).
    """

    def __init__(
        self,
        params: QuadrotorParameters,
        *,
        thrust_law: str = "tilt-compensated",
        z_ref: float = 0.0,
        k_z: float = 9.0,
        k_vz: float = 6.0,
        k_psi: float | None = None,
        k_r: float | None = None,
        rate_feedback: str = "body",
        inner_loop: str = "paper",
    ) -> None:
        self.params = params
        self.law = choose(InnerLoopLaw, inner_loop, "inner_loop").value
        self.thrust_law = choose(ThrustLaw, thrust_law, "thrust_law").value
        self.z_ref = float(z_ref)
        self.vz_ref, self.az_ref = 0.0, 0.0  # a 3-D reference's feedforward (hold_vertical)
        self.k_z, self.k_vz = _positive("k_z", k_z), _positive("k_vz", k_vz)
        yaw = TILT_YAW_GAINS if self.law == "tilt" else (16.0, 8.0)
        self.k_psi = _positive("k_psi", yaw[0] if k_psi is None else k_psi)
        self.k_r = _positive("k_r", yaw[1] if k_r is None else k_r)
        self.rate_feedback = choose(RateFeedback, rate_feedback, "rate_feedback").value
        if self.law == "tilt" and (self.thrust_law != "tilt-compensated" or self.rate_feedback != "body"):
            raise ConfigError("inner_loop = 'tilt' has its own collective and rates: it takes "
                              "thrust_law = 'tilt-compensated' and rate_feedback = 'body' only.")
        # The commanded wrench, Eqs. (10), (11), (19), (29): the controller's one polynomial.
        self._wrench = np.ascontiguousarray(wrench_polynomial(params).coefficients)
        self._tilt = TiltLaw(params, self.k_psi, self.k_r, params.tau_m) if self.law == "tilt" else None

    def hold_vertical(self, z_c: float, v_zc: float, a_zc: float) -> None:
        """Follow the altitude ``z_c`` (m) with the feedforward ``v_zc`` (m/s), ``a_zc`` (m/s^2) until the next call."""
        self.z_ref, self.vz_ref, self.az_ref = float(z_c), float(v_zc), float(a_zc)

    def altitude_command(self, z: float, vz: float) -> float:
        """The altitude loop's ``a_z = a_zc + k_z (z_c - z) + k_vz (v_zc - v_z)``, m/s^2."""
        return self.az_ref + self.k_z * (self.z_ref - z) + self.k_vz * (self.vz_ref - vz)

    def wrench(self, X: np.ndarray, v: np.ndarray, applied: np.ndarray | None = None) -> np.ndarray:
        """``[m c, tau1, tau2, tau3]`` the inner loop commands at native state ``X`` (12,), N and N m.

        Torques from Eqs. (11), (19), (29) and (10) on the measured state (Euler pitch/roll, body
        rates), plus the yaw loop; ``m c`` from the altitude loop (``thrust_law``). With
        ``inner_loop = "tilt"``: :class:`refgov.quadrotor.tilt_loop.TiltLaw` (with the vehicle's
        ``tau_m``, it takes the ``applied`` wrench and compensates the lag states' drift).
        """
        p = self.params
        x, y, z, vx, vy, vz, phi, theta, psi, pr, q, r = (float(a) for a in X)
        if self._tilt is not None:
            return self._tilt.wrench(X, v, self.altitude_command(z, vz), applied)
        if self.rate_feedback == "euler":
            # Feed back the Euler rates phi', theta' (exact kinematics) instead of the gyro's p, q.
            sf_, cf_ = math.sin(phi), math.cos(phi)
            pr, q = pr + (q * sf_ + r * cf_) * math.tan(theta), q * cf_ - r * sf_
        v_lon, v_lat = float(v[0]), float(v[1])
        # The monomials of refgov.quadrotor.model.MONOMIALS at the measured design state.
        W = self._wrench @ np.array(
            (1.0, vx, theta, q, v_lon, vy, phi, pr, v_lat, theta * vx, phi * vy)
        )
        tau1, tau2 = W[1], W[2]
        # Eq. (10)'s tau_3 plus the yaw loop.
        tau3 = W[3] + p.J_zz * (-self.k_psi * psi - self.k_r * r)
        a_z = self.altitude_command(z, vz)
        if self.thrust_law == "eq10":
            c = W[0] / p.m + a_z  # Eq. (10) + altitude loop
        else:
            # Body-frame velocity R^T v, then the vertical component of R D R^T v.
            R = _rotation_zyx(phi, theta, psi)
            vb0 = R[0][0] * vx + R[1][0] * vy + R[2][0] * vz
            vb1 = R[0][1] * vx + R[1][1] * vy + R[2][1] * vz
            drag_z = R[2][0] * p.d_x * vb0 + R[2][1] * p.d_y * vb1
            c = (p.g + drag_z + a_z) / max(R[2][2], 1e-3)
        return np.array([p.m * c, tau1, tau2, tau3])



class NonlinearPlant:
    """The full nonlinear quadrotor flown by the paper's controller (module docstring).

    Parameters
    ----------
    params : QuadrotorParameters
    thrust_law : {"tilt-compensated", "eq10"}
        Altitude loop, see the module docstring.
    inner_rate_hz : float or None
        None (default): the inner loop runs continuously inside the ODE. A rate (Hz) such that
        ``Ts * inner_rate_hz`` is an integer: the inner loop is sampled at that rate and its
        rotor thrusts held between its samples.
    z_ref : float
        Altitude set-point, m (the start altitude).
    k_z, k_vz : float
        Altitude-loop gains, 1/s^2 and 1/s.
    k_psi, k_r : float, optional
        Yaw-loop gains, 1/s^2 and 1/s (default 16 and 8; 64 and 16 with ``inner_loop = "tilt"``).
    rate_feedback : {"body", "euler"}
        What the paper's torques see as ``p, q``: the body rates (default, what a gyro measures)
        or the exact Euler rates ``phi', theta'`` (Eq. 6-7 read literally).
    inner_loop : {"paper", "tilt"}
        The attitude loop: the paper's (default) or the heading-independent tilt loop of
        :mod:`refgov.quadrotor.tilt_loop`. With ``"tilt"`` the governor sees the tilt
        coordinates (:meth:`design_state`), while the recorded states and the envelope stay in
        Euler angles and body rates.
    rtol, atol : float
        Tolerances of :func:`scipy.integrate.solve_ivp`. (The motor lag is the vehicle's
        ``params.tau_m``: module docstring.)
    method : str
        Integrator of :func:`scipy.integrate.solve_ivp` (with dense output).
    wind : refgov.flight.wind.Wind, optional
        Horizontal wind ``w(t)``: the drag and the aerodynamic torques act on the air-relative
        velocity ``v - w`` (evaluated continuously, at every step of the integrator). The inner
        loop does not know the wind: it flies on what it measures (ground velocity, attitude,
        rates), and its altitude loop rejects the vertical drag the wind causes.

    Attributes
    ----------
    name : str
        ``"nonlinear"``.
    last_interval : PlantInterval or None
        Commanded (pre-saturation) and applied rotor thrusts at the interval start, the native
        state there, and the dense output over the interval.
    """

    name = "nonlinear"

    def __init__(
        self,
        params: QuadrotorParameters,
        *,
        thrust_law: str = "tilt-compensated",
        inner_rate_hz: float | None = None,
        z_ref: float = 0.0,
        k_z: float = 9.0,
        k_vz: float = 6.0,
        k_psi: float | None = None,
        k_r: float | None = None,
        rate_feedback: str = "body",
        inner_loop: str = "paper",
        rtol: float = 1e-8,
        atol: float = 1e-10,
        method: str = "RK45",
        wind: Any = None,
    ) -> None:
        self.params = params
        self.wind = wind
        self._t = 0.0
        self.inner = InnerLoop(
            params, thrust_law=thrust_law, z_ref=z_ref, k_z=k_z, k_vz=k_vz, k_psi=k_psi, k_r=k_r,
            rate_feedback=rate_feedback, inner_loop=inner_loop,
        )
        self.inner_loop = self.inner.law
        self.thrust_law = self.inner.thrust_law
        self.z_ref = float(z_ref)
        self.inner_rate_hz = None if inner_rate_hz is None else _positive("inner_rate_hz", inner_rate_hz)
        if self.inner_rate_hz is not None:
            n = params.Ts * self.inner_rate_hz
            if abs(n - round(n)) > 1e-9 or round(n) < 1:
                raise ConfigError(
                    f"'inner_rate_hz' = {inner_rate_hz!r} must make Ts * rate a positive integer (Ts = {params.Ts} s)."
                )
            self._n_inner = int(round(n))
        else:
            self._n_inner = 0
        self.rtol, self.atol, self.method = float(rtol), float(atol), str(method)
        self._Af = tuple(tuple(float(x) for x in row) for row in params.A)
        self._Bf = tuple(tuple(float(x) for x in row) for row in params.B)
        self._M = mixing_matrix(params)
        self._Minv = np.linalg.inv(self._M)
        self.tau_m = params.tau_m
        self._X = np.zeros(12)
        self._T = np.full(4, params.hover_thrust)  # the lagged rotor thrusts (with tau_m)
        self.last_interval: PlantInterval | None = None
        self._intervals: list[PlantInterval] = []

    # ------------------------------------------------------------------ the inner loop
    def commanded_wrench(self, X: np.ndarray, v: np.ndarray, T_applied: np.ndarray | None = None) -> np.ndarray:
        """``[m c, tau1, tau2, tau3]`` commanded at native state ``X`` (12,): :meth:`InnerLoop.wrench`, N, N m.

        ``T_applied``: the lagged rotor thrusts (with ``tau_m``; the tilt loop uses them)."""
        return self.inner.wrench(X, v, None if T_applied is None else self._M @ T_applied)

    def rotor_commands(self, X: np.ndarray, v: np.ndarray,
                       T_applied: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Commanded rotor thrusts ``M_eff^-1 W`` (Eq. 32) and the applied ones, clipped to ``[0, T_max]``, N."""
        T_cmd = self._Minv @ self.commanded_wrench(X, v, T_applied)
        return T_cmd, np.clip(T_cmd, 0.0, self.params.T_max)

    def design_state(self) -> np.ndarray | None:
        """The state the governor and the nominal reference see when it is not the measured
        engine state: with the tilt loop, the tilt coordinates of
        :func:`refgov.quadrotor.tilt_loop.tilt_design_state` (8,), and with ``tau_m`` also the
        lag states ``(t_x'', -t_y'')`` the applied torques give (10,); None for the paper's loop."""
        if self.inner_loop != "tilt":
            return None
        z = tilt_design_state(self._X)
        if self.tau_m is None:
            return z
        return np.concatenate([z, tilt_acceleration(self.params, self._X, (self._M @ self._T)[1:3])])

    def hold_vertical(self, z_c: float, v_zc: float, a_zc: float) -> None:
        """A 3-D reference's altitude for the next interval (:meth:`InnerLoop.hold_vertical`);
        called before :meth:`reset`, ``z_c`` is also the start altitude."""
        self.inner.hold_vertical(z_c, v_zc, a_zc)
        self.z_ref = float(z_c)

    @staticmethod
    def altitude_of(native: np.ndarray) -> np.ndarray:
        """``[z, v_z]`` of native states ``(..., 12)``, m and m/s."""
        return np.asarray(native, dtype=float)[..., [2, 5]]

    # ------------------------------------------------------------------ dynamics
    def rhs(self, X: np.ndarray, T_applied: np.ndarray, wind: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
        """``dX/dt`` of the rigid body under applied rotor thrusts ``T_applied`` (4,), N, in a
        horizontal wind ``(w_x, w_y)``, m/s (drag and aerodynamic torques on ``v - w``)."""
        p = self.params
        W = self._M @ T_applied  # Eq. (32): applied [m c, tau1, tau2, tau3]
        x, y, z, vx, vy, vz, phi, theta, psi, pr, q, r = (float(a) for a in X)
        R = _rotation_zyx(phi, theta, psi)
        sf, cf = math.sin(phi), math.cos(phi)
        st, ct = math.sin(theta), math.cos(theta)
        # Body air velocity R^T (v - w) and the drag R D R^T (v - w), D = diag(d_x, d_y, 0).
        ax_, ay_ = vx - wind[0], vy - wind[1]
        vb0 = R[0][0] * ax_ + R[1][0] * ay_ + R[2][0] * vz
        vb1 = R[0][1] * ax_ + R[1][1] * ay_ + R[2][1] * vz
        vb2 = R[0][2] * ax_ + R[1][2] * ay_ + R[2][2] * vz
        db0, db1 = p.d_x * vb0, p.d_y * vb1
        cm = W[0] / p.m
        ax = cm * R[0][2] - (R[0][0] * db0 + R[0][1] * db1)
        ay = cm * R[1][2] - (R[1][0] * db0 + R[1][1] * db1)
        az = -p.g + cm * R[2][2] - (R[2][0] * db0 + R[2][1] * db1)
        # J Omega' = -Omega x J Omega + tau - A R^T (v - w) - B Omega (J diagonal).
        A, B = self._Af, self._Bf
        Jx, Jy, Jz = p.J_xx, p.J_yy, p.J_zz
        vb = (vb0, vb1, vb2)
        Om = (pr, q, r)
        ext = [W[1 + i] - sum(A[i][j] * vb[j] for j in range(3)) - sum(B[i][j] * Om[j] for j in range(3))
               for i in range(3)]
        dp = (ext[0] - (q * r * (Jz - Jy))) / Jx
        dq = (ext[1] - (r * pr * (Jx - Jz))) / Jy
        dr = (ext[2] - (pr * q * (Jy - Jx))) / Jz
        # Exact ZYX Euler-rate kinematics (no small angles).
        tt = st / ct
        dphi = pr + (q * sf + r * cf) * tt
        dtheta = q * cf - r * sf
        dpsi = (q * sf + r * cf) / ct
        return np.array([vx, vy, vz, ax, ay, az, dphi, dtheta, dpsi, dp, dq, dr])

    # ------------------------------------------------------------------ Plant protocol
    @property
    def native_state(self) -> np.ndarray:
        """Current native state (12,) ``[x, y, z, v_x, v_y, v_z, phi, theta, psi, p, q, r]``."""
        return self._X.copy()

    def reset(self, s0: np.ndarray) -> np.ndarray:
        """Start at engine state ``s0`` (8,) at altitude ``z_ref``, yaw 0, ``v_z = r = 0``."""
        s0 = np.asarray(s0, dtype=float)
        if s0.shape != (8,):
            raise ConfigError(f"'s0' must have shape (8,), got {s0.shape}.")
        self._X = engine_to_native(s0, self.z_ref)
        self._T = np.full(4, self.params.hover_thrust)
        self.last_interval = None
        self._intervals = []
        self._t = 0.0
        return native_to_engine(self._X)

    def record(self, S: np.ndarray, V: np.ndarray) -> FlightRecord:
        """Commanded and applied rotor thrusts, native states and dense output since the reset."""
        del S, V
        return record_from_intervals(self._intervals, self.params.Ts, self.wind)

    def _wind_at(self, t: float) -> tuple[float, float]:
        if self.wind is None:
            return (0.0, 0.0)
        w = self.wind.velocity(t)
        return (float(w[0]), float(w[1]))

    def _integrate(self, fun, X0: np.ndarray, h: float):
        sol = solve_ivp(fun, (0.0, h), X0, method=self.method, rtol=self.rtol, atol=self.atol, dense_output=True)
        if not sol.success or not np.all(np.isfinite(sol.y[:, -1])):
            reason = sol.message if not sol.success else "the state is not finite"
            raise RefgovError(f"The nonlinear plant's integration failed at t = {self._t:.6g} s "
                              f"({reason}).")
        return sol

    def advance(self, v: np.ndarray, Ts: float) -> np.ndarray:
        """Fly ``Ts`` s with the reference ``v`` (2,) held; return the measured engine state (8,)."""
        v = np.array(v, dtype=float)
        X0 = self._X.copy()
        lag = self.tau_m
        T_cmd0, T_app0 = self.rotor_commands(X0, v, None if lag is None else self._T)
        T_max = self.params.T_max
        Minv = self._Minv
        t0 = self._t
        if lag is not None:
            T_app0 = self._T.copy()  # what the motors deliver at the interval start
        Y0 = X0 if lag is None else np.concatenate([X0, self._T])

        def flow(t: float, Y: np.ndarray, T_cmd: np.ndarray, start: float) -> np.ndarray:
            """The rigid body (and the motor lag) under the clipped command ``T_cmd``."""
            if lag is None:
                return self.rhs(Y, T_cmd, self._wind_at(start + t))
            T = Y[12:]
            return np.concatenate([self.rhs(Y[:12], T, self._wind_at(start + t)), (T_cmd - T) / lag])

        if self._n_inner == 0:
            def fun(t: float, Y: np.ndarray) -> np.ndarray:
                T_app = None if lag is None else Y[12:]
                return flow(t, Y, np.clip(Minv @ self.commanded_wrench(Y[:12], v, T_app), 0.0, T_max), t0)

            sol = self._integrate(fun, Y0, Ts)
            ode = sol.sol

            def dense(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
                tau = np.atleast_1d(np.asarray(tau, dtype=float))
                Ys = ode(tau).T
                Xs = Ys[:, :12]
                T = np.array([Minv @ self.commanded_wrench(Y[:12], v, None if lag is None else Y[12:])
                              for Y in Ys])
                return native_to_engine(Xs), T

            Y1 = sol.y[:, -1]
        else:
            h = Ts / self._n_inner
            Y = Y0
            pieces, held = [], []
            for j in range(self._n_inner):
                T_cmd, T_clip = ((T_cmd0, np.clip(T_cmd0, 0.0, T_max)) if j == 0 else
                                 self.rotor_commands(Y[:12], v, None if lag is None else Y[12:]))
                start = t0 + j * h
                sol = self._integrate(lambda t, Z, T_clip=T_clip, start=start: flow(t, Z, T_clip, start), Y, h)
                pieces.append(sol.sol)
                held.append(T_cmd)
                Y = sol.y[:, -1]
            held_arr = np.array(held)

            def dense(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
                tau = np.atleast_1d(np.asarray(tau, dtype=float))
                idx = np.minimum((tau / h).astype(int), self._n_inner - 1)
                Xs = np.array([pieces[i](t - i * h)[:12] for i, t in zip(idx, tau)])
                return native_to_engine(Xs), held_arr[idx]

            Y1 = Y
        X1 = Y1[:12]
        if lag is not None:
            self._T = np.array(Y1[12:], dtype=float)
        self.last_interval = PlantInterval(thrusts=T_cmd0, applied=T_app0, native_state=X0, dense=dense)
        self._intervals.append(self.last_interval)
        self._X = np.array(X1, dtype=float)
        self._t = t0 + Ts
        if abs(self._X[7]) >= math.pi / 2 - 1e-3 or abs(self._X[6]) >= math.pi / 2 - 1e-3:
            raise RefgovError(
                f"The nonlinear plant tipped over (pitch {math.degrees(self._X[7]):.1f} deg, roll "
                f"{math.degrees(self._X[6]):.1f} deg): the Euler angles are singular."
            )
        return native_to_engine(self._X)
