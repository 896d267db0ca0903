"""The rigid body flown by the 3-D design's inner loop (:mod:`refgov.quadrotor.inner_loop_3d`).

The rigid body is :class:`refgov.flight.plants.nonlinear.NonlinearPlant`'s (its ``rhs``: exact
rotation, drag ``R D R^T v``, aerodynamic torques, rotor saturation ``[0, T_max]`` after the
mixer of Eq. 33); the inner loop is :class:`~refgov.quadrotor.inner_loop_3d.InnerLoop3D`, run
continuously inside the ODE with its two controller states ``w, w'`` integrated beside the body.

The engine sees the 3-D design's layout (:func:`refgov.flight.plants.design_3d.layout_3d`: 12
states, ``v = [v_lon, v_lat, v_zr]``): the state it measures is
:func:`~refgov.quadrotor.inner_loop_3d.chain_state`, in which the law is exact, so the governor
and the nominal reference (Eqs. 22, 30 on each axis) run on the design's own coordinates.
What the plant reports to the judge is the rigid body's: the commanded rotor thrusts
``M_eff^-1 [m c, tau]`` (before the clip) and its ZYX Euler pitch and roll
(:attr:`FlightRecord.angles`), at the samples and between them (``intersample_excess`` on the
integrator's dense output). The chain coordinates are never read as angles.

The inner loop continuous, no motor lag (refused in one line). Still air with the default yaw law
(``yaw = "hold"``); with ``yaw = "rate"`` (the rigid-body robust design's loop,
:mod:`refgov.quadrotor.robust_rigid_3d`) a horizontal wind as well: the body's drag acts on the
air-relative velocity, and the loop, which does not know the wind, flies on what it measures.

Native state (14,): the rigid body's ``[x, y, z, v_x, v_y, v_z, phi, theta, psi, p, q, r]``,
then ``w, w'``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from refgov.base.errors import ConfigError, RefgovError
from refgov.flight.plants.base import FlightRecord, wind_fields
from refgov.flight.plants.design_3d import layout_3d
from refgov.flight.plants.nonlinear import NonlinearPlant
from refgov.quadrotor.design_3d import N3
from refgov.quadrotor.inner_loop_3d import InnerLoop3D, chain_state, native_from_chain
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import envelope_excess, mixing_matrix

__all__ = ["NonlinearPlant3D"]


class NonlinearPlant3D:
    """The nonlinear rigid body under the 3-D design's inner loop (module docstring).

    Parameters
    ----------
    params : QuadrotorParameters
        Without ``tau_m``.
    rtol, atol : float
        Tolerances of :func:`scipy.integrate.solve_ivp` (dense output).
    method : str
        Its integrator.
    wind : refgov.flight.wind.Wind, optional
        Horizontal wind (only with ``yaw = "rate"``; refused otherwise).
    yaw : {"hold", "rate"}
        The inner loop's yaw law (:class:`~refgov.quadrotor.inner_loop_3d.InnerLoop3D`).

    Attributes
    ----------
    name : str
        ``"nonlinear"``.
    layout : StateLayout
        :func:`refgov.flight.plants.design_3d.layout_3d`.
    inner : InnerLoop3D
    body : NonlinearPlant
        Whose ``rhs(X, T)`` is the rigid body flown (its own inner loop is not used).
    mixer : ndarray, shape (4, 4)
        ``M_eff`` (Eq. 33): the wrench ``[m c, tau]`` of the rotor thrusts.

    Raises
    ------
    ConfigError
        For a wind or a vehicle with a motor lag.
    """

    name = "nonlinear"

    def __init__(self, params: QuadrotorParameters, *, rtol: float = 1e-8, atol: float = 1e-10,
                 method: str = "RK45", wind: Any = None, yaw: str = "hold") -> None:
        if wind is not None and yaw != "rate":
            raise ConfigError("The 3-D design's inner loop flies in still air: wind on the rigid body "
                              "needs the robust 3-D design ([disturbance] model_mismatch = \"nonlinear\").")
        self.params = params
        self.wind = wind
        self.inner = InnerLoop3D(params, yaw=yaw)
        self.layout = layout_3d(params)
        self.body = NonlinearPlant(params)  # its rhs: the rigid body
        self.rtol, self.atol, self.method = float(rtol), float(atol), str(method)
        self.mixer = mixing_matrix(params)
        self._Minv = np.linalg.inv(self.mixer)
        self._Y = np.zeros(14)
        self._t = 0.0
        self._intervals: list[tuple[np.ndarray, np.ndarray, Any]] = []

    # ------------------------------------------------------------------ the loop
    def rotor_commands(self, Y: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Commanded rotor thrusts ``M_eff^-1 W`` (Eq. 32) at native state ``Y`` (14,), before the clip, N."""
        return self._Minv @ self.inner.wrench(Y[:12], Y[12:], v)

    def rhs(self, Y: np.ndarray, v: np.ndarray, t: float = 0.0) -> np.ndarray:
        """``dY/dt`` (14,) at time ``t`` (s, the wind's): the rigid body under the clipped rotor
        commands, and ``(w', w'')``."""
        T = np.clip(self.rotor_commands(Y, v), 0.0, self.params.T_max)
        return np.concatenate([self.body.rhs(Y[:12], T, self._wind_at(t)), self.inner.zeta_rate(Y[:12], Y[12:], v)])

    def _wind_at(self, t: float) -> tuple[float, float]:
        if self.wind is None:
            return (0.0, 0.0)
        w = self.wind.velocity(t)
        return (float(w[0]), float(w[1]))

    # ------------------------------------------------------------------ Plant protocol
    @property
    def native_state(self) -> np.ndarray:
        """Current native state (14,) (module docstring)."""
        return self._Y.copy()

    def reset(self, s0: np.ndarray) -> np.ndarray:
        """Start at the 3-D design state ``s0`` (12,), yaw 0, yaw rate 0 (:func:`native_from_chain`)."""
        s0 = np.asarray(s0, dtype=float)
        if s0.shape != (N3,):
            raise ConfigError(f"'s0' of the 3-D inner loop must have shape (12,), got {s0.shape}.")
        X, zeta = native_from_chain(s0)
        self._Y = np.concatenate([X, zeta])
        self._t = 0.0
        self._intervals = []
        return chain_state(X, zeta)

    def advance(self, v: np.ndarray, Ts: float) -> np.ndarray:
        """Fly ``Ts`` s with ``v`` (3,) held; return the measured design state (12,)."""
        v = np.array(v, dtype=float)
        Y0 = self._Y.copy()
        start = self._t
        sol = solve_ivp(lambda t, Y: self.rhs(Y, v, start + t), (0.0, Ts), Y0, method=self.method, rtol=self.rtol,
                        atol=self.atol, dense_output=True)
        if not sol.success or not np.all(np.isfinite(sol.y[:, -1])):
            reason = sol.message if not sol.success else "the state is not finite"
            raise RefgovError(f"The nonlinear plant's integration failed at t = {self._t:.6g} s ({reason}).")
        self._intervals.append((Y0, v, sol.sol))
        self._Y = np.array(sol.y[:, -1], dtype=float)
        self._t += Ts
        X = self._Y[:12]
        if abs(X[7]) >= math.pi / 2 - 1e-3 or abs(X[6]) >= math.pi / 2 - 1e-3:
            raise RefgovError(f"The nonlinear plant tipped over at t = {self._t:.6g} s (pitch "
                              f"{math.degrees(X[7]):.1f} deg, roll {math.degrees(X[6]):.1f} deg).")
        return chain_state(X, self._Y[12:])

    @staticmethod
    def altitude_of(native: np.ndarray) -> np.ndarray:
        """``[z, v_z]`` of native states ``(..., 14)``, m and m/s."""
        return np.asarray(native, dtype=float)[..., [2, 5]]

    def record(self, S: np.ndarray, V: np.ndarray) -> FlightRecord:
        """The rigid body's commanded and applied rotor thrusts, Euler pitch and roll, native
        states, and the dense output between samples (design states, thrusts, excess)."""
        del S, V
        params = self.params
        native = np.array([iv[0] for iv in self._intervals]).reshape(-1, 14)
        T = np.array([self.rotor_commands(Y, v) for Y, v, _ in self._intervals]).reshape(-1, 4)

        def dense(frac: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            """Native states (N, n, 14) and commanded thrusts (N, n, 4) inside every interval."""
            tau = np.asarray(frac, dtype=float) * params.Ts
            Ys = np.array([ode(tau).T for _, _, ode in self._intervals]).reshape(-1, tau.size, 14)
            Tc = np.array([[self.rotor_commands(Y, v) for Y in Yk]
                           for Yk, (_, v, _) in zip(Ys, self._intervals)]).reshape(-1, tau.size, 4)
            return Ys, Tc

        def intersample(frac: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            Ys, Tc = dense(frac)
            states = np.array([[chain_state(Y[:12], Y[12:]) for Y in Yk] for Yk in Ys]).reshape(-1, Ys.shape[1], N3)
            return states, Tc

        def intersample_excess(frac: np.ndarray) -> float:
            Ys, Tc = dense(frac)  # the body's Euler pitch and roll, never the chain coordinates
            return float(np.max(envelope_excess(params, Tc, Ys[..., 7], Ys[..., 6])))

        return FlightRecord(thrusts=T, applied=np.clip(T, 0.0, params.T_max), native_states=native,
                            intersample=intersample, intersample_excess=intersample_excess,
                            angles=native[:, [7, 6]].copy(), **wind_fields(self.wind, len(self._intervals), params.Ts))
