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

#: Distance tolerance of the command governor (refgov.core.governors.command), in the reference's
#: units (m/s for the quadrotor): its answer is within this of the closest admissible reference.
COMMAND_GOVERNOR_TOL: float = 1e-6

#: Relative shrink of the ERG's threshold Gamma(v) (refgov.quadrotor.erg), so that its step
#: condition V(x, v) <= Gamma(v) is never decided on a rounding tie.
ERG_GAMMA_SHRINK: float = 1e-9

#: OSQP's absolute and relative tolerances for the CBF filter's two-variable QP.
CBF_QP_TOL: float = 1e-9

#: Default iteration limit of the maximal-output-admissible-set algorithms.
MAX_MOAS_ITERATIONS: int = 2000

#: A sample counts as a constraint violation when a constraint is broken by more than this.
VIOLATION_TOL: float = 1e-9

#: Spectral radius above which a discrete-time system is not treated as Schur stable.
SCHUR_MARGIN: float = 1.0 - 1e-12

#: A time within this fraction of a sample of a grid instant ``k dt`` counts as that instant when
#: a piecewise-constant wind (``steps``) is looked up, so that ``k * Ts`` or a sum of ``Ts``
#: rounded in floating point still reads the value held from sample k (10 ns at 10 ms).
WIND_GRID_SNAP: float = 1e-6

#: One international foot, m (exact by definition).
FOOT_M: float = 0.3048

#: One knot, m/s (exact by definition: one nautical mile, 1852 m, per hour).
KNOT_MPS: float = 1852.0 / 3600.0

#: Consecutive waypoints closer than this (m) count as a repeated point.
WAYPOINT_SEPARATION_TOL: float = 1e-9

#: A minimum-snap system (free end derivatives, Jacobi-scaled) whose reciprocal condition number
#: is below this is refused: the segment durations are too uneven for the optimum to be accurate.
MIN_SNAP_RCOND: float = 1e-12

#: Largest miss of the minimum-snap path's waypoint, continuity and rest conditions accepted after
#: the solve, relative to the path's size (derivative k compared as T_min^k times it, in m).
MIN_SNAP_RESIDUAL_TOL: float = 1e-6

#: Tail rule of the disturbance reach sums: the horizon ``K`` is the first with
#: ``q/(1 - q) <= REACH_TAIL_RTOL``, ``q = ||A^K||_2``, so the rigorous tail bound of the infinite
#: sum is at most this fraction of the sum of the first ``K`` increments (per unit row norm).
REACH_TAIL_RTOL: float = 1e-6

#: Largest horizon the reach sums look at for the tail rule (then the bound is kept, looser).
REACH_MAX_HORIZON: int = 100_000

#: A caller's region R counts as robustly invariant when every normalised row of
#: ``A R + E W`` exceeds R's bound by at most this (LP tolerance of the set that produced R).
REGION_INVARIANCE_TOL: float = 1e-7

#: Relative asymmetry allowed in the matrix ``Q`` of a quadratic constraint (it is symmetrised).
SYMMETRY_RTOL: float = 1e-12

#: Pieces of the sampled-disturbance zonotope: the remainder box is at most this fraction of the
#: main term's half-width, coordinate by coordinate.
SAMPLED_REMAINDER_RTOL: float = 0.01

#: Most pieces the automatic rule of the sampled-disturbance zonotope may choose.
SAMPLED_MAX_PIECES: int = 4096

#: Relative widening ``w (1 + |b|)`` of a bounding box found by LPs before the C export checks
#: points against it (absorbs the LP tolerance; the exported code tests the box itself, so the
#: value only makes the float32 governor more or less cautious, never unsound).
EXPORT_BOX_WIDENING: float = 1e-6

#: The float32 export looks for kappa against bounds tightened beyond the sound ones by this
#: fraction of each row's rounding bound, so that its final (sound) check rarely shrinks kappa.
EXPORT_FLOAT32_SEARCH_MARGIN: float = 0.25
