"""Polyhedra, redundancy removal, and maximal output admissible sets.

``lp`` is the one module that talks to the LP solver (HiGHS via ``highspy``).
"""

from __future__ import annotations

from refgov.sets.lp import LPResult, maximise
from refgov.sets.moas import (
    MOASResult,
    constant_reference_admissible_set,
    independent_blocks,
    maximal_admissible_set,
)
from refgov.sets.polyhedron import Polyhedron, box
from refgov.sets.redundancy import EmptySetError, remove_redundant_rows

__all__ = [
    "EmptySetError",
    "LPResult",
    "MOASResult",
    "Polyhedron",
    "box",
    "constant_reference_admissible_set",
    "independent_blocks",
    "maximal_admissible_set",
    "maximise",
    "remove_redundant_rows",
]
