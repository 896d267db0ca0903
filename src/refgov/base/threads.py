"""One BLAS thread for refgov's computations.

The set design and the flights multiply small matrices (at most a few thousand rows of 44
columns; most are 2 x 2 to 44 x 44), for which a second BLAS thread brings nothing but its
hand-offs. On a machine whose cores are busy those hand-offs wait for a core: measured on the
2-core machine under load 5, OpenBLAS with 2 threads took 5-15 ms for SciPy's ``expm`` of a 2 x 2
matrix (0.02 ms with 1 thread), and the 1 kHz / 2 m/s tilt design took 23.1 s of wall time
against 10.2 s with 1 thread. The bits of the sets do not depend on it
(:mod:`refgov.core.reproducible`).

- :func:`single_blas_thread_by_default`: for a process refgov starts (the command line, before
  NumPy loads): ``OPENBLAS_NUM_THREADS`` and ``MKL_NUM_THREADS`` default to 1; a value the user
  set is kept, and child processes (Dask workers, the crazyflow child) inherit it.
- :func:`one_blas_thread`: for library callers, around a computation (the set design): NumPy's
  BLAS limited to one thread while it runs, through ``threadpoolctl`` when it is installed.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

__all__ = ["BLAS_THREAD_VARIABLES", "one_blas_thread", "single_blas_thread_by_default"]

#: The BLAS libraries' thread-count variables (OpenBLAS: NumPy's and SciPy's wheels; MKL: conda).
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def single_blas_thread_by_default() -> None:
    """Set each of :data:`BLAS_THREAD_VARIABLES` to 1 unless it is set already (call it before
    NumPy is imported: the BLAS reads them when it loads)."""
    for name in BLAS_THREAD_VARIABLES:
        os.environ.setdefault(name, "1")


@contextlib.contextmanager
def one_blas_thread() -> Iterator[None]:
    """NumPy's BLAS on one thread inside the block (nothing changes without ``threadpoolctl``)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # an optional speed-up: without it the computation is the same, slower
        yield
        return
    with threadpool_limits(limits=1, user_api="blas"):
        yield
