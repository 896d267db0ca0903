"""The design plant: the paper's linear closed loop ``s' = F s + G v``, advanced exactly.

This is the model the sets are computed for (Eqs. 20, 31 with the position integrators 2, 3),
and the default plant of :func:`refgov.simulation.simulate`. A step is one matrix-vector product
with the exact zero-order-hold transition; the rotor thrusts of Eq. (34) and the exact states
between samples are computed for the whole flight at once, in :meth:`DesignPlant.record`.
"""

from __future__ import annotations

import numpy as np

from refgov.errors import ConfigError
from refgov.plants.base import FlightRecord
from refgov.quadrotor.closed_loop import plant_closed_loop
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import rotor_thrusts
from refgov.systems import zoh_discretise

__all__ = ["DesignPlant"]


class DesignPlant:
    """Exact zero-order-hold flight of the linear closed loop (the governor's own model).

    Parameters
    ----------
    params : QuadrotorParameters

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

    def __init__(self, params: QuadrotorParameters) -> None:
        self.params = params
        self._F, self._G = plant_closed_loop(params)
        self._cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self._Phi, self._Gamma = self.transition(params.Ts)
        self._s = np.zeros(8)

    def transition(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """``(Phi, Gamma)`` with ``s(t + h) = Phi s(t) + Gamma v`` (exact ZOH over ``h`` s)."""
        key = float(h)
        if key not in self._cache:
            self._cache[key] = zoh_discretise(self._F, self._G, key)
        return self._cache[key]

    def reset(self, s0: np.ndarray) -> np.ndarray:
        """Start at ``s0`` (8,); the measured state is the state itself."""
        s0 = np.asarray(s0, dtype=float)
        if s0.shape != (8,):
            raise ConfigError(f"'s0' must have shape (8,), got {s0.shape}.")
        self._s = s0.copy()
        return self._s.copy()

    def advance(self, v: np.ndarray, Ts: float) -> np.ndarray:
        """Exact step over ``Ts`` s with ``v`` (2,) held."""
        Phi, Gamma = (self._Phi, self._Gamma) if Ts == self.params.Ts else self.transition(Ts)
        self._s = Phi @ self._s + Gamma @ v
        return self._s

    def record(self, S: np.ndarray, V: np.ndarray) -> FlightRecord:
        """Rotor thrusts of Eq. (34) at the samples, and the exact states between them."""
        S = np.asarray(S, dtype=float)
        V = np.asarray(V, dtype=float)
        params, Ts = self.params, self.params.Ts

        def intersample(frac: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            pairs = [self.transition(f * Ts) for f in np.asarray(frac, dtype=float)]
            Phi = np.stack([p[0] for p in pairs])  # (n_sub, 8, 8)
            Gam = np.stack([p[1] for p in pairs])  # (n_sub, 8, 2)
            states = np.einsum("jab,kb->kja", Phi, S) + np.einsum("jab,kb->kja", Gam, V)
            return states, rotor_thrusts(params, states, V[:, None, :])

        return FlightRecord(thrusts=rotor_thrusts(params, S, V), intersample=intersample)
