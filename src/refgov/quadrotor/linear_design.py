"""The classic governor's set: the thrust limits made linear by intervals, an ordinary 8-dim MOAS.

This is the set one builds without the paper's lifting (the ``linear-rg`` policy). The rotor
thrusts are quadratic in the design state ``z = [v_x, theta, q, v_lon, v_y, phi, p, v_lat]``
only through ``theta v_x`` and ``phi v_y`` (Eq. 34). Over a box ``B = [lo, hi]`` on ``z`` each
such product lies in an interval, so each thrust is bounded by an affine function of ``z`` plus
a constant, and the limits ``T_lo <= T_i <= T_hi`` become linear rows that hold for every state
in ``B`` (:func:`interval_linearised_rows`, with the proof). The box is ``O_inf,Z1``'s bounding
box, the same box the lifted design bounds its monomials over.

**The set.** ``O_inf,L`` is the maximal output admissible set of the design system ``z+ = A_z z``
(:func:`refgov.quadrotor.closed_loop.design_system`) under

1. the rows of ``O_inf,Z1`` (pitch and roll limits, the torque limits implied by the thrust
   band; :func:`refgov.quadrotor.design.linear_constraint_rows`),
2. the box rows ``lo <= z <= hi``,
3. the interval-linearised thrust rows over that box,

computed by :func:`refgov.core.sets.maximal_admissible_set` and wrapped as an
:class:`~refgov.core.sets.AdmissibleSet` over the degree-1 basis ``monomial_basis(8, 1)``, so the
paper's governor (:class:`~refgov.core.governors.PolynomialReferenceGovernor`) runs on it unchanged:
every row is then linear in kappa and the exact kappa is the classic one.

**Why it is sound (every state it admits keeps the true envelope).** Let ``z`` be in
``O_inf,L`` and ``z_k = A_z^k z``. By definition every ``z_k`` meets rows 1-3. Row 2 puts ``z_k``
in ``B``; on ``B`` rows 3 imply ``T_lo <= T_i(z_k) <= T_hi`` (:func:`interval_linearised_rows`);
rows 1 are the angle limits. So the whole future of ``z`` keeps the thrust band and the angle
limits: ``O_inf,L`` is contained in the set of states whose future keeps the envelope. It is
also contained in ``O_inf,Z`` on real states: ``lift(z_k) = Phi^k lift(z)`` meets the thrust
rows of (34) (the thrusts are within the band), the angle and torque rows (rows 1), and the box
rows of ``O_inf,Z`` (interval bounds of each monomial over the same ``B``, and ``z_k`` is in
``B``). ``tests/quadrotor/test_linear_design.py`` checks both by brute force.

The design is cached like the nominal one (:mod:`refgov.io.cache`): keyed on the parameters, the
tolerances, refgov's version, the design sources and this module's own source.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from refgov.base import constants
from refgov.io.cache import CacheSetting, cache_key, read_entry, resolve_cache_dir, write_entry
from refgov.base.errors import CacheError, ConfigError
from refgov.core.governors import PolynomialReferenceGovernor
from refgov.core.monomials import MonomialBasis, monomial_bounds, monomial_basis
from refgov.base.options import Backend, KappaMethod
from refgov.quadrotor.closed_loop import design_system
from refgov.quadrotor.design import REFERENCE_INDEX, EnvelopeDesign, linear_constraint_rows
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import design_thrust_bounds, rotor_thrust_polynomials
from refgov.core.sets.admissible import AdmissibleSet
from refgov.core.sets.moas import maximal_admissible_set
from refgov.core.sets.polyhedron import Polyhedron

__all__ = [
    "LinearEnvelopeDesign",
    "compute_linear_design",
    "interval_linearised_rows",
    "linear_design_cache_key",
    "linear_envelope_design",
]


def interval_linearised_rows(
    coefficients: Any,
    exponents: Any,
    lower: Any,
    upper: Any,
    box_lower: Any,
    box_upper: Any,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Linear rows over ``z`` that imply ``lower <= p(z) <= upper`` for every ``z`` in a box.

    Each output is split into its affine part and the rest,
    ``p_i(z) = c_i + l_i . z + N_i(z)`` with ``N_i(z) = sum_k a_ik m_k(z)`` over its monomials of
    degree >= 2. Over the box each monomial lies in its exact range ``[mlo_k, mhi_k]``
    (:func:`refgov.core.monomials.monomial_bounds`), so ``a_ik m_k(z)`` lies in
    ``[min(a_ik mlo_k, a_ik mhi_k), max(...)]``, and summing,
    ``nlo_i <= N_i(z) <= nhi_i`` for every ``z`` in the box. The rows are::

        l_i . z  <=  upper_i - c_i - nhi_i        (implies p_i(z) <= c_i + l_i.z + nhi_i <= upper_i)
       -l_i . z  <=  c_i + nlo_i - lower_i        (implies p_i(z) >= c_i + l_i.z + nlo_i >= lower_i)

    Proof: for ``z`` in the box, ``p_i(z) = c_i + l_i.z + N_i(z) <= c_i + l_i.z + nhi_i``, and the
    first row makes the right side at most ``upper_i``; the lower side is the same with ``nlo_i``.
    When the monomials of ``N_i`` share no variable (the quadrotor's ``theta v_x`` and
    ``phi v_y``), each can reach its end of the interval independently, so ``[nlo_i, nhi_i]`` is
    the exact range of ``N_i`` over the box: the rows are the tightest linear rows of this form.

    Parameters
    ----------
    coefficients : array_like, shape (m, K)
    exponents : array_like of int, shape (K, n)
        The polynomials ``p_i(z) = sum_k coefficients[i, k] prod_j z_j^exponents[k, j]``.
    lower, upper : float or array_like, shape (m,)
        Bounds per output (an infinite bound gives no row).
    box_lower, box_upper : array_like, shape (n,)
        The box on ``z`` over which the rows are valid.

    Returns
    -------
    H : ndarray, shape (r, n)
    h : ndarray, shape (r,)
        For each output: its upper row, then its lower row (finite bounds only).
    nonlinear_lower, nonlinear_upper : ndarray, shape (m,)
        ``nlo_i``, ``nhi_i``: the range of each output's part of degree >= 2 over the box.

    Raises
    ------
    ConfigError
        On mismatched shapes, NaN bounds or an empty box.
    """
    C = np.atleast_2d(np.asarray(coefficients, dtype=float))
    E = np.atleast_2d(np.asarray(exponents, dtype=np.int64))
    if E.ndim != 2 or C.shape[1] != E.shape[0]:
        raise ConfigError(f"coefficients {C.shape} do not match exponents {E.shape}")
    m, n = C.shape[0], E.shape[1]
    degree = E.sum(axis=1)
    lo_box = np.asarray(box_lower, dtype=float).reshape(-1)
    hi_box = np.asarray(box_upper, dtype=float).reshape(-1)
    if lo_box.shape != (n,) or hi_box.shape != (n,) or np.any(~(lo_box <= hi_box)):
        raise ConfigError(f"the box must be {n} finite pairs with lower <= upper")
    lower_array = np.broadcast_to(np.asarray(lower, dtype=float), (m,))
    upper_array = np.broadcast_to(np.asarray(upper, dtype=float), (m,))
    if np.any(np.isnan(lower_array)) or np.any(np.isnan(upper_array)):
        raise ConfigError("constraint bounds must not be NaN")

    constant = C[:, degree == 0].sum(axis=1)
    linear = np.zeros((m, n))
    for k in np.flatnonzero(degree == 1):
        linear[:, int(np.argmax(E[k]))] += C[:, k]
    nonlinear = np.flatnonzero(degree >= 2)
    nlo, nhi = np.zeros(m), np.zeros(m)
    if nonlinear.size:
        basis = MonomialBasis.from_exponents(E[nonlinear], n)
        mlo, mhi = monomial_bounds(basis, lo_box, hi_box)
        for k in nonlinear:
            j = basis.index(tuple(int(e) for e in E[k]))
            ends = np.stack([C[:, k] * mlo[j], C[:, k] * mhi[j]])
            nlo += ends.min(axis=0)
            nhi += ends.max(axis=0)
    rows: list[np.ndarray] = []
    bounds: list[float] = []
    for i in range(m):
        if np.isfinite(upper_array[i]):
            rows.append(linear[i])
            bounds.append(upper_array[i] - constant[i] - nhi[i])
        if np.isfinite(lower_array[i]):
            rows.append(-linear[i])
            bounds.append(constant[i] + nlo[i] - lower_array[i])
    H = np.array(rows, dtype=float).reshape(len(rows), n)
    return H, np.array(bounds, dtype=float), nlo, nhi


@dataclass(frozen=True)
class LinearEnvelopeDesign:
    """The ``linear-rg`` set and what produced it.

    Attributes
    ----------
    params : QuadrotorParameters
    L : AdmissibleSet
        ``O_inf,L`` over ``monomial_basis(8, 1)`` (``z`` itself), with ``reference_index =
        REFERENCE_INDEX`` and ``decay = params.decay_factor``.
    box_lower, box_upper : ndarray, shape (8,)
        The box ``B`` on ``z`` (``O_inf,Z1``'s bounding box) the thrust rows are valid on.
    thrust_term_lower, thrust_term_upper : ndarray, shape (4,)
        The range over ``B`` of each rotor thrust's bilinear part (``theta v_x``, ``phi v_y``
        terms), N: what the linear rows give up against the exact thrusts.
    from_cache : bool
        Whether it came from the disk cache.
    """

    params: QuadrotorParameters
    L: AdmissibleSet
    box_lower: np.ndarray = field(repr=False)
    box_upper: np.ndarray = field(repr=False)
    thrust_term_lower: np.ndarray = field(repr=False)
    thrust_term_upper: np.ndarray = field(repr=False)
    from_cache: bool = False

    @property
    def lifting(self) -> str:
        """``"none"``: the set lives on ``z`` itself (for summaries beside the lifted designs)."""
        return "none"

    def reference_governor(
        self, kappa_method: str | KappaMethod = "exact", backend: str | Backend = "auto"
    ) -> PolynomialReferenceGovernor:
        """The paper's governor on ``O_inf,L`` (degree-1 basis: the classic linear governor)."""
        return PolynomialReferenceGovernor.from_set(self.L, kappa_method=kappa_method, backend=backend)

    def summary(self) -> dict[str, Any]:
        """Size of the set and the thrust intervals, N."""
        return {
            "L": self.L.summary(),
            "thrust_term_lower_N": self.thrust_term_lower.tolist(),
            "thrust_term_upper_N": self.thrust_term_upper.tolist(),
            "from_cache": self.from_cache,
        }


def _own_source_digest() -> str:
    return hashlib.sha256(Path(__file__).read_bytes()).hexdigest()


def linear_design_cache_key(params: QuadrotorParameters) -> str:
    """Key of a linear design: as :func:`refgov.quadrotor.design.design_cache_key`, plus this
    module's source (it is not among :data:`refgov.io.cache.DESIGN_SOURCES`)."""
    return cache_key(
        [
            "linear-envelope",
            params.fingerprint(),
            repr(constants.REDUNDANCY_TOL),
            repr(constants.LP_FEASIBILITY_TOL),
            repr(constants.MAX_MOAS_ITERATIONS),
            _own_source_digest(),
        ]
    )


def compute_linear_design(
    params: QuadrotorParameters, design: EnvelopeDesign | None = None
) -> LinearEnvelopeDesign:
    """Compute ``O_inf,L`` from scratch (module docstring for the rows and the proof).

    Parameters
    ----------
    params
        The vehicle.
    design
        Its nominal design, whose ``O_inf,Z1`` gives the box; computed here (``O_inf,Z1``
        alone) when None.

    Raises
    ------
    ConfigError
        If ``design`` belongs to other parameters, or the interval bounds leave the origin
        outside the thrust rows (the box is too large for a linear design to exist).
    """
    A_z = design_system(params)
    H1, h1 = linear_constraint_rows(params)
    if design is not None:
        if design.params.fingerprint() != params.fingerprint():
            raise ConfigError("the nominal design given belongs to other parameters")
        z1 = design.Z1.polyhedron
    else:
        z1 = maximal_admissible_set(A_z, H1, h1).polyhedron
    box_lower, box_upper = z1.coordinate_bounds()
    coefficients, exponents = rotor_thrust_polynomials(params)
    H_T, h_T, term_lo, term_hi = interval_linearised_rows(
        coefficients, exponents, *design_thrust_bounds(params), box_lower, box_upper
    )
    if np.any(h_T <= 0.0):
        raise ConfigError(
            "the interval-linearised thrust rows exclude hover: the bilinear terms' range over "
            "O_inf,Z1's box exceeds the thrust margin (no linear design exists)"
        )
    eye = np.eye(8)
    H = np.vstack([H1, eye, -eye, H_T])
    h = np.concatenate([h1, box_upper, -box_lower, h_T])
    result = maximal_admissible_set(A_z, H, h)
    poly: Polyhedron = result.polyhedron
    L = AdmissibleSet(
        H=poly.H, h=poly.h, basis=monomial_basis(8, 1), dynamics=A_z,
        reference_index=REFERENCE_INDEX, decay=(params.decay_factor,) * len(REFERENCE_INDEX),
        name="L", t_star=int(result.t_star), rows_total=int(result.rows_total),
        seconds=float(result.seconds),
    )
    return LinearEnvelopeDesign(params, L, box_lower, box_upper, term_lo, term_hi)


_FIELDS = ("H", "h", "A", "t_star", "rows_total", "seconds", "box_lower", "box_upper",
           "term_lower", "term_upper")


def _arrays(design: LinearEnvelopeDesign) -> dict[str, np.ndarray]:
    s = design.L
    return {
        "H": np.asarray(s.H), "h": np.asarray(s.h), "A": np.asarray(s.dynamics),
        "t_star": np.array(s.t_star), "rows_total": np.array(s.rows_total),
        "seconds": np.array(s.seconds), "box_lower": design.box_lower,
        "box_upper": design.box_upper, "term_lower": design.thrust_term_lower,
        "term_upper": design.thrust_term_upper,
    }


def _load(path: Path, key: str, params: QuadrotorParameters) -> LinearEnvelopeDesign:
    """Read a cache file; :class:`CacheError` if it is corrupt, stale or inconsistent."""
    arrays = read_entry(path, key)
    if set(arrays) != set(_FIELDS):
        raise CacheError(f"{path} fails its checksum")
    try:
        L = AdmissibleSet(
            H=arrays["H"], h=arrays["h"], basis=monomial_basis(8, 1), dynamics=arrays["A"],
            reference_index=REFERENCE_INDEX, decay=(params.decay_factor,) * len(REFERENCE_INDEX),
            name="L", t_star=int(arrays["t_star"]), rows_total=int(arrays["rows_total"]),
            seconds=float(arrays["seconds"]),
        )
    except ValueError as exc:
        raise CacheError(f"{path}: {exc}") from exc
    return LinearEnvelopeDesign(params, L, arrays["box_lower"], arrays["box_upper"],
                                arrays["term_lower"], arrays["term_upper"], from_cache=True)


def linear_envelope_design(
    params: QuadrotorParameters,
    *,
    design: EnvelopeDesign | None = None,
    cache: CacheSetting = None,
) -> LinearEnvelopeDesign:
    """``O_inf,L`` from the disk cache when a valid entry exists, else computed (and cached).

    Parameters
    ----------
    params
        The vehicle.
    design
        Its nominal design (saves recomputing ``O_inf,Z1``), optional.
    cache
        As for :func:`refgov.quadrotor.design.design_envelope`: None uses ``$REFGOV_CACHE_DIR``
        when set and no disk cache otherwise, True the per-user folder, a path that folder,
        False nothing.
    """
    key = linear_design_cache_key(params)
    folder = resolve_cache_dir(cache)
    path = None if folder is None else folder / f"linear-envelope-{key}.npz"
    if path is not None and path.exists():
        try:
            return _load(path, key, params)
        except CacheError:
            pass  # corrupt or stale: recompute and overwrite
    result = compute_linear_design(params, design)
    if path is not None:
        write_entry(path, key, _arrays(result))
    return result
