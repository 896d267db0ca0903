"""The design plant: the paper's linear closed loop ``s' = F s + G v + E w``, advanced exactly.

This is the model the sets are computed for (Eqs. 20, 31 with the position integrators 2, 3),
and the default plant of :func:`refgov.flight.simulation.simulate`. Wind enters as the additive input
it is in the linear model (drag on the air-relative velocity, Eqs. 4-5,
:func:`refgov.quadrotor.model.wind_input_matrix`), held over each sample at its value at the
sample's start (a zero-order hold, like the reference). A step is one matrix-vector product with
the exact zero-order-hold transition; the rotor thrusts of Eq. (34) (in a wind, with the
altitude-holding thrust on the air-relative velocity) and the exact states between samples are
computed for the whole flight at once, in :meth:`DesignPlant.record`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from refgov.base.errors import ConfigError
from refgov.flight.plants.base import FlightRecord, wind_fields
from refgov.quadrotor.closed_loop import plant_closed_loop
from refgov.quadrotor.model import wind_input_matrix
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import rotor_thrusts
from refgov.core.systems import zoh_discretise

__all__ = ["DesignPlant", "shared_transition"]

#: ``zoh_discretise`` results shared by every plant of the same matrices (a campaign builds a
#: plant per flight, and each flight's dense output asks for the same fractions of Ts again).
_TRANSITIONS: dict[tuple[bytes, bytes, float], tuple[np.ndarray, np.ndarray]] = {}
_TRANSITIONS_MAX = 256


def shared_transition(F: np.ndarray, G: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """``zoh_discretise(F, G, h)``, computed once for every plant of the same matrices (read-only)."""
    shared = (F.tobytes(), G.tobytes(), float(h))  # same matrices, same answer
    pair = _TRANSITIONS.get(shared)
    if pair is None:
        pair = zoh_discretise(F, G, float(h))
        for a in pair:
            a.setflags(write=False)  # shared between plants: nobody may change them
        if len(_TRANSITIONS) >= _TRANSITIONS_MAX:
            _TRANSITIONS.clear()
        _TRANSITIONS[shared] = pair
    return pair


class DesignPlant:
    """Exact zero-order-hold flight of the linear closed loop (the governor's own model).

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
        True: the states it returns are finite (8,) float arrays by construction, so the engine
        does not check them again at every sample.
    """

    name = "design"
    validated_output = True

    def __init__(self, params: QuadrotorParameters, *, wind: Any = None) -> None:
        self.params = params
        self.wind = wind
        F, G = plant_closed_loop(params)
        self._F = F
        # Inputs held over a sample: the reference v, and the wind w when there is one.
        self._inputs = G if wind is None else np.hstack([G, wind_input_matrix(params)])
        self._cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self._Phi, self._Gamma = self.transition(params.Ts)
        self._s = np.zeros(8)
        self._k = 0

    def transition(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """``(Phi, Gamma)`` with ``s(t + h) = Phi s(t) + Gamma u`` (exact ZOH over ``h`` s).

        ``u = v`` (2,) in still air, ``u = [v, w]`` (4,) with a wind.
        """
        key = float(h)
        if key not in self._cache:
            self._cache[key] = shared_transition(self._F, self._inputs, key)
        return self._cache[key]

    def reset(self, s0: np.ndarray) -> np.ndarray:
        """Start at ``s0`` (8,) at t = 0; the measured state is the state itself."""
        s0 = np.asarray(s0, dtype=float)
        if s0.shape != (8,):
            raise ConfigError(f"'s0' must have shape (8,), got {s0.shape}.")
        self._s = s0.copy()
        self._k = 0
        return self._s.copy()

    def advance(self, v: np.ndarray, Ts: float) -> np.ndarray:
        """Exact step over ``Ts`` s with ``v`` (2,) (and the wind at the step's start) held."""
        Phi, Gamma = (self._Phi, self._Gamma) if Ts == self.params.Ts else self.transition(Ts)
        if self.wind is None:
            self._s = Phi @ self._s + Gamma @ v
        else:
            u = np.concatenate([v, self.wind.velocity(self._k * self.params.Ts)])
            self._s = Phi @ self._s + Gamma @ u
        self._k += 1
        return self._s

    def record(self, S: np.ndarray, V: np.ndarray) -> FlightRecord:
        """Rotor thrusts of Eq. (34) at the samples, and the exact states between them."""
        S = np.asarray(S, dtype=float)
        V = np.asarray(V, dtype=float)
        params, Ts = self.params, self.params.Ts
        wind = wind_fields(self.wind, S.shape[0], Ts)
        W = wind.get("wind")
        if W is not None:  # the design plant flies the wind held at the samples
            wind["max_wind_mps"] = float(np.max(np.abs(W), initial=0.0))
        U = V if W is None else np.hstack([V, W])

        def intersample(frac: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            pairs = [self.transition(f * Ts) for f in np.asarray(frac, dtype=float)]
            Phi = np.stack([p[0] for p in pairs])  # (n_sub, 8, 8)
            Gam = np.stack([p[1] for p in pairs])  # (n_sub, 8, inputs)
            states = np.einsum("jab,kb->kja", Phi, S) + np.einsum("jab,kb->kja", Gam, U)
            held = None if W is None else W[:, None, :]
            return states, rotor_thrusts(params, states, V[:, None, :], held)

        return FlightRecord(thrusts=rotor_thrusts(params, S, V, W), intersample=intersample, **wind)
