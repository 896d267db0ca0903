"""The 3-D design plant: the 3-D design model's linear closed loop ``s' = F s + G v``, advanced exactly.

The 3-D counterpart of :class:`refgov.flight.plants.design.DesignPlant` (docs/design-3d.md):
its state is the 3-D plant state ``s = [x, y, v_x, theta, q, v_y, phi, p, z, v_z, w, w']``
(:data:`refgov.quadrotor.design_3d.PLANT_STATE_NAMES_3D`) and its reference ``v = [v_lon, v_lat,
v_zr]``, which it tells the engine through its :attr:`DesignPlant3D.layout`
(:class:`refgov.flight.plants.base.StateLayout`). The loop is
:func:`refgov.quadrotor.design_3d.plant_closed_loop_3d`, each sample one exact zero-order-hold
step (Eq. 35). The rotor thrusts and angles it reports are the 3-D model's
(:func:`~refgov.quadrotor.design_3d.rotor_thrusts_3d`, ``attitude_3d``: the collective ``|mu|``,
the thrust axis ``atan(mu_x / mu_z)``), judged between samples on the exact dense output.

A horizontal wind enters as in the planar design plant: the drag acts on the air-relative
velocity, ``v_x' = g theta - d_x (v_x - w_x)`` (Eqs. 4-5), an additive input held over each
sample at its value at the sample's start. The model has no vertical drag, so only the
horizontal wind enters, and the thrusts are the model's own (the collective ``m |mu|`` comes from
the vertical loop, which the wind does not touch).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from refgov.base.errors import ConfigError
from refgov.flight.plants.design import shared_transition
from refgov.flight.plants.base import FlightRecord, StateLayout, wind_fields
from refgov.quadrotor.control import reference_feedforward
from refgov.quadrotor.model import wind_input_matrix
from refgov.quadrotor.design_3d import (
    N3,
    S_ALTITUDE,
    S_VERT,
    attitude_3d,
    design_state_3d,
    envelope_excess_3d,
    plant_closed_loop_3d,
    reference_state_gains_3d,
    rotor_thrusts_3d,
)
from refgov.quadrotor.flat_output import FlatOutput
from refgov.quadrotor.parameters import QuadrotorParameters

__all__ = ["DesignPlant3D", "layout_3d"]


def layout_3d(params: QuadrotorParameters) -> StateLayout:
    """The 3-D design's engine layout: 12 states, 3 references, Eqs. (22), (30) on each axis
    (:func:`refgov.quadrotor.design_3d.nominal_reference_3d`, split into its state and
    trajectory parts), and the start at rest at ``z_c(0)``.

    Parameters
    ----------
    params : QuadrotorParameters

    Returns
    -------
    StateLayout
    """
    k1 = params.k1

    def feedforward(flat: Any, vertical: Any) -> np.ndarray:
        if vertical is None:
            raise ConfigError("The 3-D design plant flies references with an altitude (a helix, "
                              "[x, y, z] waypoints, samples with z); this one is planar.")
        both = FlatOutput(*(np.concatenate([np.asarray(a), np.asarray(b)[..., None]], -1)
                            for a, b in zip(flat.as_array(), vertical.as_array())))
        return reference_feedforward(params, both) / k1

    def start(s0: np.ndarray, vertical0: Any) -> np.ndarray:
        s = np.zeros(N3)
        s[:8] = s0
        s[S_ALTITUDE] = 0.0 if vertical0 is None else float(vertical0[0])  # at rest at z_c(0)
        return s

    return StateLayout(states=N3, references=3, gains=reference_state_gains_3d(params) / k1,
                       feedforward=feedforward, start=start)




class DesignPlant3D:
    """Exact zero-order-hold flight of the 3-D design model's closed loop.

    Parameters
    ----------
    params : QuadrotorParameters
    wind : refgov.flight.wind.Wind, optional
        Horizontal wind, held at its value at each sample's start (default: still air).

    Attributes
    ----------
    name : str
        ``"design"``.
    validated_output : bool
        True: its states are finite (12,) arrays by construction.
    layout : StateLayout
        :func:`layout_3d`.
    """

    name = "design"
    validated_output = True

    def __init__(self, params: QuadrotorParameters, *, wind: Any = None) -> None:
        self.params = params
        self.wind = wind
        self.layout = layout_3d(params)
        self._F, G = plant_closed_loop_3d(params)
        # Inputs held over a sample: the reference v, and the wind w when there is one.
        E = np.zeros((N3, 2))
        E[:8] = wind_input_matrix(params)
        self._G = G if wind is None else np.hstack([G, E])
        self._k = 0
        self._cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self._Phi, self._Gamma = self.transition(params.Ts)
        self._s = np.zeros(N3)

    def transition(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """``(Phi, Gamma)`` with ``s(t + h) = Phi s(t) + Gamma v`` (exact ZOH over ``h`` s)."""
        key = float(h)
        if key not in self._cache:
            self._cache[key] = shared_transition(self._F, self._G, key)
        return self._cache[key]

    def reset(self, s0: np.ndarray) -> np.ndarray:
        """Start at ``s0`` (12,) at t = 0."""
        s0 = np.asarray(s0, dtype=float)
        if s0.shape != (N3,):
            raise ConfigError(f"'s0' of the 3-D design plant must have shape (12,), got {s0.shape}.")
        self._s = s0.copy()
        self._k = 0
        return self._s.copy()

    def advance(self, v: np.ndarray, Ts: float) -> np.ndarray:
        """Exact step over ``Ts`` s with ``v`` (3,) (and the wind at the step's start) held."""
        Phi, Gamma = (self._Phi, self._Gamma) if Ts == self.params.Ts else self.transition(Ts)
        if self.wind is None:
            self._s = Phi @ self._s + Gamma @ v
        else:
            self._s = Phi @ self._s + Gamma @ np.concatenate([v, self.wind.velocity(self._k * self.params.Ts)])
        self._k += 1
        return self._s

    @staticmethod
    def altitude_of(native_states: np.ndarray) -> np.ndarray:
        """``[z, v_z]`` (N, 2) of the plant states (N, 12)."""
        return np.asarray(native_states)[:, [S_ALTITUDE, S_VERT[0]]]

    def record(self, S: np.ndarray, V: np.ndarray) -> FlightRecord:
        """The 3-D model's rotor thrusts and thrust-axis angles at the samples, the exact states
        between them and the largest envelope excess there."""
        S = np.asarray(S, dtype=float)
        V = np.asarray(V, dtype=float)
        params, Ts = self.params, self.params.Ts
        Z = design_state_3d(S, V)
        pitch, roll = attitude_3d(params, Z)
        wind = wind_fields(self.wind, S.shape[0], Ts)
        W = wind.get("wind")
        if W is not None:  # the design plant flies the wind held at the samples
            wind["max_wind_mps"] = float(np.max(np.abs(W), initial=0.0))
        U = V if W is None else np.hstack([V, W])

        def dense(frac: np.ndarray) -> np.ndarray:
            pairs = [self.transition(f * Ts) for f in np.asarray(frac, dtype=float)]
            Phi = np.stack([p[0] for p in pairs])
            Gam = np.stack([p[1] for p in pairs])
            return np.einsum("jab,kb->kja", Phi, S) + np.einsum("jab,kb->kja", Gam, U)

        def intersample(frac: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            states = dense(frac)
            return states, rotor_thrusts_3d(params, design_state_3d(states, V[:, None, :]))

        def intersample_excess(frac: np.ndarray) -> float:
            states = dense(frac)
            return float(np.max(envelope_excess_3d(params, design_state_3d(states, V[:, None, :]))))

        return FlightRecord(thrusts=rotor_thrusts_3d(params, Z), native_states=S,
                            intersample=intersample, intersample_excess=intersample_excess,
                            angles=np.column_stack([pitch, roll]), **wind)
