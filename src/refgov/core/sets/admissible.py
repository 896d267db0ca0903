"""An admissible set together with what it was computed for.

A maximal output admissible set is only meaningful with the system it belongs to: the lift
``Z = basis.lift(z)``, the dynamics ``Z+ = Phi Z``, and for a reference governor the positions of
the reference coordinates in ``z`` and their fallback ``v+ = decay v``. :class:`AdmissibleSet`
keeps them in one object, so that a governor built from it (``PolynomialReferenceGovernor.
from_set``) cannot be handed mismatched pieces.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from refgov.base import constants
from refgov.base.errors import ConfigError
from refgov.core.monomials import MonomialBasis
from refgov.core.sets.polyhedron import Polyhedron
from refgov.core.sets.rows import normalise_rows

__all__ = ["AdmissibleSet", "content_digest"]

#: Rows whose 2-norm is 1 to this (a few rounding errors) count as unit already.
_UNIT_TOL = 8.0 * np.finfo(float).eps

#: Decimals to which :func:`content_digest` rounds the unit rows and their bounds.
DIGEST_DECIMALS = 12


def content_digest(H: Any, h: Any, exponents: Any, reference_index: Sequence[int],
                   decay: Any) -> str:
    """SHA-256 of a set's content: its rows, in their order, rounded canonically.

    The rows are scaled to unit 2-norm and, with their bounds, rounded to
    :data:`DIGEST_DECIMALS` decimals (``-0`` read as ``0``); the digest covers them, the lifted
    coordinates' exponents, the reference positions and the decay. Two sets with the same digest
    have the same rows in the same order to ``1e-12``; the same design computed on any machine
    has the same digest (its rows are the same bits, :mod:`refgov.core.reproducible`). Beside the
    fingerprint of a design's inputs, it says what the design produced: a changed digest under
    an unchanged fingerprint is a changed program.

    Parameters
    ----------
    H, h : array_like, shapes (m, N) and (m,)
    exponents : array_like of int, shape (N, n)
    reference_index : sequence of int
    decay : float or array_like

    Returns
    -------
    str
        64 hexadecimal digits.
    """
    rows = normalise_rows(H, h)
    parts = [
        np.round(rows.H, DIGEST_DECIMALS) + 0.0,
        np.round(rows.h, DIGEST_DECIMALS) + 0.0,
        np.asarray(decay, dtype=np.float64).reshape(-1),
    ]
    digest = hashlib.sha256()
    digest.update(f"refgov set {rows.H.shape[0]}x{rows.H.shape[1]} ".encode())
    digest.update(np.ascontiguousarray(exponents, dtype="<i8").tobytes())
    digest.update(np.asarray(reference_index, dtype="<i8").tobytes())
    for part in parts:
        digest.update(np.ascontiguousarray(part, dtype="<f8").tobytes())
    return digest.hexdigest()


@dataclass(frozen=True, eq=False)
class AdmissibleSet:
    """``{Z : H Z <= h}`` over the lifted state ``Z = basis.lift(z)``, invariant for ``Z+ = Phi Z``.

    Parameters
    ----------
    H, h : array_like, shapes (m, N) and (m,)
        The rows; normalised to unit norm on construction (zero rows that always hold dropped).
    basis : MonomialBasis
        The ``N`` monomials over the ``n`` coordinates of ``z``.
    dynamics : array_like, shape (N, N)
        ``Phi``, with ``lift(A z) = Phi lift(z)`` (``refgov.core.lifting.lifted_dynamics``).
    reference_index : sequence of int
        Positions of the reference coordinates ``v`` in ``z`` (empty: no reference).
    decay : float or sequence of float
        The fallback ``v+ = decay v`` the dynamics hold for the references (one value, or one
        per reference). Checked against ``dynamics`` when the basis holds the references'
        degree-1 monomials.
    name : str
        A label (``"Z1"``, ``"Z"``, ...).
    t_star : int
        Finite-determination index of the computation (-1 if unknown).
    rows_total : int
        Rows held during the iteration, before the final redundancy removal (-1 if unknown).
    seconds : float
        Wall time of the computation, s (NaN if unknown).

    Raises
    ------
    ConfigError
        If the pieces do not fit together (shapes, indices, a decay the dynamics do not have).
    """

    H: NDArray[np.float64]
    h: NDArray[np.float64]
    basis: MonomialBasis
    dynamics: NDArray[np.float64]
    reference_index: tuple[int, ...] = ()
    decay: tuple[float, ...] = ()
    name: str = ""
    t_star: int = -1
    rows_total: int = -1
    seconds: float = math.nan

    def __post_init__(self) -> None:
        if not isinstance(self.basis, MonomialBasis):
            raise ConfigError("basis must be a MonomialBasis")
        size, n = self.basis.size, self.basis.n_vars
        rows = normalise_rows(self.H, self.h, width=size)
        if rows.empty:
            raise ConfigError("the admissible set is empty: a zero row has a negative bound")
        given = np.asarray(self.H, dtype=np.float64)
        if rows.index.size == given.shape[0] and np.all(
            np.abs(np.linalg.norm(given, axis=1) - 1.0) <= _UNIT_TOL
        ):
            # Rows that are unit already are kept bit for bit: normalising in floating point is
            # not idempotent, and a stored, reloaded or re-wrapped set must not change.
            rows = rows._replace(H=given.copy(), h=np.asarray(self.h, dtype=np.float64).reshape(-1).copy())
        dynamics = np.array(self.dynamics, dtype=np.float64)
        if dynamics.shape != (size, size) or not np.all(np.isfinite(dynamics)):
            raise ConfigError(f"dynamics must be a finite ({size}, {size}) matrix, got {dynamics.shape}")
        references = tuple(int(i) for i in self.reference_index)
        if len(set(references)) != len(references) or any(not 0 <= i < n for i in references):
            raise ConfigError(f"reference_index must be distinct indices in [0, {n}), got {references}")
        given = np.atleast_1d(np.asarray(self.decay, dtype=float))
        if references and given.size == 0:
            raise ConfigError("a set with reference coordinates needs their decay")
        try:
            decay = np.broadcast_to(given, (len(references),)) if references else given[:0]
        except ValueError:
            raise ConfigError(
                f"decay must be one value or one per reference ({len(references)}), got {given.size}"
            ) from None
        if not np.all(np.isfinite(decay)):
            raise ConfigError("decay must be finite")
        for array in (rows.H, rows.h, dynamics):
            array.setflags(write=False)
        set_ = object.__setattr__
        set_(self, "H", rows.H)
        set_(self, "h", rows.h)
        set_(self, "dynamics", dynamics)
        set_(self, "reference_index", references)
        set_(self, "decay", tuple(float(d) for d in decay))
        set_(self, "t_star", int(self.t_star))
        set_(self, "rows_total", int(self.rows_total))
        set_(self, "seconds", float(self.seconds))
        self._check_decay()

    def _check_decay(self) -> None:
        """The dynamics must map each reference's degree-1 coordinate to ``decay`` times itself."""
        for r, d in zip(self.reference_index, self.decay):
            exponent = np.zeros(self.basis.n_vars, dtype=int)
            exponent[r] = 1
            if tuple(exponent) not in self.basis:
                continue
            j = self.basis.index(tuple(exponent))
            expected = np.zeros(self.dim)
            expected[j] = d
            if not np.allclose(self.dynamics[j], expected, rtol=1e-12, atol=1e-12):
                raise ConfigError(
                    f"the dynamics do not hold reference {r} at v+ = {d:g} v "
                    f"(its row is {self.dynamics[j, j]:g} on itself): set and decay do not match"
                )

    # ------------------------------------------------------------------ properties
    @property
    def dim(self) -> int:
        """Number of lifted coordinates ``N``."""
        return int(self.basis.size)

    @property
    def rows(self) -> int:
        """Number of rows ``m``."""
        return int(self.H.shape[0])

    @property
    def n_vars(self) -> int:
        """Number of coordinates ``n`` of ``z``."""
        return int(self.basis.n_vars)

    @property
    def exponents(self) -> NDArray[np.int64]:
        """(N, n) exponents of the lifted coordinates over ``z``."""
        return np.array(self.basis.exponents)

    @property
    def polyhedron(self) -> Polyhedron:
        """The set as a :class:`~refgov.core.sets.polyhedron.Polyhedron` of the lifted space."""
        return Polyhedron(self.H, self.h)

    def lift(self, z: Any) -> NDArray[np.float64]:
        """``basis.lift(z)`` for ``z`` of shape (n,) or (..., n).

        Parameters
        ----------
        z : array_like, shape (n,) or (..., n)
            Point(s) of the ``n`` coordinates of the basis.
        """
        return self.basis.lift(z)

    def contains(self, z: Any, tol: float = constants.MEMBERSHIP_TOL) -> bool | NDArray[np.bool_]:
        """Whether the point(s) ``z`` (shape (..., n)) lift into the set (``H Z <= h + tol``).

        Parameters
        ----------
        z : array_like, shape (n,) or (..., n)
            Point(s), lifted with the set's basis.
        tol : float, default ``constants.MEMBERSHIP_TOL``
            Allowed excess per (unit-norm) row.
        """
        inside = np.all(self.lift(z) @ self.H.T <= self.h + tol, axis=-1)
        return bool(inside) if np.ndim(inside) == 0 else inside

    def contains_lifted(self, Z: Any, tol: float = constants.MEMBERSHIP_TOL) -> bool | NDArray[np.bool_]:
        """Whether lifted point(s) ``Z`` (shape (..., N)) lie in the set.

        Parameters
        ----------
        Z : array_like, shape (N,) or (..., N)
            Lifted point(s).
        tol : float, default ``constants.MEMBERSHIP_TOL``
            Allowed excess per (unit-norm) row.
        """
        inside = np.all(np.asarray(Z) @ self.H.T <= self.h + tol, axis=-1)
        return bool(inside) if np.ndim(inside) == 0 else inside

    def digest(self) -> str:
        """:func:`content_digest` of the rows, the lifting, the references and their decay."""
        return content_digest(self.H, self.h, self.exponents, self.reference_index, self.decay)

    def summary(self) -> dict[str, Any]:
        """``dim``, ``t_star``, ``rows``, ``rows_total``, ``seconds`` and ``digest``."""
        return {
            "dim": self.dim,
            "t_star": self.t_star,
            "rows": self.rows,
            "rows_total": self.rows_total,
            "seconds": round(self.seconds, 4),
            "digest": self.digest(),
        }

    def __repr__(self) -> str:
        return (
            f"AdmissibleSet({self.name or 'unnamed'}: {self.rows} rows over {self.dim} lifted "
            f"coordinates of {self.n_vars} variables, references {list(self.reference_index)}, "
            f"decay {list(self.decay)}, t* = {self.t_star})"
        )

    @classmethod
    def from_rows(
        cls,
        H: Any,
        h: Any,
        basis: MonomialBasis,
        dynamics: Any,
        reference_index: Sequence[int] = (),
        decay: float | Sequence[float] = (),
        **info: Any,
    ) -> AdmissibleSet:
        """Build one from plain arrays (``info``: ``name``, ``t_star``, ``rows_total``, ``seconds``).

        Parameters
        ----------
        H, h : array_like, shapes (m, N) and (m,)
            The rows ``H Z <= h``.
        basis : MonomialBasis
            The lift.
        dynamics : array_like, shape (N, N)
            The lifted dynamics ``Phi``.
        reference_index : sequence of int, default ()
            Positions of the reference coordinates in ``z``.
        decay : float or sequence of float, default ()
            The references' fallback decay.
        **info
            ``name``, ``t_star``, ``rows_total`` and ``seconds``, as for the class.
        """
        return cls(np.asarray(H, dtype=float), np.asarray(h, dtype=float), basis,
                   np.asarray(dynamics, dtype=float), tuple(reference_index),
                   tuple(np.atleast_1d(np.asarray(decay, dtype=float)).tolist()), **info)
