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
from refgov.errors import EmptySetError
from refgov.sets.admissible import AdmissibleSet
from refgov.sets.redundancy import remove_redundant_rows
from refgov.sets.rows import NormalisedRows, normalise_rows

__all__ = [
    "AdmissibleSet",
    "EmptySetError",
    "LPResult",
    "MOASResult",
    "NormalisedRows",
    "Polyhedron",
    "box",
    "constant_reference_admissible_set",
    "independent_blocks",
    "maximal_admissible_set",
    "maximise",
    "normalise_rows",
    "remove_redundant_rows",
]
