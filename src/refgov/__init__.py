"""refgov: reference governors for linear systems with polynomial constraints.

The generic core (:mod:`refgov.lifting`, :mod:`refgov.sets`, :mod:`refgov.governors`) knows
nothing of drones; :mod:`refgov.quadrotor` applies it to the flight envelope of a quadrotor
following a high-speed trajectory (Schieni et al., *Quadrotor Flight Envelope Protection while
Following High-Speed Trajectories: a Reference Governor Approach*).
"""

from __future__ import annotations

from refgov.errors import (
    CacheError,
    ConfigError,
    InfeasibleStartError,
    IterationLimitError,
    NotStableError,
    OriginNotInteriorError,
    RefgovError,
    SolverError,
    UnboundedSetError,
)

__version__ = "0.1.0"

__all__ = [
    "CacheError",
    "ConfigError",
    "InfeasibleStartError",
    "IterationLimitError",
    "NotStableError",
    "OriginNotInteriorError",
    "RefgovError",
    "SolverError",
    "UnboundedSetError",
    "__version__",
]
