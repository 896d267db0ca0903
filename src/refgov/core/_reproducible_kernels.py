"""Compiled :func:`refgov.core.reproducible.matmul`: the same bits, several times faster.

NumPy's ``np.add.reduce`` over a contiguous axis of length ``n`` sums pairwise: below 8 terms one
by one from 0; up to 128 terms in eight running sums (term ``k`` into sum ``k mod 8``, in order)
combined as ``((s0 + s1) + (s2 + s3)) + ((s4 + s5) + (s6 + s7))``, then the ``n mod 8`` last
terms one by one (beyond 128 terms it splits the sum in halves; the kernel stops at 128, where
:func:`~refgov.core.reproducible.matmul` uses NumPy: a recursive numba function does not load
from numba's cache).
The reduction starts from the identity, so an entry is ``0.0 + (that sum)``. The kernel below
does the same IEEE operations in the same order for every entry (the products rounded on their
own: numba does not contract a multiply and an add without ``fastmath``), vectorised across
the entries of a row instead of one entry at a time; ``tests/core/test_reproducible.py`` checks
the bits against NumPy's on every length up to 300. Imported only when numba is installed
(``refgov[fast]``); without it :func:`~refgov.core.reproducible.matmul` loops in NumPy.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["pairwise_matmul"]


@njit(cache=True)
def _pairwise_row(a: np.ndarray, i: int, b: np.ndarray, k0: int, n: int) -> np.ndarray:
    """NumPy's pairwise sums over ``k`` in ``[k0, k0 + n)``, ``n <= 128``, of ``a[i, k] b[k, :]``
    (module docstring)."""
    p = b.shape[1]
    res = np.zeros(p)
    if n < 8:
        for k in range(k0, k0 + n):
            aik = a[i, k]
            for j in range(p):
                res[j] += aik * b[k, j]
        return res
    if n <= 128:
        r = np.empty((8, p))
        for lane in range(8):
            aik = a[i, k0 + lane]
            for j in range(p):
                r[lane, j] = aik * b[k0 + lane, j]
        end = n - (n % 8)
        k = 8
        while k < end:
            for lane in range(8):
                aik = a[i, k0 + k + lane]
                for j in range(p):
                    r[lane, j] += aik * b[k0 + k + lane, j]
            k += 8
        for j in range(p):
            res[j] = ((r[0, j] + r[1, j]) + (r[2, j] + r[3, j])) + ((r[4, j] + r[5, j]) + (r[6, j] + r[7, j]))
        while k < n:
            aik = a[i, k0 + k]
            for j in range(p):
                res[j] += aik * b[k0 + k, j]
            k += 1
        return res
    raise ValueError("the compiled pairwise product takes inner dimensions up to 128")


@njit(cache=True)
def pairwise_matmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a @ b`` (2-D, float64, C-contiguous, inner dimension at most 128) with NumPy's pairwise
    sums per entry."""
    m, n = a.shape
    p = b.shape[1]
    out = np.empty((m, p))
    for i in range(m):
        s = _pairwise_row(a, i, b, 0, n)
        for j in range(p):
            out[i, j] = 0.0 + s[j]
    return out
