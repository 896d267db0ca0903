"""A first run does not wait for numba: the exact step compiles in a child while NumPy steps.

On a fresh numba cache (no entry for
:func:`~refgov.core.governors._numba_kernels.grouped_step_exact`, what ``make`` fills during the
set-up), compiling the step takes several seconds, longer than the rest of a short command. So an
exact governor built then steps with :class:`StepWhileCompiling`: the NumPy step of
:mod:`refgov.core.governors._grouped_numpy` (the same bits), while one child process per parent
(``python -m refgov.core.governors._background_compile``) compiles the step into the on-disk cache.
Once the child has exited with success and the step is in the cache, the governor's next step
loads the compiled step from the cache and keeps it. A child that fails, or could not write the
cache, leaves the NumPy step in place (the same answers, slower) rather than compiling in the
middle of a run; the next run tries again. The child runs at a lower priority and outlives a parent that ends first,
so the cache is filled for the next run; Ctrl-C in a terminal stops both (one process group).
"""

from __future__ import annotations

import os
import subprocess
import sys
import weakref
from typing import Any

from refgov.base.extras import numba_cache_is_cold

#: The process's one compiling child, once started (or None).
_CHILD: subprocess.Popen | None = None
#: Set (to anything) where the governor's step must compile in the foreground: in the child (so a
#: child never starts another) and in the set-up's warm-up (:mod:`refgov.jobs.warm`), which is there
#: to fill the cache before it ends.
FOREGROUND_VARIABLE = "REFGOV_COMPILE_IN_FOREGROUND"


def _compiled_step() -> Any:
    """The compiled exact step (what a pickled :class:`StepWhileCompiling` becomes)."""
    from refgov.core.governors._numba_kernels import grouped_step_exact

    return grouped_step_exact


def compile_in_background() -> subprocess.Popen | None:
    """Start (once per process) the child that compiles the exact step; None where the step
    compiles in the foreground (:data:`FOREGROUND_VARIABLE`)."""
    global _CHILD
    if os.environ.get(FOREGROUND_VARIABLE):
        return None
    if _CHILD is None:
        _CHILD = subprocess.Popen(
            [sys.executable, "-m", "refgov.core.governors._background_compile"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            env=dict(os.environ, **{FOREGROUND_VARIABLE: "1"}))
    return _CHILD


class StepWhileCompiling:
    """A governor's exact step while its compiled kernel is being compiled (module docstring).

    Called like ``grouped_step_exact``. Each call first asks whether the child has exited (a
    ``waitpid`` without waiting); after a success that left the step in numba's cache, the
    governor's ``_kernel`` becomes the compiled step itself, so later steps pay nothing for this
    wrapper. Each call NumPy answers adds one to the governor's ``steps_in_numpy``.

    Parameters
    ----------
    governor : PolynomialReferenceGovernor
        Whose ``_kernel`` this is (held weakly).
    numpy_step : GroupedStepNumpy
        The same step in NumPy, for the governor's tables.
    child : subprocess.Popen
        The compiling child.
    """

    def __init__(self, governor: Any, numpy_step: Any, child: subprocess.Popen) -> None:
        self._governor = weakref.ref(governor)
        self._numpy_step = numpy_step
        self._child: subprocess.Popen | None = child

    def __call__(self, *args: Any) -> tuple[float, bool]:
        child = self._child
        if child is not None and child.poll() is not None:
            self._child = None
            compiled = _compiled_step() if child.returncode == 0 else None
            # switch only to machine code the child really cached (a cache it could not write
            # would have this process compile in the middle of a flight)
            if compiled is not None and not numba_cache_is_cold(compiled):
                governor = self._governor()
                if governor is not None and governor._kernel is self:
                    governor._kernel = compiled
                return compiled(*args)
        governor = self._governor()
        if governor is not None:
            governor.steps_in_numpy += 1
        return self._numpy_step(*args)

    @property
    def compiling(self) -> bool:
        """Whether the child is still running (as of the last step)."""
        return self._child is not None

    def __reduce__(self) -> tuple[Any, tuple[()]]:
        return _compiled_step, ()  # another process loads (or compiles) the kernel itself


def main() -> int:
    """The child: build a small exact governor with the numba backend, which compiles (or loads)
    the step into numba's cache at construction, as a governor of any set would."""
    os.environ[FOREGROUND_VARIABLE] = "1"  # also when run by hand
    try:
        os.nice(10)
    except OSError:
        pass
    import numpy as np

    from refgov.core.governors.polynomial import PolynomialReferenceGovernor
    from refgov.core.monomials import monomial_basis

    basis = monomial_basis(2, 2)
    rows = np.vstack([np.eye(basis.size), -np.eye(basis.size)])
    PolynomialReferenceGovernor(rows, np.ones(2 * basis.size), basis, [1], 0.9, backend="numba")
    return 0


if __name__ == "__main__":
    sys.exit(main())
