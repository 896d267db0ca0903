"""Immutable H-representation polyhedra ``{x : H x <= h}``."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import linear_sum_assignment

from refgov.base import constants
from refgov.base.errors import ConfigError, EmptySetError, UnboundedSetError
from refgov.core.sets import lp
from refgov.core.sets.redundancy import RedundancyMethod, remove_redundant_rows
from refgov.core.sets.rows import normalise_rows

__all__ = ["Polyhedron", "box"]


#: Elements of the largest temporary array built by :meth:`Polyhedron.same_representation`.
_COMPARE_BLOCK_ELEMENTS = 1 << 20

class Polyhedron:
    """The polyhedron ``{x in R^n : H x <= h}``, stored with rows of unit 2-norm.

    On construction every row is scaled to unit 2-norm. Zero rows ``0 x <= h_i`` are dropped when
    ``h_i >= 0`` (they always hold); if one has ``h_i < 0`` the set is empty and is stored as the
    single contradictory row ``0 x <= -1``. The arrays are read-only.

    Parameters
    ----------
    H : array_like, shape (m, n)
        Constraint matrix (``m`` may be 0: the whole space; pass ``dim`` then).
    h : array_like, shape (m,)
        Right-hand side.
    dim : int, optional
        Dimension, needed only when ``H`` has no rows.
    """

    __slots__ = ("_H", "_h", "_dim", "_trivially_empty")

    def __init__(self, H: ArrayLike, h: ArrayLike, *, dim: int | None = None) -> None:
        H_arr = np.asarray(H, dtype=np.float64)
        if H_arr.size == 0:
            if dim is None:
                dim = H_arr.shape[1] if H_arr.ndim == 2 else None
            if dim is None:
                raise ConfigError("a polyhedron without rows needs dim")
            H_arr = np.zeros((0, dim))
        if H_arr.ndim != 2:
            raise ConfigError(f"H must be a matrix, got shape {H_arr.shape}")
        Hn, hn, _, infeasible = normalise_rows(H_arr, h)
        self._dim = int(H_arr.shape[1])
        self._trivially_empty = infeasible
        if infeasible:
            Hn, hn = np.zeros((1, self._dim)), np.array([-1.0])
        Hn.setflags(write=False)
        hn.setflags(write=False)
        self._H: NDArray[np.float64] = Hn
        self._h: NDArray[np.float64] = hn

    # ------------------------------------------------------------------ basic properties
    @property
    def H(self) -> NDArray[np.float64]:
        """Normalised constraint matrix (read-only)."""
        return self._H

    @property
    def h(self) -> NDArray[np.float64]:
        """Normalised right-hand side (read-only)."""
        return self._h

    @property
    def dim(self) -> int:
        """Dimension of the ambient space."""
        return self._dim

    @property
    def n_rows(self) -> int:
        """Number of stored inequalities."""
        return int(self._H.shape[0])

    def __repr__(self) -> str:
        return f"Polyhedron(dim={self.dim}, n_rows={self.n_rows})"

    # ------------------------------------------------------------------ membership, LPs
    def contains(
        self, x: ArrayLike, tol: float = constants.MEMBERSHIP_TOL
    ) -> bool | NDArray[np.bool_]:
        """Whether ``x`` (shape (n,)) or each row of ``x`` (shape (k, n)) lies in the set.

        A point belongs if ``H x - h <= tol`` row-wise (rows normalised, so ``tol`` is a distance).

        Parameters
        ----------
        x : array_like, shape (n,) or (k, n)
            The point, or one point per row.
        tol : float, default ``constants.MEMBERSHIP_TOL``
            Allowed excess per (unit-norm) row, a distance.
        """
        pts = np.asarray(x, dtype=np.float64)
        if pts.shape[-1] != self.dim or pts.ndim > 2:
            raise ConfigError(f"expected points of dimension {self.dim}, got shape {pts.shape}")
        slack = pts @ self._H.T - self._h
        inside = np.all(slack <= tol, axis=-1)
        return bool(inside) if pts.ndim == 1 else inside

    def support(self, c: ArrayLike) -> float:
        """Support function ``max c x`` over the set.

        Parameters
        ----------
        c : array_like, shape (n,)
            The direction.

        Raises
        ------
        UnboundedSetError
            If ``c x`` is unbounded above on the set.
        EmptySetError
            If the set is empty.
        """
        res = lp.maximise(c, self._H, self._h, allow_unbounded=True, allow_infeasible=True)
        if res.status == "unbounded":
            raise UnboundedSetError("the support function is unbounded in this direction")
        if res.status == "infeasible":
            raise EmptySetError("support function of an empty polyhedron")
        return res.value

    def central_partners(self) -> NDArray[np.intp] | None:
        """For a representation symmetric about the origin, each row's mirror: ``partner[i] = j``
        with ``H_j = -H_i`` and ``h_j = h_i`` bit for bit; None if some row has no mirror.

        The set is then centrally symmetric, so ``max c x = max -c x`` over it: an LP solved for
        a row answers for its mirror too (exactly, in exact arithmetic; the bits are a decision
        of this representation, the same on every machine).

        Returns
        -------
        numpy.ndarray of int, shape (m,), or None
        """
        keys = {(self._H[i] + 0.0).tobytes() + self._h[i:i + 1].tobytes(): i for i in range(self.n_rows)}
        partner = np.empty(self.n_rows, dtype=np.intp)
        for i in range(self.n_rows):
            j = keys.get((-self._H[i] + 0.0).tobytes() + self._h[i:i + 1].tobytes())
            if j is None or j == i:
                return None
            partner[i] = j
        return partner

    def coordinate_bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Tightest box ``lo <= x <= hi`` around the set (2 * dim LPs on one model).

        Raises
        ------
        UnboundedSetError
            If a coordinate is unbounded.
        EmptySetError
            If the set is empty.
        """
        eye = np.eye(self.dim)
        results = lp.maximise_each(
            np.vstack([eye, -eye]), self._H, self._h, allow_unbounded=True, allow_infeasible=True
        )
        if any(r.status == "infeasible" for r in results):
            raise EmptySetError("bounds of an empty polyhedron")
        if any(r.status == "unbounded" for r in results):
            raise UnboundedSetError("the polyhedron is unbounded")
        values = np.array([r.value for r in results])
        return -values[self.dim :], values[: self.dim]

    def bounding_box(self) -> Polyhedron:
        """The tightest axis-aligned box containing the set, as a polyhedron."""
        lo, hi = self.coordinate_bounds()
        return box(lo, hi)

    def is_empty(self) -> bool:
        """Whether the set is empty (one feasibility LP)."""
        if self._trivially_empty:
            return True
        res = lp.maximise(np.zeros(self.dim), self._H, self._h, allow_infeasible=True)
        return res.status == "infeasible"

    def is_bounded(self) -> bool:
        """Whether the set is bounded.

        A non-empty ``{H x <= h}`` is bounded iff its recession cone ``{d : H d <= 0}`` is ``{0}``,
        i.e. iff ``rank H = n`` and some ``y > 0`` has ``H' y = 0`` (Stiemke); ``y >= 1`` is
        checked by one LP. An empty set is bounded.
        """
        if self.is_empty():
            return True
        if self.n_rows < self.dim + 1 or np.linalg.matrix_rank(self._H) < self.dim:
            return False
        m = self.n_rows
        HT = self._H.T
        res = lp.maximise(
            np.zeros(m),
            np.vstack([HT, -HT]),
            np.zeros(2 * self.dim),
            bounds=(np.ones(m), np.full(m, np.inf)),
            allow_infeasible=True,
        )
        return res.status == "optimal"

    def chebyshev_centre(
        self, max_radius: float = np.inf
    ) -> tuple[NDArray[np.float64], float]:
        """Centre and radius of the largest ball in the set (radius capped at ``max_radius``).

        Parameters
        ----------
        max_radius : float, default inf
            Cap on the radius (makes the LP bounded for an unbounded set).

        Raises
        ------
        EmptySetError
            If the set is empty.
        UnboundedSetError
            If the set holds balls of any radius and ``max_radius`` is infinite.
        """
        if self._trivially_empty:
            raise EmptySetError("Chebyshev centre of an empty polyhedron")
        n = self.dim
        G = np.hstack([self._H, np.ones((self.n_rows, 1))])  # rows have unit norm
        c = np.zeros(n + 1)
        c[-1] = 1.0
        lo = np.full(n + 1, -np.inf)
        hi = np.full(n + 1, np.inf)
        lo[-1], hi[-1] = 0.0, max_radius
        res = lp.maximise(
            c, G, self._h, bounds=(lo, hi), allow_unbounded=True, allow_infeasible=True
        )
        if res.status == "infeasible":
            raise EmptySetError("Chebyshev centre of an empty polyhedron")
        if res.status == "unbounded":
            raise UnboundedSetError("the polyhedron contains balls of any radius")
        assert res.x is not None
        return res.x[:n], float(res.x[n])

    def interior_point(self) -> NDArray[np.float64]:
        """A point of the interior (the Chebyshev centre, radius capped at 1 for unbounded sets).

        Raises
        ------
        EmptySetError
            If the set is empty or has an empty interior.
        """
        centre, radius = self.chebyshev_centre(max_radius=1.0)
        if radius <= constants.MEMBERSHIP_TOL:
            raise EmptySetError("the polyhedron has an empty interior")
        return centre

    # ------------------------------------------------------------------ constructions
    def minimal(self, method: RedundancyMethod = "daqp") -> Polyhedron:
        """The same set without redundant rows (see :func:`remove_redundant_rows`).

        Parameters
        ----------
        method : {"daqp", "lp"}, default "daqp"
            As for :func:`~refgov.core.sets.redundancy.remove_redundant_rows`.
        """
        if self._trivially_empty:
            return self
        keep = remove_redundant_rows(self._H, self._h, method)
        return Polyhedron(self._H[keep], self._h[keep], dim=self.dim)

    def intersect(self, other: Polyhedron) -> Polyhedron:
        """The intersection (rows stacked, not reduced).

        Parameters
        ----------
        other : Polyhedron
            A set of the same dimension.
        """
        if other.dim != self.dim:
            raise ConfigError(f"dimensions differ: {self.dim} and {other.dim}")
        return Polyhedron(
            np.vstack([self._H, other._H]), np.concatenate([self._h, other._h]), dim=self.dim
        )

    # ------------------------------------------------------------------ comparisons
    def same_representation(
        self, other: Polyhedron, *, rtol: float = 1e-6, atol: float = 1e-8
    ) -> bool:
        """Whether both store the same rows up to order and positive scaling.

        Rows are already normalised; they are matched one to one (an optimal assignment, so no
        sorting ties) and a match needs ``|a - a'| <= atol`` entry-wise and
        ``|b - b'| <= atol + rtol |b|``. Meaningful for minimal representations.

        Parameters
        ----------
        other : Polyhedron
            The set to compare with.
        rtol, atol : float, defaults 1e-6 and 1e-8
            Relative tolerance on the bounds; absolute tolerance on the row entries and the bounds.
        """
        if other.dim != self.dim or other.n_rows != self.n_rows:
            return False
        if self.n_rows == 0:
            return True
        # Entry-wise distances, a block of rows at a time: the (m, m, n) difference in one go
        # took 770 MB for the 1,479 rows of the 44-dim lifted set.
        m = self.n_rows
        da = np.empty((m, m))
        block = max(1, _COMPARE_BLOCK_ELEMENTS // max(1, m * self.dim))
        for lo in range(0, m, block):
            diff = self._H[lo : lo + block, None, :] - other._H[None, :, :]
            da[lo : lo + block] = np.max(np.abs(diff), axis=2)
        da /= atol
        scale = atol + rtol * np.maximum(np.abs(self._h)[:, None], np.abs(other._h)[None, :])
        db = np.abs(self._h[:, None] - other._h[None, :]) / scale
        cost = np.maximum(da, db)
        rows, cols = linear_sum_assignment(cost)
        return bool(np.all(cost[rows, cols] <= 1.0))

    def contains_set(self, other: Polyhedron, tol: float = constants.REDUNDANCY_TOL) -> bool:
        """Whether ``other`` is a subset of this set (one support LP per row of this set).

        Parameters
        ----------
        other : Polyhedron
            A set of the same dimension.
        tol : float, default ``constants.REDUNDANCY_TOL``
            Allowed excess of a row's maximum over ``other`` above its bound.
        """
        if other.dim != self.dim:
            raise ConfigError(f"dimensions differ: {self.dim} and {other.dim}")
        if other.is_empty():
            return True
        if self.n_rows == 0:
            return True
        # max of each row of this set over ``other``
        results = lp.maximise_each(self._H, other._H, other._h, allow_unbounded=True)
        values = np.array([r.value for r in results])
        return bool(np.all(values <= self._h + tol))

    def same_set_as(self, other: Polyhedron, tol: float = constants.REDUNDANCY_TOL) -> bool:
        """Whether both describe the same set (mutual containment, by LP; any representation).

        Parameters
        ----------
        other : Polyhedron
            A set of the same dimension.
        tol : float, default ``constants.REDUNDANCY_TOL``
            As for :meth:`contains_set`, in both directions.
        """
        return self.contains_set(other, tol) and other.contains_set(self, tol)


def box(lo: ArrayLike, hi: ArrayLike) -> Polyhedron:
    """The box ``{x : lo <= x <= hi}`` (entries may be infinite: that side is left open).

    Parameters
    ----------
    lo, hi : array_like, shape (n,)
        Lower and upper bounds of each coordinate (``-inf``/``inf``: that side open).
    """
    lo_arr = np.asarray(lo, dtype=np.float64).ravel()
    hi_arr = np.asarray(hi, dtype=np.float64).ravel()
    if lo_arr.shape != hi_arr.shape:
        raise ConfigError("lo and hi must have the same shape")
    n = lo_arr.size
    eye = np.eye(n)
    H = np.vstack([eye, -eye])
    h = np.concatenate([hi_arr, -lo_arr])
    finite = np.isfinite(h)
    return Polyhedron(H[finite], h[finite], dim=n)
