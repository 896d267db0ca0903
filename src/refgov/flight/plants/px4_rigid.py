"""The rigid body flown by PX4's multicopter cascade as PX4 implements it (docs/px4-cascade.md).

What the design model of :mod:`refgov.quadrotor.px4_cascade` linearises, here without the
linearisation, in the model's axes (world x, y horizontal and z up; body x forward, y left,
z up; PX4 computes the same in NED/FRD):

- position and velocity loops every ``Ts`` (``PositionControl.cpp``): ``v_sp = MPC_XY_P (r - x)``
  limited to ``MPC_XY_VEL_MAX`` horizontally; the velocity PID with derivative on the measured
  acceleration; the thrust vector ``normalize(a_x, a_y, g)`` tilted at most
  ``MPC_TILTMAX_AIR`` (``limitTilt``), the collective ``hover (1 + a_z / g) / cos(tilt)``
  (normalised, ``hover`` the hover thrust); the thrust vector saturated (vertical first, then
  the horizontal part within ``MPC_THR_MAX``), with PX4's tracking anti-windup of the horizontal
  integrator and the vertical integrator frozen while the thrust saturates;
- attitude loop at the inner rate (``AttitudeControl.cpp``): the quaternion error with the
  tilt prioritised (the reduced attitude that turns the thrust axis first, yaw mixed in by
  ``MC_YAW_WEIGHT``), ``w_sp = 2 sign(q_e0) imag(q_e) * P``, limited to ``MC_*RATE_MAX``;
- rate loop at the inner rate (``RateControl.cpp``): ``u = P e + xi - D w'_f`` with the
  derivative on the measured rate (differenced, low-passed at ``dgyro_cutoff_hz``, PX4's
  ``IMU_DGYRO_CUTOFF``), ``xi += i_factor I e dt`` clamped to ``MC_*_INT_LIM`` and not growing
  towards a saturated side;
- the mixer: ``[F, tau] = [4 T_max thrust, authority * u]`` (:func:`refgov.quadrotor.px4_cascade.torque_authority`)
  to rotor thrusts, each clipped to ``[0, T_max]`` (PX4's sequential desaturation is not
  modelled: a clipped rotor flags both signs of the torques it carries as saturated);
- the rigid body ``v' = (F / m) R e3 - g e3 - R D R^T v``, ``q' = q (0, w) / 2``,
  ``J w' = tau - w x J w``, integrated by RK4 over each inner step with the commands held.

The hover thrust is the vehicle's own ``m g / (4 T_max)`` (PX4's hover-thrust estimator,
``MPC_USE_HTE``, converged) unless ``hover_thrust`` is given (e.g. the file's ``MPC_THR_HOVER``).
"""

from __future__ import annotations

import math

import numpy as np

from refgov.base.errors import ConfigError
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.px4_cascade import Px4Gains, check_px4_loops, torque_authority
from refgov.quadrotor.thrust import mixing_matrix

__all__ = ["Px4NonlinearPlant", "Px4RotorPyPlant", "quaternion_to_euler"]

_E3 = np.array([0.0, 0.0, 1.0])


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def _qconj(q: np.ndarray) -> np.ndarray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


def _qdcm(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _dcm_to_q(R: np.ndarray) -> np.ndarray:
    t = np.trace(R)
    if t > 0.0:
        s = 0.5 / math.sqrt(t + 1.0)
        q = np.array([0.25 / s, (R[2, 1] - R[1, 2]) * s, (R[0, 2] - R[2, 0]) * s, (R[1, 0] - R[0, 1]) * s])
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = np.zeros(4)
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    return q / np.linalg.norm(q)


def _shortest_arc(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The quaternion of the smallest rotation taking unit ``u`` to unit ``v``."""
    c = float(u @ v)
    axis = np.cross(u, v)
    q = np.array([1.0 + c, *axis])
    n = np.linalg.norm(q)
    return q / n if n > 1e-12 else np.array([0.0, 1.0, 0.0, 0.0])


def quaternion_to_euler(q: np.ndarray) -> tuple[float, float, float]:
    """ZYX Euler angles ``(phi, theta, psi)`` of a body-to-world quaternion ``[w, x, y, z]``, rad."""
    w, x, y, z = q
    phi = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    theta = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    psi = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return phi, theta, psi


class Px4NonlinearPlant:
    """The rigid body with PX4's cascade (module docstring); the state it returns is the
    cascade's (:data:`refgov.flight.plants.px4_cascade.PX4_PLANT_STATE`).

    Parameters
    ----------
    params : QuadrotorParameters
    gains : Px4Gains
    inner_rate_hz : float, default 400
        The attitude and rate loops' rate (PX4: 250 Hz and more).
    dgyro_cutoff_hz : float, default 30
        The D term's low-pass (``IMU_DGYRO_CUTOFF``).
    hover_thrust : float, optional
        Normalised hover thrust the position loop assumes (default: the vehicle's).
    yaw_weight : float, default 0.4
        ``MC_YAW_WEIGHT``.
    thrust_max : float, default 1.0
        ``MPC_THR_MAX``, normalised.
    thrust_min : float, default 0.12
        ``MPC_THR_MIN``, normalised.

    Attributes
    ----------
    name : str
        ``"nonlinear"``.
    saturated_samples : int
        Samples at which a saturation of PX4's position loop acted (the tilt limit, the thrust
        vector's, the horizontal velocity limit): where the cascade left its linear model.
    max_altitude_error : float
        The largest ``|z|`` at the samples, m (the altitude setpoint is 0).
    """

    name = "nonlinear"

    def __init__(self, params: QuadrotorParameters, gains: Px4Gains, *, inner_rate_hz: float = 400.0,
                 dgyro_cutoff_hz: float = 30.0, hover_thrust: float | None = None,
                 yaw_weight: float = 0.4, thrust_max: float = 1.0, thrust_min: float = 0.12) -> None:
        check_px4_loops(params, gains)
        for label, value in (("inner_rate_hz", inner_rate_hz), ("dgyro_cutoff_hz", dgyro_cutoff_hz)):
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(f"'{label}' must be positive, got {value!r}.")
        self.params = params
        self.gains = gains
        n_inner = params.Ts * inner_rate_hz
        self.n_inner = max(1, int(round(n_inner)))
        self.dt = params.Ts / self.n_inner
        self.hover = params.m * params.g / (4 * params.T_max) if hover_thrust is None else float(hover_thrust)
        if not 0.0 < self.hover < 1.0:
            raise ConfigError(f"'hover_thrust' must lie in (0, 1), got {self.hover!r}.")
        self.yaw_w = min(max(float(yaw_weight), 0.0), 1.0)
        self.thr_max, self.thr_min = float(thrust_max), float(thrust_min)
        self.alpha = self.dt / (self.dt + 1.0 / (2 * math.pi * dgyro_cutoff_hz))
        self.auth = torque_authority(params)
        self.M = mixing_matrix(params)
        self.Minv = np.linalg.inv(self.M)
        self.J = np.array([params.J_xx, params.J_yy, params.J_zz])
        self.drag = np.diag([params.d_x, params.d_y, 0.0])
        g = gains
        self.att_p = np.array([g["MC_ROLL_P"], g["MC_PITCH_P"], g["MC_YAW_P"]])
        if self.yaw_w > 1e-4:
            self.att_p[2] /= self.yaw_w  # PX4 compensates the yaw weight's scaling of the output
        K = np.array([g[f"MC_{a}RATE_K"] for a in ("ROLL", "PITCH", "YAW")])
        self.rate_p, self.rate_i, self.rate_d = (K * np.array([g[f"MC_{a}RATE_{x}"] for a in ("ROLL", "PITCH", "YAW")])
                                                 for x in "PID")
        self.rate_max = np.radians([g["MC_ROLLRATE_MAX"], g["MC_PITCHRATE_MAX"], g["MC_YAWRATE_MAX"]])
        self.int_lim = np.array([g["MC_RR_INT_LIM"], g["MC_PR_INT_LIM"], g["MC_YR_INT_LIM"]])
        self.pos_p = np.array([g["MPC_XY_P"], g["MPC_XY_P"], g["MPC_Z_P"]])
        self.vel_p = np.array([g["MPC_XY_VEL_P_ACC"], g["MPC_XY_VEL_P_ACC"], g["MPC_Z_VEL_P_ACC"]])
        self.vel_i = np.array([g["MPC_XY_VEL_I_ACC"], g["MPC_XY_VEL_I_ACC"], g["MPC_Z_VEL_I_ACC"]])
        self.vel_d = np.array([g["MPC_XY_VEL_D_ACC"], g["MPC_XY_VEL_D_ACC"], g["MPC_Z_VEL_D_ACC"]])
        self.tilt = gains.tilt_max
        self.reset(np.zeros(12))

    # ---------------------------------------------------------------- the rigid body
    def _accel(self, v: np.ndarray, R: np.ndarray, F: float) -> np.ndarray:
        return (F / self.params.m) * R[:, 2] - self.params.g * _E3 - R @ self.drag @ R.T @ v

    def _rhs(self, X: np.ndarray, F: float, tau: np.ndarray) -> np.ndarray:
        v, q, w = X[3:6], X[6:10], X[10:13]
        R = _qdcm(q / np.linalg.norm(q))
        dq = 0.5 * _qmul(q, np.array([0.0, *w]))
        dw = (tau - np.cross(w, self.J * w)) / self.J
        return np.concatenate([v, self._accel(v, R, F), dq, dw])

    # ---------------------------------------------------------------- PX4's loops
    def _position_control(self, r: np.ndarray) -> None:
        X = self._X
        pos, vel = X[0:3], X[3:6]
        R = _qdcm(X[6:10])
        acc_meas = self._accel(vel, R, self._F)
        vel_sp = self.pos_p * (np.array([r[0], r[1], 0.0]) - pos)
        vmax = self.gains["MPC_XY_VEL_MAX"]
        n = np.linalg.norm(vel_sp[:2])
        if n > vmax:
            vel_sp[:2] *= vmax / n
        vel_err = vel_sp - vel
        acc_sp = self.vel_p * vel_err + self.xi_v - self.vel_d * acc_meas
        # _accelerationControl: the thrust axis from the horizontal acceleration, tilt limited
        b = np.array([acc_sp[0], acc_sp[1], self.params.g])
        b /= np.linalg.norm(b)
        tilt = math.acos(max(-1.0, min(1.0, b[2])))
        if tilt > self.tilt:
            h = np.linalg.norm(b[:2])
            b = np.array([b[0] / h * math.sin(self.tilt), b[1] / h * math.sin(self.tilt), math.cos(self.tilt)])
        collective = (acc_sp[2] * self.hover / self.params.g + self.hover) / b[2]
        thr = b * collective
        # anti-windup in z, then the thrust vector saturated: vertical first, horizontal within
        if (thr[2] <= self.thr_min and vel_err[2] <= 0.0) or (thr[2] >= self.thr_max and vel_err[2] >= 0.0):
            vel_err[2] = 0.0
        thr[2] = min(max(thr[2], self.thr_min), self.thr_max)
        xy_max = math.sqrt(max(self.thr_max**2 - thr[2] ** 2, 0.0))
        nxy = np.linalg.norm(thr[:2])
        saturated = tilt > self.tilt or thr[2] in (self.thr_min, self.thr_max) or nxy > xy_max
        if nxy > xy_max:
            thr[:2] *= xy_max / nxy
        self.saturated_samples += bool(saturated) or n > vmax
        # tracking anti-windup of the horizontal integrator (PX4: arw gain 2 / P)
        produced = thr[:2] * (self.params.g / self.hover)
        limited = produced if acc_sp[:2] @ acc_sp[:2] > produced @ produced else acc_sp[:2]
        vel_err[:2] -= (2.0 / self.vel_p[0]) * (acc_sp[:2] - limited)
        self.xi_v = self.xi_v + vel_err * self.vel_i * self.params.Ts
        self.xi_v[2] = min(max(self.xi_v[2], -self.params.g), self.params.g)
        # bodyzToAttitude with yaw setpoint 0
        z = thr / np.linalg.norm(thr)
        y_c = np.array([0.0, 1.0, 0.0])
        x = np.cross(y_c, z)
        x /= np.linalg.norm(x)
        self.q_sp = _dcm_to_q(np.column_stack([x, np.cross(z, x), z]))
        self.thrust_norm = float(np.linalg.norm(thr))

    def _attitude_control(self) -> np.ndarray:
        q = self._X[6:10] / np.linalg.norm(self._X[6:10])
        qd = self.q_sp
        e_z, e_z_d = _qdcm(q)[:, 2], _qdcm(qd)[:, 2]
        qd_red = _shortest_arc(e_z, e_z_d)
        if abs(qd_red[1]) > 1 - 1e-5 or abs(qd_red[2]) > 1 - 1e-5:
            qd_red = qd
        else:
            qd_red = _qmul(qd_red, q)  # the tilt turned first, in the world frame
        q_mix = _qmul(_qconj(qd_red), qd)
        if q_mix[0] < 0.0:
            q_mix = -q_mix
        c0, c3 = min(max(q_mix[0], -1.0), 1.0), min(max(q_mix[3], -1.0), 1.0)
        qd = _qmul(qd_red, np.array([math.cos(self.yaw_w * math.acos(c0)), 0.0, 0.0,
                                      math.sin(self.yaw_w * math.asin(c3))]))
        qe = _qmul(_qconj(q), qd)
        eq = 2.0 * (qe[1:] if qe[0] >= 0.0 else -qe[1:])
        return np.clip(eq * self.att_p, -self.rate_max, self.rate_max)

    def _rate_control(self, rate_sp: np.ndarray) -> np.ndarray:
        w = self._X[10:13]
        raw = (w - self._w_prev) / self.dt
        self._w_prev = w.copy()
        self._wdot = self._wdot + self.alpha * (raw - self._wdot)
        err = rate_sp - w
        u = self.rate_p * err + self.xi_w - self.rate_d * self._wdot
        e = err.copy()
        e = np.where(self._sat_pos, np.minimum(e, 0.0), e)
        e = np.where(self._sat_neg, np.maximum(e, 0.0), e)
        i_factor = np.maximum(0.0, 1.0 - (e / math.radians(400.0)) ** 2)
        self.xi_w = np.clip(self.xi_w + i_factor * self.rate_i * e * self.dt, -self.int_lim, self.int_lim)
        return u

    def _mix(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Commanded and applied rotor thrusts, and the applied [F, tau]."""
        wrench = np.concatenate([[4 * self.params.T_max * self.thrust_norm], self.auth * u])
        T_cmd = self.Minv @ wrench
        T = np.clip(T_cmd, 0.0, self.params.T_max)
        clipped = T != T_cmd
        # a clipped rotor: every torque it carries is flagged saturated in both directions
        carried = np.any(np.abs(self.M[1:, clipped]) > 0.0, axis=1) if np.any(clipped) else np.zeros(3, bool)
        self._sat_pos, self._sat_neg = carried & (u > 0), carried & (u < 0)
        return T_cmd, T, self.M @ T

    # ---------------------------------------------------------------- the Plant
    def measured(self) -> np.ndarray:
        """The cascade's state ``[x, v_x, xi_vx, theta, q, xi_q, y, v_y, xi_vy, phi, p, xi_p]``."""
        X = self._X
        phi, theta, _ = quaternion_to_euler(X[6:10])
        return np.array([X[0], X[3], self.xi_v[0], theta, X[11], self.xi_w[1],
                         X[1], X[4], self.xi_v[1], phi, X[10], self.xi_w[0]])

    def reset(self, s0: np.ndarray) -> np.ndarray:
        """Start hovering at ``s0``'s position (its other entries must be 0: at rest)."""
        s0 = np.asarray(s0, dtype=float)
        if s0.shape != (12,) or not np.all(np.isfinite(s0)):
            raise ConfigError(f"'s0' must be 12 finite numbers, got shape {s0.shape}.")
        if np.any(s0[[1, 2, 3, 4, 5, 7, 8, 9, 10, 11]] != 0.0):
            raise ConfigError("the PX4 nonlinear plant starts at rest, hovering (only x and y may be set).")
        self._X = np.zeros(13)
        self._X[0], self._X[1] = s0[0], s0[6]
        self._X[6] = 1.0
        self.xi_v = np.zeros(3)
        self.xi_w = np.zeros(3)
        self._w_prev = np.zeros(3)
        self._wdot = np.zeros(3)
        self._sat_pos = self._sat_neg = np.zeros(3, dtype=bool)
        self._F = self.params.m * self.params.g
        self.q_sp = np.array([1.0, 0.0, 0.0, 0.0])
        self.thrust_norm = self.hover
        self._sample_thrusts: list[np.ndarray] = []
        self._worst_inner = -np.inf
        self.max_altitude_error = 0.0
        self.saturated_samples = 0
        return self.measured()

    def advance(self, r: np.ndarray) -> np.ndarray:
        """One sample ``Ts`` with the position setpoint ``r`` (2,) held (altitude setpoint 0)."""
        from refgov.quadrotor.thrust import envelope_excess

        self._position_control(np.asarray(r, dtype=float))
        for i in range(self.n_inner):
            u = self._rate_control(self._attitude_control())
            T_cmd, _, W = self._mix(u)
            if i == 0:
                self._sample_thrusts.append(T_cmd)
            phi, theta, _ = quaternion_to_euler(self._X[6:10])
            self._worst_inner = max(self._worst_inner, float(envelope_excess(self.params, T_cmd, theta, phi)))
            self._F = float(W[0])
            self._step(T_cmd, float(W[0]), W[1:])
        self.max_altitude_error = max(self.max_altitude_error, abs(float(self._X[2])))
        return self.measured()

    def _step(self, T_cmd: np.ndarray, F: float, tau: np.ndarray) -> None:
        """One inner step of the rigid body with the applied collective ``F`` and torques held (RK4)."""
        del T_cmd
        h, X = self.dt, self._X
        k1 = self._rhs(X, F, tau)
        k2 = self._rhs(X + 0.5 * h * k1, F, tau)
        k3 = self._rhs(X + 0.5 * h * k2, F, tau)
        k4 = self._rhs(X + h * k3, F, tau)
        X = X + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        X[6:10] /= np.linalg.norm(X[6:10])
        self._X = X

    @property
    def worst_inner_excess(self) -> float:
        """The largest envelope excess over every inner step flown so far (commanded thrusts)."""
        return self._worst_inner

    def thrusts(self, S: np.ndarray, R: np.ndarray) -> np.ndarray:
        """The rotor thrusts commanded at the samples (the first inner step after each), N.

        The last sample, not flown on, repeats the one before it.
        """
        del R
        out = np.array(self._sample_thrusts).reshape(-1, 4)
        N = np.asarray(S).shape[0]
        if out.shape[0] < N:
            pad = out[-1:] if out.size else np.full((1, 4), self.params.m * self.params.g / 4)
            out = np.vstack([out, np.repeat(pad, N - out.shape[0], axis=0)])
        return out[:N]


class Px4RotorPyPlant(Px4NonlinearPlant):
    """RotorPy's multirotor flown by the same PX4 cascade (optional extra ``refgov[rotorpy]``).

    The controller is :class:`Px4NonlinearPlant`'s, sampled at the inner rate; the vehicle is
    RotorPy's (:func:`refgov.flight.plants.rotorpy_plant.make_rotorpy_vehicle`: its quaternion
    dynamics, first-order motors of time constant ``tau_m``, rotor speeds clipped to
    ``[0, sqrt(T_max / k_eta)]``, the paper's drag), given the collective and body moments the
    cascade commands (``cmd_ctbm``) and stepped by its own integrator over each inner step. The
    '+' layout only (RotorPy's vehicle is built so).

    Parameters
    ----------
    params : QuadrotorParameters
    gains : Px4Gains
    tau_m : float, default 0.005
        RotorPy's motor time constant, s.
    **options
        As for :class:`Px4NonlinearPlant`.
    """

    name = "rotorpy"

    def __init__(self, params: QuadrotorParameters, gains: Px4Gains, *, tau_m: float = 0.005,
                 **options: float) -> None:
        from refgov.flight.plants.rotorpy_plant import DEFAULT_K_ETA, make_rotorpy_vehicle

        self.vehicle = make_rotorpy_vehicle(params, tau_m=tau_m)
        self.k_eta = DEFAULT_K_ETA
        super().__init__(params, gains, **options)

    def reset(self, s0: np.ndarray) -> np.ndarray:
        """Start hovering at ``s0``'s position, the rotors at hover speed."""
        out = super().reset(s0)
        X = self._X
        hover = math.sqrt(self.params.m * self.params.g / 4 / self.k_eta)
        self.state = {"x": X[0:3].copy(), "v": X[3:6].copy(), "q": np.array([0.0, 0.0, 0.0, 1.0]),
                      "w": np.zeros(3), "wind": np.zeros(3), "rotor_speeds": np.full(4, hover)}
        return out

    def _step(self, T_cmd: np.ndarray, F: float, tau: np.ndarray) -> None:
        del T_cmd
        control = {"cmd_thrust": F, "cmd_moment": np.asarray(tau, dtype=float)}
        self.state = self.vehicle.step(self.state, control, self.dt)
        st = self.state
        qx, qy, qz, qw = (float(a) for a in st["q"])
        q = np.array([qw, qx, qy, qz])
        self._X = np.concatenate([st["x"], st["v"], q / np.linalg.norm(q), st["w"]]).astype(float)
        if not np.all(np.isfinite(self._X)):
            from refgov.base.errors import RefgovError

            raise RefgovError("the rotorpy plant flown by the PX4 cascade diverged")
