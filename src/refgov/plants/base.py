"""The plant protocol of the sample-and-hold engine, and what a plant reports per interval.

A *plant* is what :func:`refgov.simulation.simulate` flies: the governor and the nominal
reference run every ``Ts`` on the state the plant returns, and the plant advances its own
dynamics (with its own inner loop) over each hold interval with the reference ``v`` held.

States exchanged with the engine are always in the engine's convention
``s = [x, y, v_x, theta, q, v_y, phi, p]`` (m, m, m/s, rad, rad/s, m/s, rad, rad/s): world-frame
position and horizontal velocity, ZYX Euler pitch ``theta`` and roll ``phi``, body rates
``q`` (about body y) and ``p`` (about body x) -- what an autopilot measures.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["Plant", "PlantInterval"]


@dataclasses.dataclass
class PlantInterval:
    """What a plant reports about the hold interval ``[t_k, t_k + Ts)`` it has just advanced over.

    Attributes
    ----------
    thrusts : ndarray, shape (4,)
        Rotor thrusts *commanded* by the plant's inner loop at ``t_k`` (from the state at ``t_k``
        and ``v_k``), before saturation, N. This is the quantity judged against the envelope.
    applied : ndarray, shape (4,) or None
        Rotor thrusts actually applied at ``t_k`` (after saturation; for RotorPy the rotor
        thrusts of its motor states), N.
    native_state : ndarray
        The plant's own full state at ``t_k`` (layout documented by the plant).
    dense : callable or None
        ``dense(tau) -> (s, T)`` for offsets ``tau`` (n,) in ``[0, Ts]`` s after ``t_k``: engine
        states (n, 8) and commanded rotor thrusts (n, 4), N, from the plant's dense output.
    substeps : tuple of ndarray or None
        ``(tau (n,), s (n, 8), T (n, 4))`` at the plant's own inner steps strictly inside the
        interval, when it has no dense output but steps finer than ``Ts`` (RotorPy).
    """

    thrusts: np.ndarray
    applied: np.ndarray | None
    native_state: np.ndarray
    dense: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None
    substeps: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None


@runtime_checkable
class Plant(Protocol):
    """What the engine advances between samples (:func:`refgov.simulation.simulate`, ``plant=``).

    Attributes
    ----------
    name : str
        Recorded as :attr:`SimulationResult.plant` and the summary's ``plant`` (``"design"``,
        ``"nonlinear"``, ``"rotorpy"``).
    last_interval : PlantInterval or None, optional
        Set by :meth:`advance` to what happened over the interval just flown. When a plant has
        no such attribute the engine logs the model thrusts of Eq. (34) instead.

    Methods
    -------
    reset(s0) -> s
        Put the plant at engine state ``s0`` (8,) (at rest in the coordinates the engine does not
        see: altitude at its set-point, yaw 0); return the measured state (8,).
    advance(v, Ts) -> s
        Hold the reference ``v = [v_lon, v_lat]`` (m/s) for ``Ts`` s and return the measured state
        (8,) at the end of the interval.
    """

    name: str

    def reset(self, s0: np.ndarray) -> np.ndarray:
        """Start from engine state ``s0``; return the measured state."""
        ...

    def advance(self, v: np.ndarray, Ts: float) -> np.ndarray:
        """Advance over one hold interval with ``v`` held; return the measured state."""
        ...
