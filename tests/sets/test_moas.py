"""Tests of refgov.core.sets.moas: hand-derived sets, fast == reference, invariance, errors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from refgov.base.errors import (
    ConfigError,
    IterationLimitError,
    NotStableError,
    OriginNotInteriorError,
    UnboundedSetError,
)
from refgov.core.sets import (
    Polyhedron,
    box,
    constant_reference_admissible_set,
    maximal_admissible_set,
)
from refgov.core.sets.moas import independent_blocks
from sets_helpers import (
    CHECK_ATOL,
    hit_and_run,
    lightly_damped_matrix,
    max_invariance_violation,
    max_trajectory_violation,
    random_stable_matrix,
    symmetric_constraints,
)

METHODS = ["fast", "reference"]
RTOL, ATOL = 1e-9, 1e-9


def rotation(theta: float) -> np.ndarray:
    return np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])


def octagon_case() -> tuple[np.ndarray, np.ndarray, np.ndarray, Polyhedron]:
    r"""Rotation-contraction ``A = rho R(pi/4)``, ``rho = 0.9``, constraint ``|x_1| <= 1``.

    Row k of the constraints is ``+-e_1' A^k x <= 1``, i.e. ``+-rho^k u_k' x <= 1`` with
    ``u_k = R(pi/4)^k' e_1 = (cos(k pi/4), -sin(k pi/4))``: normalised, the half-planes
    ``+-u_k' x <= rho^-k``. Directions repeat with period 4 up to sign, and
    ``u_(k+4) = -u_k`` with a larger bound, so rows k >= 4 are implied by rows k - 4:
    ``O_inf = O_3``, 8 half-planes at angles 0, -45, -90, -135 deg (and opposite) with
    distances 1, 1/0.9, 1/0.81, 1/0.729.

    None is redundant: the neighbours of the 45-deg facet (distance 1/0.729 = 1.372) are
    ``x_1 <= 1`` and ``x_2 <= 1/0.81``, which meet at (1, 1.235), at distance
    (1 + 1.235)/sqrt 2 = 1.580 > 1.372 along 45 deg; the -45-deg facet (1.111) likewise
    cuts (1, -1.235) at 1.580. So ``O_2`` (without the k = 3 rows) is strictly larger than
    ``O_3`` and ``t* = 3``.
    """
    rho = 0.9
    A = rho * rotation(np.pi / 4)
    H = np.array([[1.0, 0.0], [-1.0, 0.0]])
    h = np.ones(2)
    rows, bounds = [], []
    for k in range(4):
        u = np.array([np.cos(k * np.pi / 4), -np.sin(k * np.pi / 4)])
        rows += [u, -u]
        bounds += [rho**-k, rho**-k]
    return A, H, h, Polyhedron(np.array(rows), np.array(bounds))


@pytest.mark.parametrize("method", METHODS)
def test_scalar_system(method: str) -> None:
    """``x+ = a x``, ``|x| <= 1``, ``|a| < 1``: ``a x`` stays in [-1, 1], so ``t* = 0``."""
    res = maximal_admissible_set(np.array([[-0.7]]), [[1.0], [-1.0]], [1.0, 1.0], method=method)
    assert res.t_star == 0 and res.rows == 2 and res.rows_total == 2
    assert res.polyhedron.same_representation(box([-1.0], [1.0]))
    assert res.method == method and res.seconds > 0


@pytest.mark.parametrize("method", METHODS)
def test_diagonal_system_by_hand(method: str) -> None:
    """``x+ = diag(0.5, -0.5) x`` with ``|x_1 + x_2| <= 1``.

    ``(1, 1) A^k x = 0.5^k (x_1 + (-1)^k x_2)``: k = 0 gives ``|x_1 + x_2| <= 1``, k = 1
    gives ``|x_1 - x_2| <= 2``, and every later k repeats one of them with a looser bound
    (``4^-j`` times). ``O_0`` is an unbounded slab, so the k = 1 rows are not implied;
    ``O_1`` is the rectangle, which implies the k = 2 rows: ``t* = 1``, 4 rows.
    """
    A = np.diag([0.5, -0.5])
    res = maximal_admissible_set(A, [[1.0, 1.0], [-1.0, -1.0]], [1.0, 1.0], method=method)
    expected = Polyhedron([[1, 1], [-1, -1], [1, -1], [-1, 1]], [1.0, 1.0, 2.0, 2.0])
    assert res.t_star == 1 and res.rows == 4
    assert res.polyhedron.same_representation(expected)


@pytest.mark.parametrize("method", METHODS)
def test_rotation_contraction_octagon_by_hand(method: str) -> None:
    A, H, h, expected = octagon_case()
    res = maximal_admissible_set(A, H, h, method=method)
    assert res.t_star == 3 and res.rows == 8 and res.rows_total == 8
    assert res.polyhedron.same_representation(expected, rtol=1e-9, atol=1e-9)


def test_output_matrix_is_folded_in() -> None:
    """``H_y C`` with ``C`` given separately equals passing ``H = H_y C``."""
    A, _, _, expected = octagon_case()
    C = np.array([[2.0, 0.0]])  # y = 2 x_1, |y| <= 2  <=>  |x_1| <= 1
    res = maximal_admissible_set(A, [[1.0], [-1.0]], [2.0, 2.0], C=C)
    assert res.t_star == 3 and res.polyhedron.same_representation(expected)


def test_statespace_is_accepted() -> None:
    control = pytest.importorskip("control")
    A, H, h, expected = octagon_case()
    sys_d = control.ss(A, np.zeros((2, 1)), np.eye(2), np.zeros((2, 1)), dt=0.1)
    assert maximal_admissible_set(sys_d, H, h).polyhedron.same_representation(expected)
    with pytest.raises(ConfigError):
        maximal_admissible_set(control.ss(A, np.zeros((2, 1)), np.eye(2), 0.0), H, h)


def test_progress_is_reported_every_step() -> None:
    A, H, h, _ = octagon_case()
    calls: list[tuple[int, int, int]] = []
    maximal_admissible_set(A, H, h, progress=lambda *args: calls.append(args))
    assert [c[0] for c in calls] == [0, 1, 2, 3]
    assert calls[-1][2] == 0  # nothing left active at t*
    assert calls[0][1] == 2


def test_without_final_redundancy_removal_the_kept_rows_are_returned() -> None:
    """The diagonal case keeps rows k = 0, 1 only; remove_redundant=False returns them."""
    A = np.diag([0.5, -0.5])
    res = maximal_admissible_set(A, [[1.0, 1.0], [-1.0, -1.0]], [1.0, 1.0],
                                 remove_redundant=False)
    assert res.rows == res.rows_total == 4


# ------------------------------------------------------------------------ errors
@pytest.mark.parametrize("method", METHODS)
def test_unstable_system_is_rejected(method: str) -> None:
    with pytest.raises(NotStableError):
        maximal_admissible_set(np.diag([0.5, 1.01]), np.vstack([np.eye(2), -np.eye(2)]),
                               np.ones(4), method=method)
    with pytest.raises(NotStableError):
        maximal_admissible_set(rotation(0.3), np.vstack([np.eye(2), -np.eye(2)]), np.ones(4))


@pytest.mark.parametrize("h", [[1.0, 0.0], [1.0, -0.5]])
def test_origin_not_in_interior_is_rejected(h: list[float]) -> None:
    with pytest.raises(OriginNotInteriorError):
        maximal_admissible_set(np.diag([0.5, 0.4]), [[1.0, 0.0], [0.0, 1.0]], h)


def test_unobservable_direction_is_rejected() -> None:
    """x_2 never reaches the constraint on x_1: the set is an unbounded strip."""
    with pytest.raises(UnboundedSetError):
        maximal_admissible_set(np.diag([0.5, 0.3]), [[1.0, 0.0], [-1.0, 0.0]], [1.0, 1.0])


@pytest.mark.parametrize("method", METHODS)
def test_one_sided_constraints_give_an_unbounded_set(method: str) -> None:
    """``x+ = 0.5 x``, ``x <= 1``: observable, but O_inf = (-inf, 1] is unbounded."""
    with pytest.raises(UnboundedSetError):
        maximal_admissible_set(np.array([[0.5]]), [[1.0]], [1.0], method=method)


@pytest.mark.parametrize("method", METHODS)
def test_iteration_limit(method: str) -> None:
    A, H, h, _ = octagon_case()  # needs steps t = 0..3
    with pytest.raises(IterationLimitError):
        maximal_admissible_set(A, H, h, max_iterations=3, method=method)
    assert maximal_admissible_set(A, H, h, max_iterations=4, method=method).t_star == 3


def test_bad_arguments() -> None:
    A, H, h, _ = octagon_case()
    with pytest.raises(ConfigError):
        maximal_admissible_set(A, H, h, method="textbook")  # type: ignore[arg-type]
    with pytest.raises(ConfigError):
        maximal_admissible_set(A, np.ones((2, 3)), h)
    with pytest.raises(ConfigError):
        maximal_admissible_set(A, H, np.ones(3))


# ------------------------------------------------------------------------ random systems
def random_problem(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 6))
    A = random_stable_matrix(rng, n, float(rng.uniform(0.6, 0.95)))
    H, h = symmetric_constraints(rng, n, int(rng.integers(1, n + 1)))
    return A, H, h


def assert_admissible_and_invariant(
    poly: Polyhedron, A: np.ndarray, H: np.ndarray, h: np.ndarray, seed: int
) -> None:
    """Invariance by LP, 0 inside, and sampled points meet the constraints for 200 steps."""
    assert max_invariance_violation(poly, A) <= CHECK_ATOL
    assert poly.contains(np.zeros(poly.dim))
    x0 = hit_and_run(poly, np.random.default_rng(seed), 40)
    assert np.all(poly.contains(x0, tol=CHECK_ATOL))
    assert max_trajectory_violation(A, H, h, x0, steps=200) <= CHECK_ATOL


@settings(max_examples=8, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1))
def test_fast_equals_reference_on_random_systems(seed: int) -> None:
    A, H, h = random_problem(seed)
    fast = maximal_admissible_set(A, H, h, method="fast")
    ref = maximal_admissible_set(A, H, h, method="reference")
    assert fast.t_star == ref.t_star
    assert fast.rows_total == ref.rows_total
    assert fast.polyhedron.same_representation(ref.polyhedron, rtol=1e-6, atol=1e-7)
    assert fast.lp_count <= ref.lp_count
    assert_admissible_and_invariant(fast.polyhedron, A, H, h, seed)


@settings(max_examples=4, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1))
def test_sets_are_maximal(seed: int) -> None:
    """Points just outside O_inf (scaled boundary points) leave the constraints some time."""
    A, H, h = random_problem(seed)
    poly = maximal_admissible_set(A, H, h).polyhedron
    rng = np.random.default_rng(seed)
    # A facet point: maximise a random row's direction; push it 1e-4 outwards.
    for i in rng.choice(poly.n_rows, size=min(5, poly.n_rows), replace=False):
        res_x = _facet_point(poly, i)
        outside = res_x + 1e-4 * poly.H[i]
        assert max_trajectory_violation(A, H, h, outside, steps=500) > 0.0


def _facet_point(poly: Polyhedron, i: int) -> np.ndarray:
    """Chebyshev centre of facet i (the largest ball in the facet's hyperplane)."""
    others = np.delete(np.arange(poly.n_rows), i)
    G = np.hstack([poly.H[others], np.ones((others.size, 1))])
    # Radius measured within the facet is enough: rows are unit-norm, so use it as is.
    from refgov.core.sets.lp import maximise

    n = poly.dim
    c = np.zeros(n + 1)
    c[-1] = 1.0
    E = np.vstack([np.append(poly.H[i], 0.0), np.append(-poly.H[i], 0.0)])
    res = maximise(c, np.vstack([G, E]), np.concatenate([poly.h[others], [poly.h[i], -poly.h[i]]]),
                   bounds=(np.append(np.full(n, -np.inf), 0.0), np.full(n + 1, np.inf)))
    return res.x[:n]


def test_lightly_damped_eight_dimensional_system_fast_equals_reference() -> None:
    """A larger case (spectral radius 0.99, t* = 43, a few hundred rows): same set and t*."""
    rng = np.random.default_rng(2)
    A = lightly_damped_matrix(rng, 8, 0.99)
    H, h = symmetric_constraints(rng, 8, 4)
    fast = maximal_admissible_set(A, H, h, method="fast")
    ref = maximal_admissible_set(A, H, h, method="reference")
    assert fast.t_star == ref.t_star and fast.t_star > 20
    assert fast.rows_total == ref.rows_total and fast.rows > 100
    assert fast.polyhedron.same_representation(ref.polyhedron, rtol=1e-6, atol=1e-7)
    assert fast.lp_count < ref.lp_count / 2
    assert_admissible_and_invariant(fast.polyhedron, A, H, h, 2)


# ------------------------------------------------------------------------ constant references
@pytest.mark.parametrize("method", METHODS)
def test_constant_reference_first_order_by_hand(method: str) -> None:
    """``x+ = a x + (1 - a) v``, ``y = x``, ``|y| <= 1``, ``a = 0.6``.

    ``y(k) = a^k x + (1 - a^k) v`` is a convex combination of x and v, and the tightened
    steady state is ``|v| <= 1 - eps``. So the set is the box ``|x| <= 1, |v| <= 1 - eps``,
    and the rows of step 1, ``+-(a x + (1 - a) v) <= 1``, are already implied: ``t* = 0``.
    """
    eps = 0.1
    res = constant_reference_admissible_set(
        np.array([[0.6]]), np.array([[0.4]]), [[1.0], [-1.0]], [1.0, 1.0], np.array([[1.0]]),
        epsilon=eps, method=method,
    )
    assert res.t_star == 0
    assert res.polyhedron.same_representation(box([-1.0, -(1 - eps)], [1.0, 1 - eps]))


@pytest.mark.parametrize("method", METHODS)
def test_constant_reference_set_is_invariant_and_admissible(method: str) -> None:
    rng = np.random.default_rng(4)
    A = random_stable_matrix(rng, 3, 0.9)
    B = rng.standard_normal((3, 1))
    C = rng.standard_normal((2, 3))
    D = rng.standard_normal((2, 1)) * 0.1
    H_y = np.vstack([np.eye(2), -np.eye(2)])
    h_y = np.ones(4)
    res = constant_reference_admissible_set(A, B, H_y, h_y, C, D, epsilon=0.05, method=method)
    A_aug = np.block([[A, B], [np.zeros((1, 3)), np.eye(1)]])
    H_aug = H_y @ np.hstack([C, D])
    assert_admissible_and_invariant(res.polyhedron, A_aug, H_aug, h_y, 4)
    # The tightened steady-state bound holds on the whole set.
    G_ss = C @ np.linalg.solve(np.eye(3) - A, B) + D
    S = np.hstack([np.zeros((4, 3)), H_y @ G_ss])
    for row, bound in zip(S, 0.95 * h_y):
        assert res.polyhedron.support(row) <= bound + 1e-8


def test_constant_reference_fast_equals_reference() -> None:
    rng = np.random.default_rng(9)
    A = random_stable_matrix(rng, 2, 0.8)
    B, C = rng.standard_normal((2, 1)), rng.standard_normal((1, 2))
    args = (A, B, [[1.0], [-1.0]], [1.0, 2.0], C)
    fast = constant_reference_admissible_set(*args, epsilon=0.02, method="fast")
    ref = constant_reference_admissible_set(*args, epsilon=0.02, method="reference")
    assert fast.t_star == ref.t_star
    assert fast.polyhedron.same_representation(ref.polyhedron, rtol=1e-6, atol=1e-7)


def test_constant_reference_bad_epsilon() -> None:
    with pytest.raises(ConfigError):
        constant_reference_admissible_set(np.array([[0.5]]), [[1.0]], [[1.0], [-1.0]],
                                          [1.0, 1.0], [[1.0]], epsilon=0.0)


def random_block_problem(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[np.ndarray]]:
    """2-3 independent random subsystems, coordinates shuffled so the blocks interleave."""
    rng = np.random.default_rng(seed)
    sizes = [int(k) for k in rng.integers(1, 4, size=int(rng.integers(2, 4)))]
    n = sum(sizes)
    perm = rng.permutation(n)
    A = np.zeros((n, n))
    rows, bounds, blocks = [], [], []
    start = 0
    for k in sizes:
        idx = np.sort(perm[start:start + k])
        start += k
        blocks.append(idx)
        A[np.ix_(idx, idx)] = random_stable_matrix(rng, k, float(rng.uniform(0.6, 0.95)))
        H_k, h_k = symmetric_constraints(rng, k, int(rng.integers(1, k + 1)))
        H_full = np.zeros((H_k.shape[0], n))
        H_full[:, idx] = H_k
        rows.append(H_full)
        bounds.append(h_k)
    return A, np.vstack(rows), np.concatenate(bounds), sorted(blocks, key=lambda b: b[0])


@settings(max_examples=8, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1))
def test_independent_blocks_are_solved_separately_with_the_same_answer(seed: int) -> None:
    """A product of subsystems: the fast method splits it and still returns exactly the
    reference method's set (same t*, same rows up to order and scaling)."""
    A, H, h, blocks = random_block_problem(seed)
    found = independent_blocks(A, H)
    # The generator's blocks, or finer ones where a random block itself separates.
    for b in found:
        assert any(set(b) <= set(g) for g in blocks)
    fast = maximal_admissible_set(A, H, h, method="fast")
    ref = maximal_admissible_set(A, H, h, method="reference")
    assert fast.blocks == len(found) >= len(blocks) and ref.blocks == 1
    assert fast.t_star == ref.t_star
    assert fast.rows_total == ref.rows_total
    assert fast.polyhedron.same_representation(ref.polyhedron, rtol=1e-6, atol=1e-7)
    assert_admissible_and_invariant(fast.polyhedron, A, H, h, seed)


def test_independent_blocks_by_hand() -> None:
    A = np.array([[0.5, 0.0, 0.1], [0.0, 0.5, 0.0], [0.0, 0.0, 0.5]])
    # x0 and x2 are coupled by A; x1 only by its own row; a row on x1 and x2 joins everything.
    assert [b.tolist() for b in independent_blocks(A, np.eye(3))] == [[0, 2], [1]]
    assert [b.tolist() for b in independent_blocks(A, [[0.0, 1.0, 1.0]])] == [[0, 1, 2]]
