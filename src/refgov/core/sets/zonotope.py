"""Zonotopes ``{c + G xi : ||xi||_inf <= 1}``: the disturbance sets of the robust sets.

A zonotope is the image of the unit box under an affine map. Everything the robust admissible
sets need is closed form:

- support function ``h(d) = max_{x in Z} d.x = d.c + ||G^T d||_1`` (the maximising ``xi`` is
  ``sign(G^T d)``);
- radius vector ``rad(Z)_j = max_{x in Z} |x_j| = |c_j| + sum_l |G_jl|`` (the support in
  ``+-e_j``), and interval hull ``c +- (sum_l |G_jl|)``;
- linear image ``M Z = {M c + M G xi}`` and Minkowski sum
  ``Z1 + Z2 = {c1 + c2 + [G1 G2] xi}`` (generators concatenated), both exact.

A box ``lo <= x <= hi`` is the zonotope with centre ``(lo + hi)/2`` and generators
``diag((hi - lo)/2)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from refgov.base.errors import ConfigError
from refgov.core.reproducible import matmul

__all__ = ["Zonotope"]


def _finite_array(value: Any, name: str, ndim: int) -> NDArray[np.float64]:
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{name} must be a real array: {exc}") from exc
    if array.ndim != ndim:
        raise ConfigError(f"{name} must be {ndim}-dimensional, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ConfigError(f"{name} has non-finite entries")
    return array


@dataclass(frozen=True, eq=False)
class Zonotope:
    """The zonotope ``{center + generators @ xi : ||xi||_inf <= 1}`` in ``R^n``.

    Parameters
    ----------
    center : array_like, shape (n,)
        Centre ``c`` (same unit as the points of the set).
    generators : array_like, shape (n, p)
        Generator matrix ``G``, one generator per column; ``p`` may be 0 (a single point).

    Raises
    ------
    ConfigError
        If the shapes disagree, ``n == 0``, or an entry is not finite.

    Notes
    -----
    Immutable: both arrays are read-only copies.
    """

    center: NDArray[np.float64]
    generators: NDArray[np.float64]

    def __post_init__(self) -> None:
        center = _finite_array(self.center, "zonotope center", 1)
        if center.size == 0:
            raise ConfigError("zonotope center must have at least one entry")
        generators = _finite_array(self.generators, "zonotope generators", 2)
        if generators.size == 0:
            generators = generators.reshape(center.size, 0)
        if generators.shape[0] != center.size:
            raise ConfigError(
                f"zonotope generators must have {center.size} rows (the dimension of the "
                f"center), got shape {generators.shape}"
            )
        center.setflags(write=False)
        generators.setflags(write=False)
        object.__setattr__(self, "center", center)
        object.__setattr__(self, "generators", generators)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_box(cls, lower: ArrayLike, upper: ArrayLike) -> Zonotope:
        """The box ``lower <= x <= upper`` (finite bounds), one generator per coordinate.

        Parameters
        ----------
        lower, upper : array_like, shape (n,)
            Finite bounds, ``lower <= upper``.

        Raises
        ------
        ConfigError
            If the bounds have different shapes, are not finite, or ``lower > upper``.
        """
        lo = _finite_array(np.ravel(np.asarray(lower, dtype=np.float64)), "box lower bound", 1)
        hi = _finite_array(np.ravel(np.asarray(upper, dtype=np.float64)), "box upper bound", 1)
        if lo.shape != hi.shape:
            raise ConfigError(f"box bounds differ in shape: {lo.shape} and {hi.shape}")
        if np.any(lo > hi):
            raise ConfigError("box lower bound above upper bound")
        return cls((lo + hi) / 2.0, np.diag((hi - lo) / 2.0))

    @classmethod
    def origin(cls, dim: int) -> Zonotope:
        """The single point ``0`` of ``R^dim`` (no generators): no disturbance.

        Parameters
        ----------
        dim : int
            The dimension, ``>= 1``.
        """
        if int(dim) < 1:
            raise ConfigError(f"zonotope dimension must be >= 1, got {dim!r}")
        return cls(np.zeros(int(dim)), np.zeros((int(dim), 0)))

    # ------------------------------------------------------------------ properties
    @property
    def dim(self) -> int:
        """Dimension ``n`` of the ambient space."""
        return int(self.center.size)

    @property
    def n_generators(self) -> int:
        """Number of generators ``p``."""
        return int(self.generators.shape[1])

    def __repr__(self) -> str:
        return f"Zonotope(dim={self.dim}, n_generators={self.n_generators})"

    # ------------------------------------------------------------------ functionals
    def support(self, directions: ArrayLike) -> float | NDArray[np.float64]:
        """Support function ``h(d) = max_{x in Z} d.x = d.c + ||G^T d||_1``.

        Parameters
        ----------
        directions : array_like, shape (n,) or (m, n)
            One direction, or one per row.

        Returns
        -------
        float or numpy.ndarray, shape (m,)
        """
        D = np.asarray(directions, dtype=np.float64)
        if D.shape[-1:] != (self.dim,) or D.ndim > 2:
            raise ConfigError(f"directions must have shape ({self.dim},) or (m, {self.dim}), "
                              f"got {D.shape}")
        values = matmul(D, self.center) + np.abs(matmul(D, self.generators)).sum(axis=-1)
        return float(values) if D.ndim == 1 else values

    def radius(self) -> NDArray[np.float64]:
        """Radius vector ``rad(Z)_j = max_{x in Z} |x_j| = |c_j| + sum_l |G_jl|``."""
        return np.abs(self.center) + np.abs(self.generators).sum(axis=1)

    def interval_hull(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Tightest box ``lo <= x <= hi`` around the set: ``c -+ sum_l |G_jl|``."""
        half = np.abs(self.generators).sum(axis=1)
        return self.center - half, self.center + half

    # ------------------------------------------------------------------ constructions
    def linear_map(self, matrix: ArrayLike) -> Zonotope:
        """The image ``M Z = {M x : x in Z}`` (exact).

        Parameters
        ----------
        matrix : array_like, shape (k, n)
        """
        M = np.atleast_2d(np.asarray(matrix, dtype=np.float64))
        if M.ndim != 2 or M.shape[1] != self.dim:
            raise ConfigError(f"the map must have {self.dim} columns, got shape {M.shape}")
        return Zonotope(matmul(M, self.center), matmul(M, self.generators))

    def __add__(self, other: object) -> Zonotope:
        """Minkowski sum: centres added, generators concatenated (exact)."""
        if not isinstance(other, Zonotope):
            return NotImplemented
        if other.dim != self.dim:
            raise ConfigError(f"cannot add zonotopes of dimensions {self.dim} and {other.dim}")
        return Zonotope(self.center + other.center,
                        np.hstack([self.generators, other.generators]))

    def scaled(self, factor: float) -> Zonotope:
        """The set scaled about the origin: ``s Z = {s x : x in Z}`` (centre scaled too).

        Parameters
        ----------
        factor : float
            The scale ``s`` (finite; negative mirrors the set).
        """
        s = float(factor)
        if not np.isfinite(s):
            raise ConfigError(f"scale factor must be finite, got {factor!r}")
        return Zonotope(s * self.center, s * self.generators)
