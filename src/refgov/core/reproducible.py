"""Arithmetic whose bits do not depend on the machine: the matrix products of the set design.

A set design must give the same rows, bit for bit, on every machine: its row order drives the C
export's grouping, and its values are the export's tables. NumPy's ``@`` on float arrays calls
the BLAS (OpenBLAS here), whose kernels differ between CPUs and settings
(``OPENBLAS_CORETYPE``, ``OPENBLAS_NUM_THREADS``) in blocking and in fused multiply-adds, so the
same product differs in its last bits from one machine to another; SciPy's ``expm`` and NumPy's
``linalg`` sit on the same BLAS and LAPACK. Through the MOAS loop (hundreds of steps of LPs whose
decisions are taken at a tolerance) those bits became different row orders and different
programs (measured: 320 of the 1,479 rows of ``O_inf,Z`` in another order between two valid
OpenBLAS kernels of one machine).

The functions here compute what their NumPy and SciPy namesakes compute, in a fixed order of
IEEE-754 operations, each rounded on its own (elementwise NumPy ufuncs; no fused multiply-add,
no reassociation), so every machine that rounds IEEE doubles to nearest gives the same bits. No
kept library offers that (a reproducible BLAS is not on PyPI), which is why they are written
here. They are meant for the offline design (matrices of a few dozen columns), not for the
online governor, whose speed comes from compiled kernels.

- :func:`matmul`: ``a @ b``, each entry's products summed by NumPy's pairwise summation
  (compiled with numba when it is installed: :mod:`refgov.core._reproducible_kernels`, the same
  bits).
- :func:`row_norms`: Euclidean norms of the rows, the squares summed the same way.
- :func:`expm`: the matrix exponential by scaling and squaring a Taylor polynomial.
- :func:`solve`: Gaussian elimination with partial pivoting (ties to the lower index).
- :func:`exp`: the scalar exponential, as :func:`expm` of a 1 x 1 matrix.
- :func:`bound_up`: an upper bound rounded up onto a coarse grid.

Bounds that come from LAPACK or from transcendental functions (eigenvalues, singular values, a
Lyapunov solution, ``sin``, interval enclosures), whose last bits the machine decides, enter the
set design through :func:`bound_up`: rounded up (a bound stays a bound) to 28 significant bits,
so two machines give the same value unless a grid point lies between their two values: a
chance of about the round-off over the grid's spacing, ``2^-50 / 2^-28``, 2e-7, per value whose
bits differ at all (and none where they agree).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from refgov.base.errors import ConfigError

__all__ = ["bound_up", "exp", "expm", "matmul", "row_norms", "solve", "vector_norm"]

#: Degree of the Taylor polynomial of :func:`expm`. With the scaled matrix's inf-norm at most
#: 1/2 the truncation error is at most ``2 (1/2)^19 / 19! < 4e-23`` of the exponential's norm,
#: far below double precision.
_TAYLOR_DEGREE = 18

#: Inf-norm the scaled matrix of :func:`expm` is brought to (a power of two: scaling is exact).
_SCALED_NORM = 0.5

#: :func:`bound_up`: significant bits of the grid, and the relative allowance added first (it
#: covers the round-off of a LAPACK or libm result, a few units of 2^-53).
_BOUND_BITS = 28
_BOUND_ALLOWANCE = 2.0**-36


#: The compiled product is used for inner dimensions up to this (one pairwise block: beyond
#: it the recursion's allocations make it slower than NumPy) and at least this many entries.
_COMPILED_MAX_INNER = 128
_COMPILED_MIN_ENTRIES = 64
#: Multiply-adds a process does in NumPy before it turns to the compiled product (which costs
#: ~0.3 s to load from numba's cache and seconds to compile on a fresh one): a command on cached
#: sets (``refgov simulate``: a few hundred products of ~10 x 10, 3e5) never loads it; a design
#: from scratch passes this in its first fraction of a second of NumPy products. Same bits.
_COMPILED_AFTER_FLOPS = 5e7
_KERNEL: list[Any] = []
_FLOPS = [0.0]


def _compiled_kernel(flops: float = 0.0) -> Any:
    """:func:`refgov.core._reproducible_kernels.pairwise_matmul` for a product of ``flops``
    multiply-adds: None without numba, and while this process's products have not yet reached
    :data:`_COMPILED_AFTER_FLOPS` (unless it is loaded already)."""
    if not _KERNEL:
        try:
            from refgov.core._reproducible_kernels import pairwise_matmul
        except ImportError:
            pairwise_matmul = None
        _KERNEL.append(pairwise_matmul)
    kernel = _KERNEL[0]
    if kernel is None or getattr(kernel, "signatures", True):
        return kernel
    _FLOPS[0] += flops
    return kernel if _FLOPS[0] >= _COMPILED_AFTER_FLOPS else None


def _as_float(a: Any) -> NDArray[np.float64]:
    return np.asarray(a, dtype=np.float64)


def matmul(a: Any, b: Any) -> NDArray[np.float64]:
    """``a @ b`` for 1-D and 2-D float arrays, in a fixed order of operations.

    Entry ``(i, j)`` is the sum of the products ``a_ik b_kj``, each rounded on its own, added by
    NumPy's pairwise summation over ``k`` (a fixed grouping that depends on the inner dimension
    only): the same bits on every machine, and the same bits for an entry whatever the other
    rows and columns are.

    Parameters
    ----------
    a : array_like, shape (m, n) or (n,)
    b : array_like, shape (n, p) or (n,)

    Returns
    -------
    numpy.ndarray
        Shape ``(m, p)``, ``(m,)``, ``(p,)`` or ``()`` as ``a @ b`` has.

    Raises
    ------
    ConfigError
        If the inner dimensions differ or an operand is not 1-D or 2-D.
    """
    left, right = _as_float(a), _as_float(b)
    if right.ndim == 1 and left.ndim in (1, 2) and left.shape[-1] == right.shape[0]:
        # The common case (a matrix or a row times a vector), without the loop: the products
        # laid out C-contiguous, so that the reduction runs along the contiguous axis as below.
        return np.add.reduce(np.multiply(left, right, order="C"), axis=-1)
    if left.ndim not in (1, 2) or right.ndim not in (1, 2):
        raise ConfigError(f"matmul takes 1-D or 2-D arrays, got {left.shape} and {right.shape}")
    a2 = np.ascontiguousarray(left.reshape(1, -1) if left.ndim == 1 else left)
    b2t = np.ascontiguousarray((right.reshape(-1, 1) if right.ndim == 1 else right).T)
    if a2.shape[1] != b2t.shape[1]:
        raise ConfigError(f"matmul: shapes {left.shape} and {right.shape} do not align")
    m, p = a2.shape[0], b2t.shape[0]
    kernel = (_compiled_kernel(float(m) * a2.shape[1] * p)
              if a2.shape[1] <= _COMPILED_MAX_INNER and m * p >= _COMPILED_MIN_ENTRIES else None)
    if kernel is not None:  # the same bits, compiled (refgov.core._reproducible_kernels)
        out = kernel(a2, np.ascontiguousarray(b2t.T))
        if left.ndim == 1 and right.ndim == 1:
            return out.reshape(())
        return out.reshape(-1) if left.ndim == 1 or right.ndim == 1 else out
    out = np.empty((m, p))
    # Each entry reduces the n products of one row of a and one column of b along a contiguous
    # axis; looping over the shorter side only changes which entries one call computes.
    if m <= p:
        for i in range(m):
            out[i] = np.add.reduce(a2[i] * b2t, axis=1)
    else:
        for j in range(p):
            out[:, j] = np.add.reduce(a2 * b2t[j], axis=1)
    if left.ndim == 1 and right.ndim == 1:
        return out.reshape(())
    if left.ndim == 1 or right.ndim == 1:
        return out.reshape(-1)
    return out


def row_norms(a: Any) -> NDArray[np.float64]:
    """Euclidean norm of each row of a 2-D array (squares summed as :func:`matmul` sums).

    Parameters
    ----------
    a : array_like, shape (m, n)

    Returns
    -------
    numpy.ndarray, shape (m,)
    """
    matrix = np.ascontiguousarray(np.atleast_2d(_as_float(a)))
    return np.sqrt(np.add.reduce(matrix * matrix, axis=1))


def vector_norm(x: Any) -> float:
    """Euclidean norm of a vector, as :func:`row_norms` of one row.

    Parameters
    ----------
    x : array_like, shape (n,)
        The vector.
    """
    return float(row_norms(_as_float(x).reshape(1, -1))[0])


def expm(a: Any) -> NDArray[np.float64]:
    """Matrix exponential ``e^A`` by scaling and squaring a degree-18 Taylor polynomial.

    ``A`` is scaled by ``2^-s`` (exact) so that its inf-norm is at most 1/2; the Taylor
    polynomial, evaluated by Horner's rule with :func:`matmul`, is then within ``4e-23`` of the
    scaled exponential's norm, and ``s`` squarings give ``e^A``. Accuracy is that of SciPy's
    Padé method on the well-scaled matrices of the design (the tests compare them); the bits
    are the same on every machine.

    Parameters
    ----------
    a : array_like, shape (n, n)
        Finite square matrix.

    Returns
    -------
    numpy.ndarray, shape (n, n)

    Raises
    ------
    ConfigError
        If ``a`` is not square or not finite.
    """
    matrix = _as_float(a)
    if matrix.ndim != 2 or matrix.shape[0] != matrix.shape[1]:
        raise ConfigError(f"expm needs a square matrix, got shape {matrix.shape}")
    if not np.all(np.isfinite(matrix)):
        raise ConfigError("expm: the matrix has non-finite entries")
    n = matrix.shape[0]
    norm = float(np.max(np.sum(np.abs(matrix), axis=1))) if n else 0.0
    squarings = 0
    if norm > _SCALED_NORM:
        squarings = max(0, math.frexp(norm / _SCALED_NORM)[1])  # 2^-s norm <= 1/2
    scaled = matrix * math.ldexp(1.0, -squarings)
    identity = np.eye(n)
    result = identity.copy()
    for k in range(_TAYLOR_DEGREE, 0, -1):  # I + X/1 (I + X/2 (I + ... (I + X/18)))
        result = identity + matmul(scaled, result) / float(k)
    for _ in range(squarings):
        result = matmul(result, result)
    return result


def solve(a: Any, b: Any) -> NDArray[np.float64]:
    """``a^-1 b`` by Gaussian elimination with partial pivoting, in a fixed order.

    The pivot of each column is the entry of largest magnitude at or below the diagonal, the
    lowest row on a tie. Meant for the small systems of the design (a mixing matrix, a
    few-state loop).

    Parameters
    ----------
    a : array_like, shape (n, n)
    b : array_like, shape (n,) or (n, k)

    Returns
    -------
    numpy.ndarray
        Shaped like ``b``.

    Raises
    ------
    ConfigError
        If the shapes do not match or ``a`` is singular (a zero pivot).
    """
    matrix = _as_float(a).copy()
    rhs = _as_float(b)
    vector = rhs.ndim == 1
    right = rhs.reshape(-1, 1).copy() if vector else rhs.copy()
    n = matrix.shape[0]
    if matrix.ndim != 2 or matrix.shape != (n, n) or right.shape[0] != n:
        raise ConfigError(f"solve: shapes {matrix.shape} and {rhs.shape} do not fit")
    for col in range(n):
        pivot = col + int(np.argmax(np.abs(matrix[col:, col])))
        if matrix[pivot, col] == 0.0:
            raise ConfigError("solve: the matrix is singular")
        if pivot != col:
            matrix[[col, pivot]] = matrix[[pivot, col]]
            right[[col, pivot]] = right[[pivot, col]]
        for row in range(col + 1, n):
            factor = matrix[row, col] / matrix[col, col]
            if factor != 0.0:
                matrix[row, col:] -= factor * matrix[col, col:]
                right[row] -= factor * right[col]
    out = np.zeros_like(right)
    for row in range(n - 1, -1, -1):
        acc = right[row].copy()
        for j in range(row + 1, n):
            acc -= matrix[row, j] * out[j]
        out[row] = acc / matrix[row, row]
    return out[:, 0] if vector else out


def exp(x: float) -> float:
    """``e^x`` with the same bits on every machine (:func:`expm` of ``[[x]]``).

    Parameters
    ----------
    x : float
        Finite.

    Returns
    -------
    float
    """
    return float(expm(np.array([[float(x)]]))[0, 0])


def bound_up(value: Any) -> Any:
    """An upper bound rounded up onto a grid of 28 significant bits (elementwise).

    ``value (1 + 2^-36)`` is rounded up to the next multiple of ``2^(e - 28)``, ``2^e`` the
    power of two at or above ``|value|``: the result is ``>= value`` (so a bound stays a bound,
    and it covers a round-off of up to ``2^-36`` relative in how ``value`` was computed), at
    most about ``4e-9`` relative above it, and the same on two machines whose values differ by
    round-off unless a grid point lies between them. Zero stays zero; negative values round
    towards zero (still ``>=`` the value).

    Parameters
    ----------
    value : float or array_like
        Finite bound(s).

    Returns
    -------
    float or numpy.ndarray
        As ``value``.

    Raises
    ------
    ConfigError
        If a value is not finite.
    """
    array = np.asarray(value, dtype=np.float64)
    if not np.all(np.isfinite(array)):
        raise ConfigError("bound_up: the bound is not finite")
    out = np.empty_like(array)
    for index, x in np.ndenumerate(array):
        x = float(x)
        if x == 0.0:
            out[index] = 0.0
            continue
        inflated = x * (1.0 + _BOUND_ALLOWANCE) if x > 0.0 else x * (1.0 - _BOUND_ALLOWANCE)
        exponent = math.frexp(abs(inflated))[1]  # |inflated| < 2^exponent
        quantum = math.ldexp(1.0, exponent - _BOUND_BITS)
        out[index] = math.ceil(inflated / quantum) * quantum  # exact: a power-of-two grid
    return float(out) if out.ndim == 0 else out
