"""Polyhedra, redundancy removal, maximal output admissible sets and their robust versions.

``lp`` is the one module that talks to the LP solver (HiGHS via ``highspy``).
"""

from __future__ import annotations

from refgov.core.sets.lp import LPResult, maximise
from refgov.core.sets.moas import (
    MOASResult,
    constant_reference_admissible_set,
    independent_blocks,
    maximal_admissible_set,
)
from refgov.core.sets.polyhedron import Polyhedron, box
from refgov.base.errors import EmptySetError
from refgov.core.sets.admissible import AdmissibleSet
from refgov.core.sets.redundancy import remove_redundant_rows
from refgov.core.sets.rows import NormalisedRows, normalise_rows
from refgov.core.sets.robust import (
    ReachSums,
    RobustMOASResult,
    robust_constant_reference_admissible_set,
    robust_maximal_admissible_set,
    sampled_disturbance,
)
from refgov.core.sets.held import held_disturbance, held_flow
from refgov.core.sets.robust_lifted import (
    QuadraticConstraint,
    RobustLiftedResult,
    quadratic_constraints,
    region_box_constraints,
    robust_lifted_admissible_set,
)
from refgov.core.sets.zonotope import Zonotope

__all__ = [
    "AdmissibleSet",
    "EmptySetError",
    "LPResult",
    "MOASResult",
    "NormalisedRows",
    "Polyhedron",
    "QuadraticConstraint",
    "ReachSums",
    "RobustLiftedResult",
    "RobustMOASResult",
    "Zonotope",
    "box",
    "constant_reference_admissible_set",
    "held_disturbance",
    "held_flow",
    "independent_blocks",
    "maximal_admissible_set",
    "maximise",
    "normalise_rows",
    "quadratic_constraints",
    "region_box_constraints",
    "remove_redundant_rows",
    "robust_constant_reference_admissible_set",
    "robust_lifted_admissible_set",
    "robust_maximal_admissible_set",
    "sampled_disturbance",
]
