"""What a reference trajectory is: :class:`FlatOutput` (a sample and its derivatives) and :class:`Trajectory`.

The tracking references r2 (Eq. 22) and r1 (Eq. 30) need ``x_c, y_c`` and their first four time
derivatives. A trajectory is any object whose ``flat(t)`` returns them as a :class:`FlatOutput`
(the :class:`Trajectory` protocol); the closed curves (:mod:`refgov.quadrotor.trajectories`) and
the open paths (:mod:`refgov.quadrotor.paths`) are its implementations, and their parameters go
through the same number check.

A trajectory that also climbs or descends (a 3-D reference: :mod:`refgov.quadrotor.vertical`,
or waypoints and samples with a ``z``) says so with ``dimension = 3`` and gives its altitude
and its derivatives by ``vertical(t)`` as a :class:`VerticalOutput`, beside the planar
``flat(t)``; :func:`vertical_reference` reads it (None for a planar trajectory).
"""

from __future__ import annotations

import dataclasses
from typing import Protocol, runtime_checkable

import numpy as np

from refgov.base.validate import finite_number

__all__ = ["FlatOutput", "Trajectory", "VerticalOutput", "is_spatial", "vertical_reference"]


@dataclasses.dataclass(frozen=True)
class FlatOutput:
    """A trajectory sampled at time(s) ``t``: position and derivatives, each of shape ``(..., 2)``.

    Attributes
    ----------
    pos : ndarray
        ``[x_c, y_c]``, m.
    d1, d2, d3, d4 : ndarray
        First to fourth time derivatives, m/s, m/s^2, m/s^3, m/s^4.
    """

    pos: np.ndarray
    d1: np.ndarray
    d2: np.ndarray
    d3: np.ndarray
    d4: np.ndarray

    def derivative(self, order: int) -> np.ndarray:
        """Return the derivative of the given order (0 = position), shape ``(..., 2)``."""
        if order not in (0, 1, 2, 3, 4):
            raise ValueError(f"derivative order must be 0..4, got {order!r}")
        return (self.pos, self.d1, self.d2, self.d3, self.d4)[order]

    def as_array(self) -> np.ndarray:
        """All five as one array of shape ``(5, ..., 2)`` (order 0 to 4)."""
        return np.stack([self.pos, self.d1, self.d2, self.d3, self.d4])


@runtime_checkable
class Trajectory(Protocol):
    """A planar reference ``(x_c(t), y_c(t))`` with exact derivatives to the 4th.

    Implementations provide ``flat(t)``, where ``t`` (s) is a scalar or an array of any shape;
    every field of the returned :class:`FlatOutput` then has shape ``t.shape + (2,)``.
    They may also provide ``center`` (m, shape (2,)), the point about which
    :meth:`refgov.flight.simulation.SimulationResult.summary_metrics` measures the mean radius.
    """

    def flat(self, t: float | np.ndarray) -> FlatOutput:
        """Sample the trajectory and its derivatives at ``t`` (s)."""
        ...


def _finite(name: str, value: float) -> float:
    return finite_number(f"Trajectory parameter '{name}'", value)


@dataclasses.dataclass(frozen=True)
class VerticalOutput:
    """A 3-D trajectory's altitude sampled at time(s) ``t``, each field of shape ``t.shape``.

    Attributes
    ----------
    pos : ndarray
        ``z_c``, m (up).
    d1, d2, d3, d4 : ndarray
        ``v_z``, ``a_z`` and the next two derivatives, m/s, m/s^2, m/s^3, m/s^4.
    """

    pos: np.ndarray
    d1: np.ndarray
    d2: np.ndarray
    d3: np.ndarray
    d4: np.ndarray

    def as_array(self) -> np.ndarray:
        """All five as one array of shape ``(5,) + t.shape`` (order 0 to 4)."""
        return np.stack([self.pos, self.d1, self.d2, self.d3, self.d4])


def is_spatial(trajectory: object) -> bool:
    """Whether ``trajectory`` also climbs or descends: ``dimension == 3`` and a ``vertical(t)``."""
    return getattr(trajectory, "dimension", 2) == 3 and callable(getattr(trajectory, "vertical", None))


def vertical_reference(trajectory: object, t: float | np.ndarray) -> VerticalOutput | None:
    """The altitude reference of a 3-D trajectory at ``t`` (s), or None for a planar one."""
    if not is_spatial(trajectory):
        return None
    return trajectory.vertical(np.asarray(t, dtype=float))  # type: ignore[attr-defined]
