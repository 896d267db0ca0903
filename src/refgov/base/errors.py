"""Typed exceptions raised by refgov.

All derive from :class:`RefgovError`. Errors caused by bad input also derive from
:class:`ValueError`, so that ``except ValueError`` keeps working for callers who do not know
refgov's hierarchy. The command line turns every :class:`RefgovError` into one line on stderr
and exit status 2.
"""

from __future__ import annotations


class RefgovWarning(UserWarning):
    """Something refgov does that the user may not expect, said in one line (the command line
    prints ``refgov: warning: ...``); never a refusal."""


class RefgovError(Exception):
    """Base class of every error raised on purpose by refgov."""


class ConfigError(RefgovError, ValueError):
    """A parameter or configuration value is missing, of the wrong type, or out of range."""


class NotStableError(RefgovError, ValueError):
    """The discrete-time system is not Schur stable, so no finitely determined set exists."""


class OriginNotInteriorError(RefgovError, ValueError):
    """The origin is not in the interior of the constraint set (finite determination fails)."""


class UnboundedSetError(RefgovError, ValueError):
    """The admissible set is unbounded (the constraints do not observe the state)."""


class IterationLimitError(RefgovError, RuntimeError):
    """An iterative algorithm reached its iteration limit before it converged."""


class SolverError(RefgovError, RuntimeError):
    """A linear or nonlinear program did not solve; its result is never read as an answer."""


class InfeasibleStartError(RefgovError, ValueError):
    """No admissible reference exists for the initial state."""


class EmptySetError(RefgovError, ValueError):
    """A set is empty where a non-empty one is needed (e.g. a zero row ``0 x <= h`` with ``h < 0``)."""


class OutputError(RefgovError):
    """An output file could not be written (a full disk, a read-only folder); nothing was left
    half-written (:func:`refgov.io.results.staged_outputs`)."""


class ResourceLimitError(RefgovError, ValueError):
    """A job would need more samples (memory, time) than the cap allows (:mod:`refgov.base.resources`)."""


class CacheError(RefgovError):
    """A cached set is corrupt or stale (it is recomputed, never used)."""


class DisturbanceTooLargeError(RefgovError, ValueError):
    """No robust admissible set exists: the disturbance uses up a constraint's whole margin.

    Attributes
    ----------
    largest_scale : float
        The largest factor ``s`` such that the disturbance set scaled by ``s`` about the origin
        still passes the existence test (``inf`` if the scale does not matter, ``0.0`` if even
        ``s = 0`` fails).
    """

    def __init__(self, message: str, largest_scale: float) -> None:
        super().__init__(message)
        self.largest_scale = float(largest_scale)

    def __reduce__(self) -> tuple[type, tuple[str, float]]:
        # Keep the error picklable (e.g. across dask workers) with its extra attribute.
        return (type(self), (str(self.args[0]), self.largest_scale))
