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

from refgov.base.errors import ConfigError
from refgov.base.validate import finite_number

__all__ = ["FlatOutput", "Trajectory", "VerticalOutput", "is_spatial", "vertical_reference", "segment_lengths"]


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


def segment_lengths(points: np.ndarray) -> np.ndarray:
    """Straight-line distances between consecutive points ``(n, 2)`` or ``(n, 3)``, m, shape (n - 1,).

    ``hypot(hypot(dx, dy), dz)``: for planar points exactly ``hypot(dx, dy)``.
    """
    diff = np.diff(np.asarray(points, dtype=float), axis=0)
    lengths = np.hypot(diff[:, 0], diff[:, 1])
    if diff.shape[1] == 3:
        lengths = np.hypot(lengths, diff[:, 2])
    return lengths


class _SpatialPath:
    """``flat``, ``vertical`` and ``dimension`` of a path whose :meth:`_full` has 2 or 3 columns."""

    def _full(self, t: np.ndarray) -> FlatOutput:  # pragma: no cover - implemented by the paths
        raise NotImplementedError

    @property
    def dimension(self) -> int:
        """2 for planar points ``[x, y]``, 3 for spatial ones ``[x, y, z]``."""
        return int(self._columns)  # type: ignore[attr-defined]

    def flat(self, t: float | np.ndarray) -> FlatOutput:
        """Sample the planar part ``(x_c, y_c)`` at ``t`` (s); see :class:`Trajectory`."""
        full = self._full(np.asarray(t, dtype=float))
        if self.dimension == 2:
            return full
        return FlatOutput(*(a[..., :2] for a in full.as_array()))

    def vertical(self, t: float | np.ndarray) -> VerticalOutput:
        """The altitude ``z_c`` and its derivatives at ``t`` (s), of a spatial path.

        Raises
        ------
        ConfigError
            On a planar path (it has no altitude).
        """
        if self.dimension != 3:
            raise ConfigError("A path through planar [x, y] points has no altitude.")
        full = self._full(np.asarray(t, dtype=float))
        return VerticalOutput(*(a[..., 2] for a in full.as_array()))
