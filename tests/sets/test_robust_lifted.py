"""Tests of refgov.core.sets.robust_lifted: the tube for quadratic constraints on the lifted system.

The lifted set is checked on real lifted points ``lift(z)`` only (it is not invariant in the
lifted space): rejection-sampled states of the set and points on its boundary, under random,
vertex and greedy disturbance sequences for 300 steps, must stay in the set and meet every
constraint (with its extra set F and margin).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.linalg

from refgov.base.errors import (
    ConfigError,
    DisturbanceTooLargeError,
    NotStableError,
    UnboundedSetError,
)
from refgov.core.lifting import (
    box_constraint_rows,
    lifted_dynamics,
    monomial,
    monomial_basis,
    polynomial_constraint_rows,
)
from refgov.core.lifting import MonomialBasis
from refgov.core.sets import (
    Polyhedron,
    QuadraticConstraint,
    Zonotope,
    maximal_admissible_set,
    quadratic_constraints,
    region_box_constraints,
    robust_lifted_admissible_set,
    robust_maximal_admissible_set,
)
from robust_helpers import (
    TRAJECTORY_TOL,
    corners,
    disturbance_sequences,
    random_zonotope,
    sample_zonotope,
    worst_row,
)
from sets_helpers import random_stable_matrix

STEPS = 300


def lifted_case(seed: int, bilinear_bound: float = 0.3, with_output: bool = True):  # noqa: ANN201
    """n = 2..3, a robust box region R, ``z0 z1 <= b``, a random quadratic of an output
    ``y = M z`` with an extra set and a margin, and R's box rows. W is R's design set."""
    rng = np.random.default_rng(seed)
    n = 2 + seed % 2
    A = random_stable_matrix(rng, n, float(rng.uniform(0.6, 0.85)))
    d = 1 + (seed // 2) % 2
    E = rng.standard_normal((n, d))
    E /= np.linalg.norm(E, axis=0)
    W = (Zonotope.from_box(-0.03 * np.ones(d), 0.03 * np.ones(d)) if seed % 3
         else random_zonotope(rng, d, 3).scaled(0.015))
    box_H = np.vstack([np.eye(n), -np.eye(n)])
    region = robust_maximal_admissible_set(A, box_H, np.ones(2 * n), E, W).polyhedron
    basis = monomial_basis(n, 2)
    cons = quadratic_constraints([1.0], [monomial(n, {0: 1, 1: 1})], -np.inf, bilinear_bound)
    if with_output:
        M = rng.standard_normal((2, n)) * 0.7
        Q = rng.standard_normal((2, 2))
        cons.append(QuadraticConstraint(-1.0, rng.standard_normal(2) * 0.3, (Q + Q.T) / 4,
                                        output_map=M, margin=0.01, name="random quadratic",
                                        extra=Zonotope.from_box([-0.02, -0.01], [0.02, 0.01])))
    cons += region_box_constraints(region)
    return A, E, W, region, basis, cons


def real_points(res, rng: np.random.Generator, count: int) -> np.ndarray:  # noqa: ANN001
    """Rejection-sampled states with lift(z) in the set, and as many on its boundary."""
    poly, basis = res.polyhedron, res.basis
    lo, hi = res.region.coordinate_bounds()
    Z = rng.uniform(lo, hi, size=(20 * count, lo.size))
    inside = worst_row(poly, basis.lift(Z)) <= 0.0
    assert np.count_nonzero(inside) >= count and np.count_nonzero(~inside) >= count
    z_in, z_out = Z[inside][:count], Z[~inside][:count]
    boundary = []
    for a, b in zip(z_in, z_out):  # bisection on [a, b]: the last point found inside
        for _ in range(60):
            m = (a + b) / 2
            if worst_row(poly, basis.lift(m)) <= 0.0:
                a = m
            else:
                b = m
        boundary.append(a)
    boundary = np.array(boundary)
    assert np.all(worst_row(poly, basis.lift(boundary)) > -1e-9)
    return np.vstack([z_in, boundary])


def simulate_lifted(res, A, E, W, Z0, rng: np.random.Generator) -> None:  # noqa: ANN001
    """300 steps of random, vertex and greedy disturbances: lift(z) stays in the set and
    every constraint holds, with f at the corners of F and at random points of it."""
    poly, basis = res.polyhedron, res.basis
    V = corners(W) @ E.T
    checks = []
    for con in res.constraints:
        M = con.output_matrix(A.shape[0])
        F = con.extra if con.extra is not None else Zonotope.origin(con.output_dim)
        f = np.vstack([corners(F), sample_zonotope(F, rng, 8)])
        checks.append((con, M, f))
    for kind in ("random", "vertex", "greedy"):
        seq = disturbance_sequences(W, rng, kind, STEPS, Z0.shape[0])
        X = Z0.copy()
        for k in range(STEPS):
            assert np.max(worst_row(poly, basis.lift(X))) <= TRAJECTORY_TOL, (kind, k)
            for con, M, f in checks:
                y = X @ M.T
                values = con.evaluate(y[:, None, :] + f[None, :, :]) + con.margin
                assert np.max(values) <= TRAJECTORY_TOL, (kind, k, con.name)
            if seq is None:
                nxt = (X @ A.T)[:, None, :] + V[None, :, :]
                pick = np.argmax(worst_row(poly, basis.lift(nxt)), axis=1)
                X = nxt[np.arange(X.shape[0]), pick]
            else:
                X = X @ A.T + seq[k] @ E.T


# ------------------------------------------------------------------------ by hand
def test_scalar_square_constraint_by_hand() -> None:
    """``z+ = a z + w``, ``|w| <= wbar``, ``R = [-1, 1]``, ``-0.5 <= z^2 <= U`` on ``[z, z^2]``.

    ``Ybar = 1`` and ``e_k = wbar (1 - |a|^k)/(1 - |a|)``, so ``tau_k = 2 e_k + e_k^2`` for both
    rows (``|Q| = 1``). With ``a = 0.5, wbar = 0.1, U = 0.5``: ``tau_1 = 0.21`` and row 1,
    ``0.25 Z_2 <= 0.29``, is implied by row 0, ``Z_2 <= 0.5``; so is every later row, and
    ``t* = 0``: the set is ``|Z_1| <= 1, -0.5 <= Z_2 <= 0.5``. ``e_inf = 0.2``, ``tau_inf =
    0.44 < U``; W scaled by ``s`` fits while ``0.04 s^2 + 0.4 s < 0.5``, i.e.
    ``s < (sqrt(0.24) - 0.4)/0.08 = 1.1237``.
    """
    a, wbar, U = 0.5, 0.1, 0.5
    basis = monomial_basis(1, 2)
    region = Polyhedron([[1.0], [-1.0]], [1.0, 1.0])
    cons = [QuadraticConstraint(-U, [0.0], [[1.0]], name="z^2 <= U"),
            QuadraticConstraint(-0.5, [0.0], [[-1.0]], name="z^2 >= -0.5")]
    W = Zonotope.from_box([-wbar], [wbar])
    res = robust_lifted_admissible_set([[a]], basis, cons, [[1.0]], W, region)
    e_inf = wbar / (1 - a)
    np.testing.assert_allclose(res.tau_inf, 2 * e_inf + e_inf**2, rtol=1e-5)
    np.testing.assert_allclose(res.output_bounds[0], [1.0], rtol=1e-12)
    assert res.t_star == 0
    expected = Polyhedron([[1, 0], [-1, 0], [0, 1], [0, -1]], [1.0, 1.0, U, 0.5])
    assert res.polyhedron.same_representation(expected, rtol=1e-9, atol=1e-9)
    assert res.worst_margin == pytest.approx(1 - (2 * e_inf + e_inf**2) / U, rel=1e-5)
    with pytest.raises(DisturbanceTooLargeError) as info:
        robust_lifted_admissible_set([[a]], basis, cons, [[1.0]], W.scaled(1.2), region)
    assert 1.2 * info.value.largest_scale == pytest.approx((np.sqrt(0.24) - 0.4) / 0.08,
                                                           rel=1e-5)
    robust_lifted_admissible_set([[a]], basis, cons, [[1.0]], W.scaled(1.12), region)


def test_every_term_of_tau_by_hand() -> None:
    """The same scalar system with ``p(z) = z^2 + 0.2 z - U``, margin ``eta``, extra set
    ``F = [-rF, rF]``: ``e_k = wbar (1 - |a|^k)/(1 - |a|) + rF`` and
    ``tau_k = eta + 0.2 e_k + 2 e_k + e_k^2`` (``h_(E_k + F)(0.2) = 0.2 e_k``, ``Ybar = 1``)."""
    a, wbar, U, eta, rF = 0.5, 0.05, 0.8, 0.03, 0.02
    basis = monomial_basis(1, 2)
    region = Polyhedron([[1.0], [-1.0]], [1.0, 1.0])
    con = QuadraticConstraint(-U, [0.2], [[1.0]], margin=eta,
                              extra=Zonotope.from_box([-rF], [rF]))
    lower = QuadraticConstraint(-0.5, [0.0], [[-1.0]])
    res = robust_lifted_admissible_set([[a]], basis, [con, lower], [[1.0]],
                                       Zonotope.from_box([-wbar], [wbar]), region)
    e_inf = wbar / (1 - a) + rF
    assert res.tau_inf[0] == pytest.approx(eta + 0.2 * e_inf + 2 * e_inf + e_inf**2, rel=1e-5)
    e_inf = wbar / (1 - a)
    assert res.tau_inf[1] == pytest.approx(2 * e_inf + e_inf**2, rel=1e-5)
    # Row 0 of the first constraint: 0.2 Z_1 + Z_2 <= U - tau_0, tau_0 = eta + 2.2 rF + rF^2.
    row = np.array([0.2, 1.0]) / np.hypot(0.2, 1.0)
    bound = (U - (eta + 2.2 * rF + rF**2)) / np.hypot(0.2, 1.0)
    assert res.polyhedron.support(row) == pytest.approx(bound, rel=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_linear_constraints_give_the_robust_linear_set(seed: int) -> None:
    """Q = 0 on a degree-1 basis: tau_k = eta + h_F(c) + sigma_k(c M) composes exactly, so the
    tube is the maximal robust set of those rows, which robust_maximal_admissible_set gives."""
    rng = np.random.default_rng(50 + seed)
    A, E, W, region, _, _ = lifted_case(seed, with_output=False)
    n = A.shape[0]
    M = rng.standard_normal((2, n))
    cons = []
    for _ in range(3):
        c = rng.standard_normal(2)
        F = random_zonotope(rng, 2, 2).scaled(0.01)
        cons.append(QuadraticConstraint(-rng.uniform(0.3, 0.8), c, np.zeros((2, 2)),
                                        output_map=M, extra=F, margin=0.02))
    res = robust_lifted_admissible_set(A, monomial_basis(n, 1), cons, E, W, region)
    H = np.vstack([np.vstack([np.eye(n), -np.eye(n)])] + [con.linear @ M for con in cons])
    h = np.concatenate([np.ones(2 * n)] + [[-con.offset - con.margin
                                              - con.extra.support(con.linear)] for con in cons])
    linear = robust_maximal_admissible_set(A, H, h, E, W)
    assert res.polyhedron.same_set_as(linear.polyhedron)


# ------------------------------------------------------------------------ brute force
@pytest.mark.parametrize("seed", range(6))
def test_real_points_stay_admissible_under_every_disturbance(seed: int) -> None:
    A, E, W, region, basis, cons = lifted_case(seed)
    res = robust_lifted_admissible_set(A, basis, cons, E, W, region)
    assert res.polyhedron.dim == basis.size and 0 < res.worst_margin < 1
    rng = np.random.default_rng(seed)
    simulate_lifted(res, A, E, W, real_points(res, rng, 20), rng)


@pytest.mark.parametrize("seed", range(4))
def test_box_rows_as_region_rows_are_sound_and_give_a_larger_set(seed: int) -> None:
    """R's box rows hold on all of R, which is robustly invariant, so they may enter untightened
    (``region_rows``): the set is still robustly invariant (brute force as above), contains the
    one with the box rows tightened as constraints, and keeps at least its worst margin."""
    A, E, W, region, basis, cons = lifted_case(seed)
    box = region_box_constraints(region)
    own = cons[: len(cons) - len(box)]  # lifted_case appends the box rows last
    assert [c.name for c in cons[len(own):]] == [c.name for c in box]
    tightened = robust_lifted_admissible_set(A, basis, cons, E, W, region)
    untightened = robust_lifted_admissible_set(A, basis, own, E, W, region, region_rows=box)
    rng = np.random.default_rng(100 + seed)
    simulate_lifted(untightened, A, E, W, real_points(untightened, rng, 20), rng)
    lo, hi = region.coordinate_bounds()
    Z = rng.uniform(lo, hi, size=(4000, lo.size))
    in_tight = worst_row(tightened.polyhedron, basis.lift(Z)) <= 0.0
    in_loose = worst_row(untightened.polyhedron, basis.lift(Z)) <= 0.0
    assert np.all(in_loose[in_tight])
    assert untightened.worst_margin >= tightened.worst_margin - 1e-12


def test_region_rows_must_be_plain_state_rows() -> None:
    A, E, W, region, basis, cons = lifted_case(0)
    bad = [dataclasses.replace(region_box_constraints(region)[0], margin=0.1)]
    with pytest.raises(ConfigError, match="region_rows"):
        robust_lifted_admissible_set(A, basis, cons, E, W, region, region_rows=bad)


def test_reference_method_is_sound_too() -> None:
    A, E, W, region, basis, cons = lifted_case(1)
    res = robust_lifted_admissible_set(A, basis, cons, E, W, region, method="reference")
    rng = np.random.default_rng(11)
    simulate_lifted(res, A, E, W, real_points(res, rng, 15), rng)


@pytest.mark.parametrize("seed", range(4))
def test_no_disturbance_gives_the_nominal_lifted_set(seed: int) -> None:
    """W = 0: the nominal MOAS of the same rows, built with refgov.core.lifting's own row builders
    (polynomial_constraint_rows, box_constraint_rows) and R's rows as propagated rows."""
    A, E, _, region, basis, _ = lifted_case(seed, with_output=False)
    cons = quadratic_constraints([1.0], [monomial(A.shape[0], {0: 1, 1: 1})], -np.inf, 0.3)
    cons += region_box_constraints(region)
    res = robust_lifted_admissible_set(A, basis, cons, E, Zonotope.origin(E.shape[1]), region)
    n = A.shape[0]
    H_c, h_c = polynomial_constraint_rows([1.0], [monomial(n, {0: 1, 1: 1})], -np.inf, 0.3,
                                          basis)
    H_b, h_b, _, _ = box_constraint_rows(basis, *region.coordinate_bounds())
    quadratic = np.any(H_b[:, basis.degrees == 2] != 0, axis=1)
    H_r = np.zeros((region.n_rows, basis.size))
    H_r[:, basis.degrees == 1] = region.H
    nominal = maximal_admissible_set(
        lifted_dynamics(A, basis), np.vstack([H_c, H_b[quadratic], H_r]),
        np.concatenate([h_c, h_b[quadratic], region.h]))
    assert res.t_star == nominal.t_star
    assert res.polyhedron.same_representation(nominal.polyhedron, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(res.tau_inf, 0.0)


@pytest.mark.parametrize("seed", range(3))
def test_the_set_shrinks_as_w_grows(seed: int) -> None:
    A, E, W, region, basis, cons = lifted_case(seed)
    sets = [robust_lifted_admissible_set(A, basis, cons, E, W.scaled(s), region).polyhedron
            for s in (0.0, 0.5, 1.0)]
    for larger, smaller in zip(sets, sets[1:]):
        assert larger.contains_set(smaller) and not smaller.contains_set(larger)


def test_too_large_disturbance_is_reported_with_the_largest_scale() -> None:
    A, E, W, region, basis, cons = lifted_case(2, bilinear_bound=0.03)
    with pytest.raises(DisturbanceTooLargeError) as info:
        robust_lifted_admissible_set(A, basis, cons, E, W, region)
    largest = info.value.largest_scale
    assert 0.0 < largest < 0.9  # R (designed for W) stays robustly invariant below 1
    res = robust_lifted_admissible_set(A, basis, cons, E, W.scaled(0.99 * largest), region)
    assert res.worst_margin == pytest.approx(0.0, abs=0.05)
    rng = np.random.default_rng(3)
    simulate_lifted(res, A, E, W.scaled(0.99 * largest), real_points(res, rng, 10), rng)
    with pytest.raises(DisturbanceTooLargeError):
        robust_lifted_admissible_set(A, basis, cons, E, W.scaled(1.01 * largest), region)


def test_an_extra_set_that_alone_breaks_a_constraint_gives_scale_zero() -> None:
    A, E, W, region, basis, _ = lifted_case(1, with_output=False)
    big = QuadraticConstraint(-0.1, np.ones(A.shape[0]), np.zeros((A.shape[0],) * 2),
                              extra=Zonotope.from_box(-np.ones(A.shape[0]),
                                                      np.ones(A.shape[0])), name="big F")
    with pytest.raises(DisturbanceTooLargeError) as info:
        robust_lifted_admissible_set(A, basis, [big] + region_box_constraints(region), E, W,
                                     region)
    assert info.value.largest_scale == 0.0


# ------------------------------------------------------------------------ constructors
def test_quadratic_constraints_match_the_polynomial_and_its_bounds() -> None:
    rng = np.random.default_rng(0)
    exps = np.array([[0, 0], [1, 0], [0, 1], [2, 0], [1, 1], [0, 2], [1, 1]])
    coefs = rng.standard_normal((2, exps.shape[0]))
    lower, upper = np.array([-3.0, -np.inf]), np.array([2.0, 1.5])
    cons = quadratic_constraints(coefs, exps, lower, upper)
    assert [c.name for c in cons] == ["p0 <= upper", "p0 >= lower", "p1 <= upper"]
    Y = rng.standard_normal((50, 2))
    p = np.prod(Y[:, None, :] ** exps[None], axis=2) @ coefs.T  # (50, 2)
    np.testing.assert_allclose(cons[0].evaluate(Y), p[:, 0] - 2.0, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(cons[1].evaluate(Y), -3.0 - p[:, 0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(cons[2].evaluate(Y), p[:, 1] - 1.5, rtol=1e-12, atol=1e-12)
    assert cons[0].evaluate(Y[0]) == pytest.approx(p[0, 0] - 2.0, rel=1e-12)


def test_region_box_constraints_are_the_exact_interval_products() -> None:
    region = Polyhedron(np.vstack([np.eye(2), -np.eye(2), [[1.0, 1.0]]]),
                        [1.0, 2.0, 0.5, 1.0, 2.5])
    lo, hi = region.coordinate_bounds()  # [-0.5, -1] .. [1, 2]
    cons = region_box_constraints(region)
    names = [c.name for c in cons]
    assert names == ["z0*z0 <= U", "z0*z1 <= U", "z0*z1 >= L", "z1*z1 <= U"]
    # Brute force over a fine grid of the box: every product within [L, U], both attained.
    g0, g1 = np.meshgrid(np.linspace(lo[0], hi[0], 201), np.linspace(lo[1], hi[1], 201))
    Z = np.column_stack([g0.ravel(), g1.ravel()])
    for con in cons:
        values = con.evaluate(Z)
        assert np.max(values) == pytest.approx(0.0, abs=1e-12)
    partial = MonomialBasis.from_exponents([[1, 0], [0, 1], [2, 0], [0, 2]])
    assert [c.name for c in region_box_constraints(region, partial)] == ["z0*z0 <= U",
                                                                        "z1*z1 <= U"]


# ------------------------------------------------------------------------ errors
def test_lifted_bad_input_raises_typed_errors() -> None:
    A, E, W, region, basis, cons = lifted_case(0)
    n = A.shape[0]
    with pytest.raises(NotStableError):
        robust_lifted_admissible_set(np.eye(n), basis, cons, E, W, region)
    with pytest.raises(ConfigError, match="centred at 0"):
        robust_lifted_admissible_set(A, basis, cons, E, Zonotope(W.center + 0.001,
                                                                 W.generators), region)
    with pytest.raises(ConfigError, match="degree <= 2"):
        robust_lifted_admissible_set(A, monomial_basis(n, 3), cons, E, W, region)
    with pytest.raises(ConfigError, match="constant"):
        robust_lifted_admissible_set(A, monomial_basis(n, 2, min_degree=0), cons, E, W, region)
    with pytest.raises(ConfigError, match="degree-1"):
        robust_lifted_admissible_set(A, monomial_basis(n, 2, min_degree=2), cons, E, W, region)
    with pytest.raises(ConfigError, match="not robustly invariant"):
        robust_lifted_admissible_set(A, basis, cons, E, W.scaled(100.0), region)
    with pytest.raises(ConfigError):
        robust_lifted_admissible_set(A, basis, [], E, W, region)
    with pytest.raises(ConfigError):
        robust_lifted_admissible_set(A, basis, cons, E, W, Polyhedron(np.eye(n + 1),
                                                                      np.ones(n + 1)))
    with pytest.raises(ConfigError):
        robust_lifted_admissible_set(A, basis, cons, np.ones((n + 1, 1)), W, region)
    # Missing monomial: diagonal A keeps {z0, z1, z0^2, z1^2} closed, but z0 z1 is needed.
    diag = np.diag([0.5, 0.4])
    square = Polyhedron(np.vstack([np.eye(2), -np.eye(2)]), np.ones(4))
    small = Zonotope.from_box([-0.01], [0.01])
    partial = MonomialBasis.from_exponents([[1, 0], [0, 1], [2, 0], [0, 2]])
    bilinear = quadratic_constraints([1.0], [[1, 1]], -np.inf, 0.3)
    with pytest.raises(ConfigError, match="lacks"):
        robust_lifted_admissible_set(diag, partial, bilinear, [[1.0], [0.0]], small, square)
    # Without the box rows the lifted set is unbounded.
    with pytest.raises(UnboundedSetError):
        robust_lifted_admissible_set(diag, monomial_basis(2, 2), bilinear, [[1.0], [0.0]],
                                     small, square)


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(offset=-1.0, linear=[0.0, 0.0], quadratic=[[1.0, 2.0], [0.0, 1.0]]),
        dict(offset=-1.0, linear=[0.0, 0.0], quadratic=np.eye(3)),
        dict(offset=-1.0, linear=[0.0, 0.0], quadratic=np.eye(2), margin=-0.1),
        dict(offset=np.nan, linear=[0.0, 0.0], quadratic=np.eye(2)),
        dict(offset=-1.0, linear=[], quadratic=np.zeros((0, 0))),
        dict(offset=-1.0, linear=[0.0, 0.0], quadratic=np.eye(2), output_map=np.eye(3)),
        dict(offset=-1.0, linear=[0.0, 0.0], quadratic=np.eye(2), extra=Zonotope.origin(3)),
    ],
)
def test_quadratic_constraint_validation(kwargs) -> None:  # noqa: ANN001
    with pytest.raises(ConfigError):
        QuadraticConstraint(**kwargs)


def test_quadratic_constructor_and_output_map_errors() -> None:
    with pytest.raises(ConfigError):
        quadratic_constraints([1.0], [[3, 0]], -np.inf, 1.0)
    with pytest.raises(ConfigError):
        quadratic_constraints([1.0], [[1, 0]], 2.0, 1.0)
    with pytest.raises(ConfigError):
        quadratic_constraints([1.0, 2.0], [[1, 0]], -1.0, 1.0)
    con = QuadraticConstraint(-1.0, [0.0, 0.0], np.eye(2))
    with pytest.raises(ConfigError):
        con.output_matrix(3)
    mapped = QuadraticConstraint(-1.0, [0.0], [[1.0]], output_map=[[1.0, 2.0]])
    with pytest.raises(ConfigError):
        mapped.output_matrix(3)
    with pytest.raises(ConfigError):
        con.evaluate(np.zeros(3))


def test_block_diagonal_system_splits_and_stays_sound() -> None:
    """Two decoupled 2-state axes (as the quadrotor's): the cross monomials z_i z_j of different
    axes appear only in box rows and form their own block; the fast method solves the blocks
    separately (the tube's bounds mapped to each block's rows) and stays sound."""
    rng = np.random.default_rng(8)
    A = scipy.linalg.block_diag(random_stable_matrix(rng, 2, 0.8),
                                random_stable_matrix(rng, 2, 0.75))
    E = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
    W = Zonotope.from_box(-0.03 * np.ones(2), 0.03 * np.ones(2))
    region = robust_maximal_admissible_set(A, np.vstack([np.eye(4), -np.eye(4)]), np.ones(8),
                                           E, W).polyhedron
    basis = monomial_basis(4, 2)
    cons = [quadratic_constraints([1.0], [monomial(4, {0: 1, 1: 1})], -np.inf, 0.3)[0],
            quadratic_constraints([1.0], [monomial(4, {2: 1, 3: 1})], -np.inf, 0.25)[0]]
    cons += region_box_constraints(region)
    res = robust_lifted_admissible_set(A, basis, cons, E, W, region)
    assert res.blocks >= 3
    rng2 = np.random.default_rng(1)
    simulate_lifted(res, A, E, W, real_points(res, rng2, 15), rng2)


def test_the_region_check_solves_an_overshooting_row_again_on_a_fresh_model(monkeypatch) -> None:
    """A warm-started LP whose value overshoots the maximum (by more than the check's tolerance)
    does not refuse an invariant region: that row is solved again on a fresh model. If the fresh
    solve says the same, the region is refused."""
    from refgov.core.sets import robust_lifted as rl

    A, E, W, region, basis, cons = lifted_case(0)
    real_rows, real_one = rl._row_maxima, rl.lp.maximise
    row = rl.matmul(region.H, A)[0]
    slack = region.h[0] - real_one(row, region.H, region.h).value - float(
        np.asarray(W.linear_map(E).support(region.H))[0])
    over = slack + 1e-6  # enough to put row 0 over the tolerance

    def overshooting_rows(*args, **kwargs):
        out = real_rows(*args, **kwargs).copy()
        out[0] += over
        return out

    calls = []

    def counted(*args, **kwargs):
        calls.append(1)
        return real_one(*args, **kwargs)

    monkeypatch.setattr(rl, "_row_maxima", overshooting_rows)
    monkeypatch.setattr(rl.lp, "maximise", counted)
    rl._check_region(region, A, E, W)  # no ConfigError: the fresh solve is believed
    # On a region symmetric about the origin row 0's LP answers for its mirror too: both rows.
    assert len(calls) == (1 if region.central_partners() is None else 2)
    monkeypatch.setattr(rl.lp, "maximise", lambda *a, **k: dataclasses.replace(
        real_one(*a, **k), value=real_one(*a, **k).value + over))
    with pytest.raises(ConfigError, match="not robustly invariant"):
        rl._check_region(region, A, E, W)


def test_central_partners_pair_exact_mirrors_only() -> None:
    from refgov.core.sets import Polyhedron

    H = np.array([[1.0, 0.0], [-1.0, -0.0], [0.0, 1.0], [-0.0, -1.0]])
    partner = Polyhedron(H, np.array([1.0, 1.0, 2.0, 2.0])).central_partners()
    assert partner is not None
    np.testing.assert_array_equal(partner, [1, 0, 3, 2])
    assert Polyhedron(H, np.array([1.0, 1.5, 2.0, 2.0])).central_partners() is None  # h differs
    H2 = H.copy()
    H2[1, 0] = np.nextafter(-1.0, 0.0)  # one ulp off a mirror (after the row normalisation too)
    assert Polyhedron(H2, np.array([1.0, 1.0, 2.0, 2.0])).central_partners() is None


@pytest.mark.parametrize("shift", [0.0, 1e-3])
def test_the_region_check_maxima_are_the_lps_maxima(shift) -> None:
    """The check's row maxima (dual form, capped, when the region holds the origin; the primal
    model otherwise) are each row's LP maximum over the region, and a row capped below its
    maximum comes back at the cap."""
    from refgov.core.sets import robust_lifted as rl

    A, E, W, region, basis, cons = lifted_case(0)
    if shift:  # the region moved off the origin (some h < 0): the primal path
        far = rl.lp.maximise(np.eye(region.dim)[0], region.H, region.h).x
        region = Polyhedron(region.H, region.h + shift + rl.matmul(region.H, 2.0 * far))
        assert np.any(region.h < 0)
    C = rl.matmul(region.H, A)
    exact = np.array([rl.lp.maximise(c, region.H, region.h).value for c in C])
    caps = region.h + 1.0
    np.testing.assert_allclose(rl._row_maxima(C, caps, region), np.minimum(exact, caps),
                               rtol=1e-9, atol=1e-9)
    if not shift:
        low = exact - 0.25
        np.testing.assert_allclose(rl._row_maxima(C, low, region), low, rtol=1e-9, atol=1e-9)
