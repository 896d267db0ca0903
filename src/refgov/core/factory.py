"""A reference governor from a system and polynomial constraints, in one call.

:func:`reference_governor` does what the low-level API spells out step by step (see
``examples/generic_governor.py``):

1. the augmented system ``z = [x, v]``, ``z+ = A_z z`` with ``x+ = A x + B v`` and the
   governor's fallback ``v+ = beta v`` (paper Eq. (36));
2. the lift ``Z = basis.lift(z)``: the smallest basis of monomials of ``z`` that holds every
   monomial of the constraints and is closed under ``A_z`` (:func:`~refgov.core.lifting.
   minimal_basis`), so that ``Z+ = Phi Z`` exactly (Eq. (38));
3. each constraint ``p(z) <= c`` as a linear row ``G Z <= c`` (:func:`~refgov.core.lifting.
   polynomial_constraint_rows`), and the optional ``bounds=`` box as rows on every lifted
   coordinate (:func:`~refgov.core.lifting.box_constraint_rows`);
4. the maximal output admissible set of ``Z+ = Phi Z`` under those rows, as an
   :class:`~refgov.core.sets.admissible.AdmissibleSet`, and its
   :class:`~refgov.core.governors.polynomial.PolynomialReferenceGovernor`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from refgov.base import constants
from refgov.base.errors import ConfigError, NotStableError, SolverError, UnboundedSetError
from refgov.base.options import Backend, KappaMethod
from refgov.core.governors.polynomial import PolynomialReferenceGovernor
from refgov.core.lifting import MonomialBasis, box_constraint_rows, lifted_dynamics, minimal_basis
from refgov.core.sets.admissible import AdmissibleSet
from refgov.core.sets.moas import maximal_admissible_set
from refgov.core.systems import spectral_radius
from refgov.core.variables import Constraint, Expression, VariableSpace, system_matrices

__all__ = ["admissible_set", "augmented_matrix", "reference_governor"]

#: What ``bounds=`` accepts, for the messages.
_BOUNDS_FORMS = ("a number b (|z_i| <= b for every state and reference), one entry per "
                 "variable of z = [x, v] (a number, a (lo, hi) pair or None), or a dict of them "
                 "keyed by 'x0', 'v0', an index of z or a variable")


def augmented_matrix(a_matrix: np.ndarray, b_matrix: np.ndarray, decay: np.ndarray) -> np.ndarray:
    """``A_z`` of ``z = [x, v]``: ``x+ = A x + B v`` and the fallback ``v+ = diag(decay) v``.

    Parameters
    ----------
    a_matrix : numpy.ndarray, shape (n, n)
    b_matrix : numpy.ndarray, shape (n, m)
    decay : numpy.ndarray, shape (m,)

    Returns
    -------
    numpy.ndarray, shape (n + m, n + m)
        ``[[A, B], [0, diag(decay)]]``.
    """
    n, m = b_matrix.shape
    augmented = np.zeros((n + m, n + m))
    augmented[:n, :n] = a_matrix
    augmented[:n, n:] = b_matrix
    augmented[n:, n:] = np.diag(decay)
    return augmented


def _decay(decay: Any, m: int) -> np.ndarray:
    """One factor per reference, each in (0, 1): ``v+ = beta v`` must shrink v to 0."""
    try:
        given = np.atleast_1d(np.asarray(decay, dtype=float)).reshape(-1)
    except (TypeError, ValueError):
        raise ConfigError(f"decay must be a number or one number per input, got {decay!r}") from None
    if given.size not in (1, m):
        raise ConfigError(f"decay must be one number or {m} (one per input), got {given.size}")
    if not np.all((given > 0.0) & (given < 1.0)):
        raise ConfigError(
            f"decay must be in (0, 1) (the fallback v+ = decay v shrinks v to 0), got {given.tolist()}"
        )
    return np.broadcast_to(given, (m,)).copy()


def _flatten(constraints: Any) -> list[Any]:
    """The constraints as a flat list (arrays and nested lists of constraints unpacked)."""
    if isinstance(constraints, Constraint):
        return [constraints]
    if isinstance(constraints, np.ndarray):
        return [item for entry in constraints.reshape(-1) for item in _flatten(entry)]
    if isinstance(constraints, (list, tuple)):
        return [item for entry in constraints for item in _flatten(entry)]
    return [constraints]


def _constraints(constraints: Any, space: VariableSpace) -> list[Constraint]:
    """Checked constraints of ``space``: each ``p(z) <= c`` with ``c > 0``."""
    if not isinstance(constraints, (Constraint, np.ndarray, list, tuple)):
        raise ConfigError(
            f"constraints must be a list of constraints (expr <= c or expr >= c), got "
            f"{type(constraints).__name__}"
        )
    flat = _flatten(constraints)
    if not flat:
        raise ConfigError("no constraints given: a governor needs at least one (expr <= c)")
    for i, item in enumerate(flat):
        if not isinstance(item, Constraint):
            hint = (" (a comparison of numbers or plain arrays, not of refgov.variables "
                    "expressions)") if isinstance(item, (bool, np.bool_)) else ""
            raise ConfigError(
                f"constraint {i} (of type {type(item).__name__}) is not a constraint{hint}: write "
                "expr <= c or expr >= c with expressions of refgov.variables(sys)"
            )
        if item.space != space:
            raise ConfigError(
                f"constraint {i} ({item.text}) is in the variables of another system "
                f"({item.space}): build it from refgov.variables of this system ({space})"
            )
        if not item.upper > 0.0:
            # MOAS finite determination, and the fallback decaying v to 0, need z = 0 inside.
            raise ConfigError(
                f"constraint {i} ({item.text}) does not hold strictly at z = 0 (p(0) < c is "
                "needed: the fallback reference decays to 0)"
            )
    return flat


def _variable_index(key: Any, space: VariableSpace) -> int:
    """Position in ``z`` of a ``bounds`` dict key: a name, an index or a variable."""
    names = space.names
    if isinstance(key, str):
        if key not in names:
            raise ConfigError(f"bounds: unknown variable {key!r} (the variables are {names})")
        return names.index(key)
    if isinstance(key, Expression):
        terms = key.terms
        if key.space != space or len(terms) != 1 or list(terms.values()) != [1.0] or key.degree != 1:
            raise ConfigError(f"bounds: the key {key!r} is not one variable of this system")
        return int(np.argmax(next(iter(terms))))
    if isinstance(key, (int, np.integer)) and not isinstance(key, bool) and 0 <= key < space.n_vars:
        return int(key)
    raise ConfigError(f"bounds: the key {key!r} is not a variable of z = {names}")


def _interval(entry: Any, name: str) -> tuple[float, float]:
    """``(lo, hi)`` of one variable: None is unbounded, a number b is ``(-b, b)``."""
    if entry is None:
        return -np.inf, np.inf
    try:
        values = np.asarray(entry, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ConfigError(f"bounds for {name} must be a number or a (lo, hi) pair, got {entry!r}") from None
    if values.size == 1:
        values = np.array([-abs(values[0]), abs(values[0])])
    if values.size != 2 or np.any(np.isnan(values)) or not values[0] < 0.0 < values[1]:
        raise ConfigError(
            f"bounds for {name} must be a (lo, hi) pair with lo < 0 < hi (z = 0 inside), got {entry!r}"
        )
    return float(values[0]), float(values[1])


def _bounds(bounds: Any, space: VariableSpace) -> tuple[np.ndarray, np.ndarray]:
    """``lower, upper`` of shape (n + m,), infinite where a variable has no bound."""
    names = space.names
    lower, upper = np.full(space.n_vars, -np.inf), np.full(space.n_vars, np.inf)
    if isinstance(bounds, Mapping):
        for key, entry in bounds.items():
            i = _variable_index(key, space)
            lower[i], upper[i] = _interval(entry, names[i])
        return lower, upper
    if isinstance(bounds, (int, float, np.integer, np.floating)) and not isinstance(bounds, bool):
        if not (np.isfinite(bounds) and bounds > 0):
            raise ConfigError(f"bounds must be positive and finite, got {bounds!r}")
        return np.full(space.n_vars, -float(bounds)), np.full(space.n_vars, float(bounds))
    if isinstance(bounds, (Sequence, np.ndarray)) and not isinstance(bounds, str):
        entries = list(bounds)
        if len(entries) != space.n_vars:
            raise ConfigError(
                f"bounds has {len(entries)} entries, z = {names} has {space.n_vars}: give "
                f"{_BOUNDS_FORMS}"
            )
        for i, entry in enumerate(entries):
            lower[i], upper[i] = _interval(entry, names[i])
        return lower, upper
    raise ConfigError(f"bounds must be {_BOUNDS_FORMS}; got {type(bounds).__name__}")


def _box_rows(basis: MonomialBasis, lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Box rows on the lifted coordinates whose variables all have finite bounds."""
    bounded = np.isfinite(lower) & np.isfinite(upper)
    # an unbounded variable gets a placeholder box; the rows of its monomials are dropped below
    H, h, _, _ = box_constraint_rows(basis, np.where(bounded, lower, -1.0), np.where(bounded, upper, 1.0))
    coordinate = np.argmax(np.abs(H), axis=1) if H.size else np.zeros(0, dtype=np.intp)
    # a monomial is bounded when every variable it contains is
    keep = np.all((basis.exponents[coordinate] == 0) | bounded[None, :], axis=1)
    return H[keep], h[keep]


def admissible_set(
    system: Any,
    constraints: Any,
    *,
    decay: float | Sequence[float],
    bounds: Any = None,
    max_iterations: int = constants.MAX_MOAS_ITERATIONS,
    name: str = "",
) -> AdmissibleSet:
    """The admissible set of a reference governor for polynomial constraints.

    Parameters
    ----------
    system : control.StateSpace or tuple of array_like
        Discrete-time ``x+ = A x + B v`` whose input ``v`` is the reference: a python-control
        ``StateSpace`` with ``dt > 0`` (``C``, ``D`` unused) or a pair ``(A, B)``.
    constraints : Constraint or sequence of Constraint
        ``expr <= c`` / ``expr >= c`` with expressions of :func:`refgov.variables` of this
        system (arrays of constraints are unpacked); each must hold strictly at ``z = 0``.
    decay : float or sequence of float
        The fallback ``v+ = decay v``, one factor or one per input, each in (0, 1).
    bounds : float, sequence or dict, optional
        A box on ``z = [x, v]`` added as rows on every lifted coordinate: a number ``b``
        (``|z_i| <= b`` for all), one entry per variable (a number, a ``(lo, hi)`` pair or
        None), or a dict keyed by ``"x0"``, ``"v0"``, an index of ``z`` or a variable. Needed
        when the constraints alone leave the set unbounded.
    max_iterations : int, optional
        Cap on the MOAS steps.
    name : str, optional
        Label of the set.

    Returns
    -------
    AdmissibleSet
        Over the minimal lift of ``z``, references at ``n .. n + m - 1``.

    Raises
    ------
    ConfigError
        On bad input (shapes, a continuous-time system, something that is not a constraint,
        constraints of another system, a decay outside (0, 1), malformed bounds), or when the
        set is unbounded (the message names ``bounds=``; without bounds, an LP failure is
        reported this way too, since an unbounded set is its usual cause).
    NotStableError
        If ``A`` is not Schur stable (close the loop first).
    IterationLimitError, SolverError
        From the MOAS computation.
    """
    a_matrix, b_matrix = system_matrices(system)
    space = VariableSpace(a_matrix, b_matrix)
    n, m = space.n_states, space.n_inputs
    beta = _decay(decay, m)
    checked = _constraints(constraints, space)
    box = None if bounds is None else _bounds(bounds, space)
    rho = spectral_radius(a_matrix)
    if not rho < constants.SCHUR_MARGIN:
        raise NotStableError(
            f"A is not Schur stable (spectral radius {rho:.6g}): govern the reference of a "
            "stable closed loop, e.g. A - B K"
        )
    augmented = augmented_matrix(a_matrix, b_matrix, beta)
    # The lift: every monomial of a constraint, closed under z -> A_z z (exact zeros of A_z,
    # e.g. v+ = beta v not seeing x, keep it small); then lift(A_z z) = Phi lift(z).
    seeds = np.vstack([c.polynomial.exponents for c in checked])
    basis = minimal_basis(augmented, seeds, degree=max(c.degree for c in checked))
    phi = lifted_dynamics(augmented, basis)
    # p(z) <= c is G Z <= c with G the coefficients of p on the lifted coordinates (p has no
    # constant term: it went to c).
    rows = [c.polynomial.constraint_rows(-np.inf, c.upper, basis) for c in checked]
    if box is not None:
        rows.append(_box_rows(basis, *box))
    H = np.vstack([r[0] for r in rows])
    h = np.concatenate([r[1] for r in rows])
    hint = ("pass bounds= (a box on the states and references, e.g. bounds=10.0) to bound it"
            if bounds is None else "extend bounds= to every variable")
    try:
        result = maximal_admissible_set(phi, H, h, max_iterations=max_iterations)
    except UnboundedSetError as exc:
        raise ConfigError(f"the constraints leave the lifted admissible set unbounded ({exc}); {hint}") from exc
    except SolverError as exc:
        if bounds is not None:
            raise
        # Unbounded but observable rows (every constraint a positive semidefinite quadratic,
        # e.g. u^2 <= 1 alone) can make a redundancy LP fail before the set is found unbounded.
        raise ConfigError(
            f"the admissible set could not be computed without bounds= (an LP failed: {exc}, "
            f"as when the constraints leave it unbounded); {hint}"
        ) from exc
    return AdmissibleSet(
        result.polyhedron.H, result.polyhedron.h, basis, phi,
        reference_index=tuple(range(n, n + m)), decay=tuple(beta), name=name,
        t_star=result.t_star, rows_total=result.rows_total, seconds=result.seconds,
    )


def reference_governor(
    system: Any,
    constraints: Any,
    *,
    decay: float | Sequence[float],
    bounds: Any = None,
    kappa_method: str | KappaMethod = "exact",
    backend: str | Backend = "auto",
    max_iterations: int = constants.MAX_MOAS_ITERATIONS,
) -> PolynomialReferenceGovernor:
    """A reference governor that keeps polynomial constraints of a linear system.

    Parameters
    ----------
    system : control.StateSpace or tuple of array_like
        Discrete-time ``x+ = A x + B v`` whose input is the reference ``v`` (a ``StateSpace``
        with ``dt > 0`` or a pair ``(A, B)``).
    constraints : Constraint or sequence of Constraint
        Made from :func:`refgov.variables` of this system, e.g. ``[u ** 2 <= 1,
        x[0] * x[1] <= 1]``.
    decay : float or sequence of float
        The fallback ``v+ = decay v`` in (0, 1), one factor or one per input.
    bounds : float, sequence or dict, optional
        A box on the states and references (see :func:`admissible_set`), needed when the
        constraints alone leave the set unbounded.
    kappa_method, backend
        As for :class:`~refgov.core.governors.polynomial.PolynomialReferenceGovernor`.
    max_iterations : int, optional
        Cap on the MOAS steps.

    Returns
    -------
    PolynomialReferenceGovernor
        ``governor.step(x, v_prev, v_nom)`` gives a
        :class:`~refgov.core.governors.polynomial.GovernorStep` (``v``, ``kappa``,
        ``admissible``) with ``x`` of shape (n,) and ``v_prev``, ``v_nom`` of shape (m,);
        ``governor.admissible_set`` is the set.

    Raises
    ------
    ConfigError, NotStableError, IterationLimitError, SolverError
        As :func:`admissible_set`.

    Examples
    --------
    >>> import numpy as np
    >>> from refgov.core.variables import variables
    >>> x, v = variables((np.array([[0.5]]), np.array([[0.5]])))
    >>> governor = reference_governor((np.array([[0.5]]), np.array([[0.5]])),
    ...                               [x[0] <= 1, x[0] >= -1], decay=0.9, bounds=5.0)
    >>> step = governor.step([0.0], [0.0], [3.0])  # v = 3 would take x to 1.5 at once
    >>> bool(step.kappa < 1.0 and 0.5 * step.v[0] <= 1.0 + 1e-9)  # x+ = 0.5 x + 0.5 v <= 1
    True
    """
    admissible = admissible_set(system, constraints, decay=decay, bounds=bounds,
                                max_iterations=max_iterations, name="governed")
    return PolynomialReferenceGovernor.from_set(admissible, kappa_method=kappa_method,
                                                backend=backend)

