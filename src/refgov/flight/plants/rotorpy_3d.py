"""RotorPy flown by the 3-D design's inner loop (:mod:`refgov.quadrotor.inner_loop_3d`).

The vehicle, its stepping and its records are :class:`refgov.flight.plants.rotorpy_plant.RotorPyPlant`'s;
the controller hook (RotorPy's ``cmd_ctbm`` controller, ``update(t, state, flat)``, once per
inner step ``inner_dt``) is :class:`InnerLoop3D`'s law, whose controller states ``w, w'`` it
advances over each inner step by the exact hold of the design's vertical row with the measured
``v_z`` held. The engine sees the 3-D design's layout (12 states, ``v = [v_lon, v_lat, v_zr]``):
:func:`~refgov.quadrotor.inner_loop_3d.chain_state` of RotorPy's state.

Against the rigid body of :mod:`refgov.flight.plants.nonlinear_3d`, RotorPy adds what no design
models: its motors lag their speed commands (``tau_m``, 5 ms by default) and the controller's
wrench is held over each inner step (1 ms). The judge reads RotorPy's own attitude (ZYX Euler from
its quaternion) and the commanded rotor thrusts, at the samples and at every inner step.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.linalg import expm

from refgov.base.errors import ConfigError
from refgov.flight.plants.base import FlightRecord
from refgov.flight.plants.design_3d import layout_3d
from refgov.flight.plants.quaternions import native_from_quaternion, quaternion_xyzw
from refgov.flight.plants.rotorpy_plant import RotorPyPlant
from refgov.quadrotor.design_3d import N3, vertical_loop_gains
from refgov.quadrotor.inner_loop_3d import InnerLoop3D, chain_state, native_from_chain
from refgov.quadrotor.parameters import QuadrotorParameters

__all__ = ["RotorPyPlant3D", "Ctbm3DController"]


def _native12(state: dict[str, np.ndarray]) -> np.ndarray:
    return native_from_quaternion(state["x"], state["v"], state["q"], state["w"])


class Ctbm3DController:
    """:class:`InnerLoop3D` as a RotorPy ``cmd_ctbm`` controller, with its states ``w, w'``.

    Parameters
    ----------
    params : QuadrotorParameters
    dt : float
        The inner step, s: each :meth:`update` advances ``w, w'`` over it.
    """

    def __init__(self, params: QuadrotorParameters, dt: float) -> None:
        self.loop = InnerLoop3D(params)
        self.v = np.zeros(3)
        self.zeta = np.zeros(2)
        K_z, k_zr = vertical_loop_gains(params)
        # [w, w', u]' = [[0, 1, 0], [-K_z[1], -K_z[2], 1], 0], u = k_zr v_zr - K_z[0] v_z held
        M = np.zeros((3, 3))
        M[0, 1], M[1, 0], M[1, 1], M[1, 2] = 1.0, -K_z[1], -K_z[2], 1.0
        E = expm(M * float(dt))
        self._Phi, self._Gam = E[:2, :2], E[:2, 2]
        self._K0, self._kzr = float(K_z[0]), float(k_zr)

    def update(self, t: float, state: dict[str, np.ndarray], flat: Any = None) -> dict[str, Any]:
        """``{'cmd_thrust': m c (N), 'cmd_moment': tau (N m)}`` at RotorPy ``state``; then ``w, w'``
        one inner step on."""
        del t, flat
        X = _native12(state)
        W = self.loop.wrench(X, self.zeta, self.v)
        u = self._kzr * float(self.v[2]) - self._K0 * float(X[5])
        self.zeta = self._Phi @ self.zeta + self._Gam * u
        return {"cmd_thrust": float(W[0]), "cmd_moment": W[1:].copy()}


class RotorPyPlant3D(RotorPyPlant):
    """RotorPy under the 3-D design's inner loop (module docstring).

    Parameters
    ----------
    params : QuadrotorParameters
        Without ``tau_m`` (the 3-D loop has no lag states; RotorPy's own motors lag by
        ``tau_m`` below).
    inner_dt, k_eta, tau_m, rtol, atol
        As :class:`~refgov.flight.plants.rotorpy_plant.RotorPyPlant`.
    wind : None
        Refused when given (the 3-D design is for still air).

    Attributes
    ----------
    layout : StateLayout
        :func:`refgov.flight.plants.design_3d.layout_3d`.

    Raises
    ------
    ConfigError
        For a wind or a vehicle with ``tau_m``; RotorPy missing (its extra named).
    """

    def __init__(self, params: QuadrotorParameters, *, inner_dt: float = 1e-3, wind: Any = None,
                 **options: Any) -> None:
        if wind is not None:
            raise ConfigError("The 3-D design's inner loop flies in still air: wind on the 3-D "
                              "design is not modelled (drop --wind, or fly a planar reference).")
        controller = Ctbm3DController(params, inner_dt)  # refuses tau_m before RotorPy is built
        super().__init__(params, inner_dt=inner_dt, **options)
        self.controller = controller
        self.layout = layout_3d(params)

    def reset(self, s0: np.ndarray) -> np.ndarray:
        """Start at the 3-D design state ``s0`` (12,), yaw 0, rotors at hover speed."""
        s0 = np.asarray(s0, dtype=float)
        if s0.shape != (N3,):
            raise ConfigError(f"'s0' of the 3-D inner loop must have shape (12,), got {s0.shape}.")
        X, zeta = native_from_chain(s0)
        super().reset(np.zeros(8))
        hover = np.sqrt(self.params.hover_thrust / self.k_eta)
        self.state.update(x=X[:3].copy(), v=X[3:6].copy(), q=quaternion_xyzw(X[6], X[7], X[8]),
                          w=X[9:12].copy(), rotor_speeds=np.full(4, hover))
        self.controller.zeta = zeta.copy()
        return chain_state(X, zeta)

    def design_state(self) -> None:
        """None: the state :meth:`advance` returns is the design's own."""
        return None

    def advance(self, v: np.ndarray, Ts: float) -> np.ndarray:
        """Step RotorPy over ``Ts`` s with ``v`` (3,) held; return the measured design state (12,)."""
        super().advance(v, Ts)
        return chain_state(_native12(self.state), self.controller.zeta)

    def record(self, S: np.ndarray, V: np.ndarray) -> FlightRecord:
        """:meth:`RotorPyPlant.record` (its inner steps in Euler angles) and RotorPy's Euler
        pitch and roll at the samples."""
        record = super().record(S, V)
        native = record.native_states
        record.angles = np.array([_native12({"x": n[:3], "v": n[3:6], "q": n[6:10], "w": n[10:13]})[[7, 6]]
                                  for n in native]).reshape(-1, 2)
        return record
