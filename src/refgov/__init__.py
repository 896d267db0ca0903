"""refgov: reference governors for linear systems with polynomial constraints.

The generic core (:mod:`refgov.core.lifting`, :mod:`refgov.core.sets`, :mod:`refgov.core.governors`) knows
nothing of drones; :mod:`refgov.quadrotor` applies it to the flight envelope of a quadrotor
following a high-speed trajectory (Schieni et al., *Quadrotor Flight Envelope Protection while
Following High-Speed Trajectories: a Reference Governor Approach*).

The names a user needs are available from the top level, imported on first use::

    import refgov

    params = refgov.QuadrotorParameters()
    design = refgov.design_envelope(params)              # O_inf,Z1 and O_inf,Z
    governor = refgov.PolynomialReferenceGovernor.from_set(design.Z)

and for any linear system, from its state-space model and polynomial constraints::

    x, v = refgov.variables(sys)                       # sys: discrete StateSpace, input = reference
    governor = refgov.reference_governor(sys, [x[0] * x[1] <= 1], decay=0.95, bounds=10.0)
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from refgov.base.errors import (
    CacheError,
    ConfigError,
    EmptySetError,
    InfeasibleStartError,
    IterationLimitError,
    NotStableError,
    OriginNotInteriorError,
    RefgovError,
    SolverError,
    UnboundedSetError,
)

from refgov.base.version import __version__

#: Top-level name -> module that defines it (imported lazily, so ``import refgov`` stays light).
_LAZY: dict[str, str] = {
    # the generic core
    "MonomialBasis": "refgov.core.lifting",
    "monomial_basis": "refgov.core.lifting",
    "monomial": "refgov.core.lifting",
    "lifted_dynamics": "refgov.core.lifting",
    "minimal_basis": "refgov.core.lifting",
    "polynomial_constraint_rows": "refgov.core.lifting",
    "box_constraint_rows": "refgov.core.lifting",
    "Polyhedron": "refgov.core.sets",
    "AdmissibleSet": "refgov.core.sets",
    "maximal_admissible_set": "refgov.core.sets",
    "constant_reference_admissible_set": "refgov.core.sets",
    "PolynomialReferenceGovernor": "refgov.core.governors",
    "ScalarReferenceGovernor": "refgov.core.governors",
    "GovernorStep": "refgov.core.governors",
    "variables": "refgov.core.variables",
    "reference_governor": "refgov.core.factory",
    # the quadrotor
    "QuadrotorParameters": "refgov.quadrotor.parameters",
    "design_envelope": "refgov.quadrotor.design",
    "EnvelopeDesign": "refgov.quadrotor.design",
    "EnvelopeGovernor": "refgov.quadrotor.governor",
    "rotor_thrusts": "refgov.quadrotor.thrust",
    # flights
    "simulate": "refgov.flight.simulation",
    "SimulationResult": "refgov.flight.simulation",
    "make_plant": "refgov.flight.plants",
    "get_scenario": "refgov.quadrotor.scenarios",
    "run_scenario": "refgov.jobs.runs",
    "flight_metrics": "refgov.flight.metrics",
}

__all__ = [
    "CacheError",
    "ConfigError",
    "EmptySetError",
    "InfeasibleStartError",
    "IterationLimitError",
    "NotStableError",
    "OriginNotInteriorError",
    "RefgovError",
    "SolverError",
    "UnboundedSetError",
    "__version__",
    *sorted(_LAZY),
]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'refgov' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    # the public API only (not the typing helpers and imports this module uses itself)
    return sorted(__all__)


if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs
    from refgov.core.factory import reference_governor
    from refgov.core.governors import GovernorStep, PolynomialReferenceGovernor, ScalarReferenceGovernor
    from refgov.core.lifting import (
        MonomialBasis,
        box_constraint_rows,
        lifted_dynamics,
        minimal_basis,
        monomial,
        monomial_basis,
        polynomial_constraint_rows,
    )
    from refgov.flight.metrics import flight_metrics
    from refgov.flight.plants import make_plant
    from refgov.quadrotor.design import EnvelopeDesign, design_envelope
    from refgov.quadrotor.governor import EnvelopeGovernor
    from refgov.quadrotor.parameters import QuadrotorParameters
    from refgov.quadrotor.thrust import rotor_thrusts
    from refgov.jobs.runs import run_scenario
    from refgov.quadrotor.scenarios import get_scenario
    from refgov.core.variables import variables
    from refgov.core.sets import (
        AdmissibleSet,
        Polyhedron,
        constant_reference_admissible_set,
        maximal_admissible_set,
    )
    from refgov.flight.simulation import SimulationResult, simulate
