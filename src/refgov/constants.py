"""Tolerances and physical constants used across refgov, in one place.

Every numerical tolerance of the library is defined here so that a change is made once
and the tests can refer to the same values.
"""

from __future__ import annotations

#: Gravitational acceleration, m/s^2.
GRAVITY: float = 9.81

#: Rows of an H-representation whose Euclidean norm is below this are treated as zero rows.
ZERO_ROW_TOL: float = 1e-12

#: A (normalised) row ``a x <= b`` is implied by a polyhedron when ``max a x <= b + REDUNDANCY_TOL``.
REDUNDANCY_TOL: float = 1e-9

#: Primal/dual feasibility tolerance handed to HiGHS.
LP_FEASIBILITY_TOL: float = 1e-9

#: A point belongs to ``{H x <= h}`` when ``H x - h <= MEMBERSHIP_TOL`` (rows normalised).
MEMBERSHIP_TOL: float = 1e-9

#: Tolerance of the governor's bisection on kappa (the paper's on-line method).
BISECTION_TOL: float = 1e-6

#: Default iteration limit of the maximal-output-admissible-set algorithms.
MAX_MOAS_ITERATIONS: int = 2000

#: A sample counts as a constraint violation when a constraint is broken by more than this.
VIOLATION_TOL: float = 1e-9

#: Spectral radius above which a discrete-time system is not treated as Schur stable.
SCHUR_MARGIN: float = 1.0 - 1e-12

#: Relative widening ``w (1 + |b|)`` of a bounding box found by LPs before the C export checks
#: points against it (absorbs the LP tolerance; the exported code tests the box itself, so the
#: value only makes the float32 governor more or less cautious, never unsound).
EXPORT_BOX_WIDENING: float = 1e-6

#: The float32 export looks for kappa against bounds tightened beyond the sound ones by this
#: fraction of each row's rounding bound, so that its final (sound) check rarely shrinks kappa.
EXPORT_FLOAT32_SEARCH_MARGIN: float = 0.25
