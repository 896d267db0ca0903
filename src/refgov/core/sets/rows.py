"""Row normalisation of H-representations ``{x : H x <= h}``: the one implementation.

Every part of refgov that compares, stores or evaluates rows (polyhedra, redundancy removal, the
MOAS loops, the governors) scales them to unit 2-norm first, so that tolerances mean the same
distance everywhere (a normalised row's slack is the Euclidean distance to its hyperplane).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from refgov.base import constants
from refgov.base.errors import ConfigError
from refgov.core.reproducible import row_norms

__all__ = ["NormalisedRows", "normalise_rows"]


class NormalisedRows(NamedTuple):
    """Result of :func:`normalise_rows`.

    Attributes
    ----------
    H, h : numpy.ndarray
        The non-zero rows scaled to unit 2-norm, and their bounds scaled alike.
    index : numpy.ndarray of int
        Positions of these rows in the input.
    empty : bool
        True when a zero row ``0 x <= h_i`` has ``h_i < 0``: the set is empty. Zero rows with
        ``h_i >= 0`` always hold and are dropped.
    """

    H: NDArray[np.float64]
    h: NDArray[np.float64]
    index: NDArray[np.intp]
    empty: bool


def normalise_rows(H: Any, h: Any, *, width: int | None = None) -> NormalisedRows:
    """Scale each row of ``H x <= h`` to unit 2-norm and drop the zero rows.

    A row counts as zero when its norm is at most :data:`refgov.base.constants.ZERO_ROW_TOL`.

    Parameters
    ----------
    H : array_like, shape (m, n)
    h : array_like, shape (m,)
    width : int, optional
        Required number of columns ``n``.

    Returns
    -------
    NormalisedRows

    Raises
    ------
    ConfigError
        On shapes that do not match (or ``width``), or non-finite entries.
    """
    matrix = np.atleast_2d(np.asarray(H, dtype=np.float64))
    vector = np.asarray(h, dtype=np.float64).reshape(-1)
    if matrix.ndim != 2 or matrix.shape[0] != vector.shape[0]:
        raise ConfigError(
            f"H must be (m, n) and h (m,); got H {matrix.shape} and h {vector.shape}"
        )
    if width is not None and matrix.shape[1] != width:
        raise ConfigError(f"H must have {width} columns, got {matrix.shape[1]}")
    if not (np.all(np.isfinite(matrix)) and np.all(np.isfinite(vector))):
        raise ConfigError("H and h must be finite")
    norms = row_norms(matrix)
    nonzero = norms > constants.ZERO_ROW_TOL
    index = np.flatnonzero(nonzero)
    empty = bool(np.any(vector[~nonzero] < 0.0))
    return NormalisedRows(matrix[index] / norms[index, None], vector[index] / norms[index], index, empty)
