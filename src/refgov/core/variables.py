"""Polynomial variables of a linear system: constraints written as expressions.

``x, v = variables(sys)`` gives the state ``x`` (``n`` entries) and the reference input ``v``
(``m`` entries) of ``x+ = A x + B v`` as numpy object arrays of :class:`Expression`. Expressions
combine with ``+ - * **`` (non-negative integer powers), numbers and float arrays (``K @ x``), and
a comparison ``expr <= c`` or ``expr >= c`` is a :class:`Constraint`, the polynomial form
``p(z) <= c`` over the augmented state ``z = [x, v]`` that :func:`refgov.core.factory.
reference_governor` lifts into linear rows.

Every expression carries the :class:`VariableSpace` it was made in (the system's ``A`` and
``B``), so expressions of two different systems cannot be mixed by mistake. Its polynomial is
a one-output :class:`refgov.core.lifting.Polynomial` in the ``n + m`` variables of ``z``.
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from refgov.base.errors import ConfigError
from refgov.core.lifting import Polynomial, polynomial_from_terms
from refgov.core.systems import _looks_like_statespace, as_discrete_matrix

__all__ = ["Constraint", "Expression", "ExpressionArray", "VariableSpace", "system_matrices",
           "variables"]

#: numpy ufuncs that keep a polynomial a polynomial (applied entry by entry, object dtype).
_POLYNOMIAL_UFUNCS = frozenset({
    np.add, np.subtract, np.multiply, np.matmul, np.negative, np.positive, np.power,
    np.true_divide, np.square, np.less_equal, np.greater_equal,
})


# --------------------------------------------------------------------------------------------
# The system and its variables
# --------------------------------------------------------------------------------------------


def system_matrices(system: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of a discrete-time system ``x+ = A x + B v`` whose input is the reference.

    Parameters
    ----------
    system : control.StateSpace or tuple of array_like
        A python-control ``StateSpace`` with ``dt > 0`` (its ``C`` and ``D`` are not used), or a
        pair ``(A, B)``; a 1-D ``B`` is one input column.

    Returns
    -------
    A : numpy.ndarray, shape (n, n)
    B : numpy.ndarray, shape (n, m)

    Raises
    ------
    ConfigError
        If the system is continuous-time, not a ``StateSpace`` or a pair, or the shapes or
        entries are wrong.
    """
    if _looks_like_statespace(system):
        a_matrix, b_given = as_discrete_matrix(system), system.B
    elif isinstance(system, (tuple, list)) and len(system) == 2:
        a_matrix, b_given = as_discrete_matrix(system[0]), system[1]
    else:
        raise ConfigError(
            "the system must be a discrete-time python-control StateSpace or a pair (A, B), "
            f"got {type(system).__name__}"
        )
    n = a_matrix.shape[0]
    try:
        b_matrix = np.array(b_given, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"B must be a real matrix, got {type(b_given).__name__}") from None
    if b_matrix.ndim == 1 and b_matrix.size == n:
        b_matrix = b_matrix.reshape(n, 1)
    if b_matrix.ndim != 2 or b_matrix.shape[0] != n or b_matrix.shape[1] == 0:
        raise ConfigError(f"B must have shape ({n}, m) with m >= 1 inputs, got {b_matrix.shape}")
    if not np.all(np.isfinite(b_matrix)):
        raise ConfigError("B has non-finite entries")
    return a_matrix, b_matrix


@dataclass(frozen=True, eq=False)
class VariableSpace:
    """The variables ``z = [x, v]`` of one system ``x+ = A x + B v``.

    Parameters
    ----------
    A : numpy.ndarray, shape (n, n)
    B : numpy.ndarray, shape (n, m)

    Notes
    -----
    Two spaces are equal when their ``A`` and ``B`` are (the same system built twice); the
    names are ``x0 .. x{n-1}`` and ``v0 .. v{m-1}``.
    """

    A: np.ndarray
    B: np.ndarray

    def __post_init__(self) -> None:
        for array in (self.A, self.B):
            array.setflags(write=False)

    @property
    def n_states(self) -> int:
        """Number of states ``n``."""
        return int(self.A.shape[0])

    @property
    def n_inputs(self) -> int:
        """Number of reference inputs ``m``."""
        return int(self.B.shape[1])

    @property
    def n_vars(self) -> int:
        """Number of variables of ``z = [x, v]``: ``n + m``."""
        return self.n_states + self.n_inputs

    @property
    def names(self) -> list[str]:
        """``["x0", ..., "v0", ...]``, in the order of ``z``."""
        return [f"x{i}" for i in range(self.n_states)] + [f"v{j}" for j in range(self.n_inputs)]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, VariableSpace):
            return NotImplemented
        return self is other or (
            self.A.shape == other.A.shape and self.B.shape == other.B.shape
            and bool(np.array_equal(self.A, other.A)) and bool(np.array_equal(self.B, other.B))
        )

    def __hash__(self) -> int:
        return hash((self.A.shape, self.B.shape, self.A.tobytes(), self.B.tobytes()))

    def __repr__(self) -> str:
        return f"VariableSpace({self.n_states} states x, {self.n_inputs} references v)"

    def variable(self, index: int) -> Expression:
        """The expression ``z_index`` (a state for ``index < n``, else a reference).

        Parameters
        ----------
        index : int
            Position in ``z = [x, v]``.

        Returns
        -------
        Expression

        Raises
        ------
        ConfigError
            If the index is outside ``[0, n + m)``.
        """
        if not 0 <= index < self.n_vars:
            raise ConfigError(f"variable index {index} is outside [0, {self.n_vars})")
        exponent = tuple(int(i == index) for i in range(self.n_vars))
        return Expression(self, polynomial_from_terms(self.n_vars, {exponent: 1.0}))


def variables(system: Any) -> tuple[ExpressionArray, ExpressionArray]:
    """The polynomial variables of a system's state and reference input.

    Parameters
    ----------
    system : control.StateSpace or tuple of array_like
        As for :func:`system_matrices`: a discrete-time ``StateSpace`` or a pair ``(A, B)``.

    Returns
    -------
    x : ExpressionArray, shape (n,)
        The states ``x0 .. x{n-1}``.
    v : ExpressionArray, shape (m,)
        The reference inputs ``v0 .. v{m-1}``.

    Raises
    ------
    ConfigError
        As :func:`system_matrices`.

    Examples
    --------
    >>> import numpy as np
    >>> x, v = variables((np.array([[0.5]]), np.array([[1.0]])))
    >>> x[0] * v[0] <= 1
    Constraint(x0*v0 <= 1)
    """
    a_matrix, b_matrix = system_matrices(system)
    space = VariableSpace(a_matrix, b_matrix)
    z = [space.variable(i) for i in range(space.n_vars)]
    return _expression_array(z[: space.n_states]), _expression_array(z[space.n_states:])


# --------------------------------------------------------------------------------------------
# Expressions
# --------------------------------------------------------------------------------------------


def _number(value: Any) -> float | None:
    """``value`` as a float when it is a real number (numpy scalars and 0-d arrays included)."""
    if isinstance(value, (numbers.Real, np.number)) and not isinstance(value, (bool, np.bool_)):
        if isinstance(value, (complex, np.complexfloating)):
            return None
        return float(value)
    if isinstance(value, np.ndarray) and value.shape == () and value.dtype.kind in "iuf":
        return float(value)
    return None


def _format_coefficient(value: float) -> str:
    return f"{value:.6g}"


def _paren(expression: Expression) -> str:
    """The repr, parenthesised when it has more than one term."""
    text = repr(expression)
    return f"({text})" if len(expression._terms) > 1 else text


class Expression:
    """A polynomial in the variables ``z = [x, v]`` of one system.

    Built from :func:`variables`; combine with ``+ - * **`` and numbers, compare with ``<=`` /
    ``>=`` to get a :class:`Constraint`. Division by a number is allowed; anything that is not
    a polynomial (``1 / x0``, ``x0 ** 0.5``, ``np.sin(x0)``, ``abs(x0)``) raises
    :class:`~refgov.base.errors.ConfigError`.

    Parameters
    ----------
    space : VariableSpace
        The system the variables belong to.
    polynomial : refgov.core.lifting.Polynomial
        One output over the ``n + m`` variables of ``z``.

    Raises
    ------
    ConfigError
        If the polynomial does not have one output over ``space.n_vars`` variables.
    """

    __slots__ = ("_terms", "polynomial", "space")

    def __init__(self, space: VariableSpace, polynomial: Polynomial) -> None:
        if polynomial.n_outputs != 1 or polynomial.n_vars != space.n_vars:
            raise ConfigError(f"an expression is one polynomial in {space.n_vars} variables")
        self.space = space
        self.polynomial = polynomial
        # exponent -> coefficient, exact zeros dropped (x0 - x0 has no term)
        terms: dict[tuple[int, ...], float] = {}
        for exponent, coefficient in zip(polynomial.exponents, polynomial.coefficients[0]):
            key = tuple(int(e) for e in exponent)
            terms[key] = terms.get(key, 0.0) + float(coefficient)
        self._terms = {key: c for key, c in terms.items() if c != 0.0}

    # -- construction ------------------------------------------------------------------------

    def _new(self, terms: Mapping[tuple[int, ...], float]) -> Expression:
        kept = {key: c for key, c in terms.items() if c != 0.0}
        return Expression(self.space, polynomial_from_terms(self.space.n_vars, kept))

    def _constant(self, value: float) -> Expression:
        return self._new({(0,) * self.space.n_vars: value})

    def _coerce(self, other: Any, operation: str) -> Expression | None:
        """``other`` as an expression of this space, None if it is not a number or expression."""
        if isinstance(other, Expression):
            if other.space != self.space:
                raise ConfigError(
                    f"cannot {operation} expressions of two different systems ({self.space} and "
                    f"{other.space}); build both from one refgov.variables(sys)"
                )
            return other
        value = _number(other)
        return None if value is None else self._constant(value)

    # -- properties --------------------------------------------------------------------------

    @property
    def terms(self) -> dict[tuple[int, ...], float]:
        """``{exponent over z: coefficient}`` (a copy), exact zeros left out."""
        return dict(self._terms)

    @property
    def degree(self) -> int:
        """Largest total degree of a term (0 for a constant)."""
        return max((sum(key) for key in self._terms), default=0)

    @property
    def constant(self) -> float:
        """The constant term."""
        return self._terms.get((0,) * self.space.n_vars, 0.0)

    def __call__(self, x: Any, v: Any) -> float:
        """The value at the state ``x`` (shape (n,)) and the reference ``v`` (shape (m,))."""
        return float(self.polynomial(_compose(self.space, x, v))[0])

    def __repr__(self) -> str:
        names = self.space.names
        ordered = sorted(self._terms.items(), key=lambda item: _term_order(item[0]))
        parts: list[str] = []
        for exponent, coefficient in ordered:
            factors = [name if power == 1 else f"{name}^{power}"
                       for name, power in zip(names, exponent) if power]
            magnitude = abs(coefficient)
            if not factors:
                body = _format_coefficient(magnitude)
            elif magnitude == 1.0:
                body = "*".join(factors)
            else:
                body = _format_coefficient(magnitude) + "*" + "*".join(factors)
            sign = "-" if coefficient < 0 else "+"
            parts.append(("-" + body if sign == "-" else body) if not parts else f" {sign} {body}")
        return "".join(parts) if parts else "0"

    # -- arithmetic --------------------------------------------------------------------------

    def __add__(self, other: Any) -> Expression:
        operand = self._coerce(other, "add")
        if operand is None:
            return NotImplemented
        terms = dict(self._terms)
        for key, c in operand._terms.items():
            terms[key] = terms.get(key, 0.0) + c
        return self._new(terms)

    __radd__ = __add__

    def __neg__(self) -> Expression:
        return self._new({key: -c for key, c in self._terms.items()})

    def __pos__(self) -> Expression:
        return self

    def __sub__(self, other: Any) -> Expression:
        operand = self._coerce(other, "subtract")
        return NotImplemented if operand is None else self + (-operand)

    def __rsub__(self, other: Any) -> Expression:
        operand = self._coerce(other, "subtract")
        return NotImplemented if operand is None else operand + (-self)

    def __mul__(self, other: Any) -> Expression:
        operand = self._coerce(other, "multiply")
        if operand is None:
            return NotImplemented
        # (sum_a c_a z^a)(sum_b d_b z^b) = sum_{a,b} c_a d_b z^(a+b)
        terms: dict[tuple[int, ...], float] = {}
        for key_a, c_a in self._terms.items():
            for key_b, c_b in operand._terms.items():
                key = tuple(i + j for i, j in zip(key_a, key_b))
                terms[key] = terms.get(key, 0.0) + c_a * c_b
        return self._new(terms)

    __rmul__ = __mul__

    def __truediv__(self, other: Any) -> Expression:
        value = _number(other)
        if value is None:
            if isinstance(other, Expression):
                raise ConfigError(f"{_paren(self)} / {_paren(other)} is not a polynomial: divide by numbers only")
            return NotImplemented
        if value == 0.0:
            raise ConfigError(f"{_paren(self)} / 0: division by zero")
        return self * (1.0 / value)

    def __rtruediv__(self, other: Any) -> Expression:
        raise ConfigError(f"{other!r} / {_paren(self)} is not a polynomial: divide by numbers only")

    def __pow__(self, power: Any) -> Expression:
        value = _number(power)
        if value is None or not value.is_integer() or value < 0:
            raise ConfigError(
                f"{_paren(self)} ** {power!r} is not a polynomial: powers must be non-negative integers"
            )
        result = self._constant(1.0)
        for _ in range(int(value)):  # repeated products: exact exponent bookkeeping
            result = result * self
        return result

    def __rpow__(self, base: Any) -> Expression:
        raise ConfigError(f"{base!r} ** {_paren(self)} is not a polynomial: the exponent must be a number")

    def __abs__(self) -> Expression:
        raise ConfigError(
            f"abs({self!r}) is not a polynomial: write two constraints, expr <= c and expr >= -c"
        )

    def __float__(self) -> float:
        raise ConfigError(f"{self!r} is a polynomial of the system's variables, not a number")

    # -- comparisons -------------------------------------------------------------------------

    def __le__(self, other: Any) -> Constraint:
        operand = self._coerce(other, "compare")
        if operand is None:
            return NotImplemented
        return Constraint(self - operand, f"{self!r} <= {operand!r}")

    def __ge__(self, other: Any) -> Constraint:
        operand = self._coerce(other, "compare")
        if operand is None:
            return NotImplemented
        return Constraint(operand - self, f"{self!r} >= {operand!r}")

    def __lt__(self, other: Any) -> Constraint:
        raise ConfigError("strict inequalities are not supported (admissible sets are closed): use <=")

    def __gt__(self, other: Any) -> Constraint:
        raise ConfigError("strict inequalities are not supported (admissible sets are closed): use >=")

    # numpy: ufuncs on an expression go through ExpressionArray's checks (a 0-d array of it)
    def __array_ufunc__(self, ufunc: Any, method: str, *inputs: Any, **kwargs: Any) -> Any:
        wrapped = [_plain(item).view(ExpressionArray) if isinstance(item, Expression) else item
                   for item in inputs]
        return getattr(ufunc, method)(*wrapped, **kwargs)


def _term_order(exponent: tuple[int, ...]) -> tuple[int, tuple[int, ...]]:
    """Print order: highest degree first, then by the variables in ``z`` order (x0 before x1)."""
    indices = tuple(i for i, power in enumerate(exponent) for _ in range(power))
    return (-len(indices), indices) if indices else (1, ())


def _compose(space: VariableSpace, x: Any, v: Any) -> np.ndarray:
    """``z = [x, v]`` checked against the space's shapes."""
    x_array = np.asarray(x, dtype=float).reshape(-1)
    v_array = np.asarray(v, dtype=float).reshape(-1)
    if x_array.shape != (space.n_states,) or v_array.shape != (space.n_inputs,):
        raise ConfigError(
            f"need x with {space.n_states} and v with {space.n_inputs} entries, got "
            f"{np.shape(x)} and {np.shape(v)}"
        )
    return np.concatenate([x_array, v_array])


# --------------------------------------------------------------------------------------------
# Arrays of expressions
# --------------------------------------------------------------------------------------------


class ExpressionArray(np.ndarray):
    """A numpy object array of :class:`Expression`, whose comparisons give constraints.

    A plain object array compares entry by entry and then asks each answer for a truth value;
    this subclass keeps the answers (an object array of :class:`Constraint`), and refuses numpy
    functions that are not polynomial (``np.sin``, ``np.sqrt``, ``np.abs``...) with a
    :class:`~refgov.base.errors.ConfigError`. Arithmetic with float arrays (``K @ x``,
    ``N * v``) keeps the subclass.

    Parameters
    ----------
    shape, dtype, ...
        As :class:`numpy.ndarray`; make one with :func:`variables` or from expressions.
    """

    def __array_ufunc__(self, ufunc: Any, method: str, *inputs: Any, **kwargs: Any) -> Any:
        if ufunc in (np.less, np.greater):
            raise ConfigError("strict inequalities are not supported (admissible sets are closed): "
                              "use <= or >=")
        if ufunc not in _POLYNOMIAL_UFUNCS:
            raise ConfigError(
                f"np.{ufunc.__name__} of polynomial variables is not a polynomial: constraints "
                "must be polynomials in the state and reference (+ - * ** and numbers)"
            )
        if ufunc in (np.less_equal, np.greater_equal):
            kwargs["dtype"] = object  # keep each comparison's Constraint, no truth value asked
        plain = [_plain(item) for item in inputs]
        if "out" in kwargs:
            kwargs["out"] = tuple(_plain(item) for item in kwargs["out"])
        result = getattr(ufunc, method)(*plain, **kwargs)
        if isinstance(result, np.ndarray) and result.dtype == object and ufunc not in (
                np.less_equal, np.greater_equal):
            return result.view(ExpressionArray)
        return result

    def __float__(self) -> float:
        raise ConfigError("an array of polynomial expressions is not a number")


def _plain(item: Any) -> Any:
    """An operand numpy can loop over without coming back here: plain object arrays."""
    if isinstance(item, Expression):
        cell = np.empty((), dtype=object)
        cell[()] = item
        return cell
    if isinstance(item, ExpressionArray):
        return item.view(np.ndarray)
    return item


def _expression_array(items: list[Expression]) -> ExpressionArray:
    array = np.empty(len(items), dtype=object)
    for i, item in enumerate(items):
        array[i] = item
    return array.view(ExpressionArray)


# --------------------------------------------------------------------------------------------
# Constraints
# --------------------------------------------------------------------------------------------


class Constraint:
    """``p(z) <= upper``: a polynomial constraint on ``z = [x, v]`` (``expr >= c`` is negated).

    Made by comparing expressions (``x[0] * x[1] <= 1``); ``lhs <= rhs`` is held as
    ``p = lhs - rhs`` without its constant term ``c0``, and ``upper = -c0``.

    Parameters
    ----------
    difference : Expression
        ``lhs - rhs`` (``<= 0``).
    text : str
        How it was written, for the repr.

    Raises
    ------
    ConfigError
        If the constraint has no variables (a comparison of constants).
    """

    __slots__ = ("expression", "text", "upper")

    def __init__(self, difference: Expression, text: str) -> None:
        if difference.degree == 0:
            raise ConfigError(f"the constraint {text} has no variables: it constrains nothing")
        terms = difference.terms
        offset = terms.pop((0,) * difference.space.n_vars, 0.0)
        #: p(z) without its constant: p(z) + c0 <= 0  <=>  p(z) <= -c0
        self.expression = difference._new(terms)
        self.upper = -offset
        self.text = text

    @property
    def space(self) -> VariableSpace:
        """The system of the constraint's variables."""
        return self.expression.space

    @property
    def degree(self) -> int:
        """Total degree of the polynomial."""
        return self.expression.degree

    @property
    def polynomial(self) -> Polynomial:
        """``p`` as a one-output :class:`refgov.core.lifting.Polynomial` over ``z``."""
        return self.expression.polynomial

    def residual(self, x: Any, v: Any) -> float:
        """``p(z) - upper`` at ``z = [x, v]``: the constraint holds when it is ``<= 0``.

        Parameters
        ----------
        x : array_like, shape (n,)
            The state.
        v : array_like, shape (m,)
            The reference.

        Returns
        -------
        float
        """
        return self.expression(x, v) - self.upper

    def __bool__(self) -> bool:
        raise ConfigError(
            f"the constraint {self.text} has no truth value; compare arrays made by "
            "refgov.variables (not plain object arrays) and pass the constraints to "
            "refgov.reference_governor"
        )

    def __repr__(self) -> str:
        return f"Constraint({self.text})"
