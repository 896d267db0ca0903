"""The design plant: the paper's linear closed loop ``s' = F s + G v``, advanced exactly.

This is the model the sets are computed for (Eqs. 20, 31 with the position integrators 2, 3).
:func:`refgov.simulation.simulate` flies it on its own fast path when ``plant`` is None or a
:class:`DesignPlant` of the same parameters; the class exists so that the design model also
satisfies :class:`refgov.plants.base.Plant` and can be stepped and compared on its own.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from refgov.errors import ConfigError
from refgov.plants.base import PlantInterval
from refgov.quadrotor.model import augmented_generator
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import rotor_thrusts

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
    last_interval : PlantInterval or None
        Model thrusts of Eq. (34) at the interval start; exact dense output.
    """

    name = "design"

    def __init__(self, params: QuadrotorParameters) -> None:
        self.params = params
        self._M = augmented_generator(params)
        self._cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self._s = np.zeros(8)
        self.last_interval: PlantInterval | None = None

    def transition(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """``(Phi, Gamma)`` with ``s(t + h) = Phi s(t) + Gamma v`` (one matrix exponential), h in s."""
        key = float(h)
        if key not in self._cache:
            E = expm(self._M * key)
            self._cache[key] = (E[:8, :8], E[:8, 8:])
        return self._cache[key]

    def reset(self, s0: np.ndarray) -> np.ndarray:
        """Start at ``s0`` (8,); the measured state is the state itself."""
        s0 = np.asarray(s0, dtype=float)
        if s0.shape != (8,):
            raise ConfigError(f"'s0' must have shape (8,), got {s0.shape}.")
        self._s = s0.copy()
        self.last_interval = None
        return self._s.copy()

    def advance(self, v: np.ndarray, Ts: float) -> np.ndarray:
        """Exact step over ``Ts`` s with ``v`` (2,) held."""
        v = np.asarray(v, dtype=float)
        s_start = self._s
        Phi, Gam = self.transition(Ts)
        p = self.params

        def dense(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            tau = np.atleast_1d(np.asarray(tau, dtype=float))
            S = np.array([self.transition(h)[0] @ s_start + self.transition(h)[1] @ v for h in tau])
            return S, rotor_thrusts(p, S, v)

        self.last_interval = PlantInterval(
            thrusts=rotor_thrusts(p, s_start, v), applied=None, native_state=s_start.copy(), dense=dense
        )
        self._s = Phi @ s_start + Gam @ v
        return self._s.copy()
