"""Tests of refgov.core.sets.robust: reach sums and tails, robust linear MOAS, sampled disturbance.

Everything is checked against brute force: supports by vertex enumeration, sets by simulating
disturbed trajectories (random, vertex and greedy disturbance sequences) and by building, for
points outside a set, the disturbance sequence that breaks a constraint.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import scipy.linalg

from refgov.base import constants
from refgov.base.errors import (
    ConfigError,
    DisturbanceTooLargeError,
    NotStableError,
    RefgovError,
)
from refgov.core.sets import (
    Polyhedron,
    ReachSums,
    Zonotope,
    constant_reference_admissible_set,
    maximal_admissible_set,
    robust_constant_reference_admissible_set,
    robust_maximal_admissible_set,
    sampled_disturbance,
)
from robust_helpers import (
    TRAJECTORY_TOL,
    brute_support_sum,
    corners,
    disturbance_sequences,
    lp_vertices,
    random_zonotope,
    worst_row,
)
from sets_helpers import (
    hit_and_run,
    lightly_damped_matrix,
    random_stable_matrix,
    symmetric_constraints,
)

STEPS = 300


# ------------------------------------------------------------------------ reach sums
def reach_case(seed: int, centered: bool = True):  # noqa: ANN201
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 6))
    A = (lightly_damped_matrix(rng, 4, 0.98) if seed % 3 == 2
         else random_stable_matrix(rng, n, float(rng.uniform(0.5, 0.95))))
    n = A.shape[0]
    d = int(rng.integers(1, 3))
    E = rng.standard_normal((n, d))
    W = (Zonotope.from_box(-rng.uniform(0.1, 1.0, d), rng.uniform(0.1, 1.0, d)) if not centered
         else random_zonotope(rng, d, int(rng.integers(1, 4))))
    C = rng.standard_normal((4, n))
    return A, E, W, C


def huge_horizon(A: np.ndarray) -> int:
    """Steps after which ``||A^j||`` is below 1e-17 (the rest of the sum is negligible)."""
    rho = float(np.max(np.abs(np.linalg.eigvals(A))))
    return int(np.ceil(np.log(1e-17) / np.log(rho))) + 200


@pytest.mark.parametrize("seed", range(6))
def test_support_sums_equal_minkowski_sums_by_enumeration(seed: int) -> None:
    """sigma_k for k <= 3 equals the support of E_k enumerated as all sums of corners."""
    A, E, W, C = reach_case(seed, centered=bool(seed % 2))
    reach = ReachSums(A, E, W, C)
    V = corners(W) @ E.T
    points = np.zeros((1, A.shape[0]))
    for k in range(4):
        np.testing.assert_allclose(reach.support(k), np.max(C @ points.T, axis=1),
                                   rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(reach.absolute(k) >= np.max(np.abs(C @ points.T), axis=1)
                                   - 1e-12, True)
        # E_(k+1) = E_k + A^k E W: every sum of a point of E_k and a corner of A^k E W.
        points = (points[:, None, :] + (V @ np.linalg.matrix_power(A, k).T)[None]).reshape(
            -1, A.shape[0])


@pytest.mark.parametrize("seed", range(9))
def test_tail_bound_is_above_and_within_one_percent_of_the_infinite_sum(seed: int) -> None:
    A, E, W, C = reach_case(seed)
    reach = ReachSums(A, E, W, C)
    J = huge_horizon(A)
    direct = np.array([brute_support_sum(A, E, W, c, J)[-1] for c in C])
    bound = reach.support_bound()
    assert np.all(bound >= direct - 1e-12)
    np.testing.assert_array_less(bound, 1.01 * direct)
    # The radius of E_inf: rows = +-e_j, zero-centred W, so absolute = support of +e_j.
    rad_direct = np.array([brute_support_sum(A, E, W, e, J)[-1] for e in np.eye(A.shape[0])])
    rad_reach = ReachSums(A, E, W, np.eye(A.shape[0]))
    assert np.all(rad_reach.absolute_bound() >= rad_direct - 1e-12)
    np.testing.assert_array_less(rad_reach.absolute_bound(), 1.01 * rad_direct)
    # The documented rule for K.
    q = np.linalg.norm(np.linalg.matrix_power(A, reach.tail_horizon), 2)
    assert reach.tail_ratio == pytest.approx(q / (1 - q), rel=1e-9)
    assert reach.tail_ratio <= constants.REACH_TAIL_RTOL


@pytest.mark.parametrize("seed", range(4))
def test_tail_bound_holds_for_a_shifted_disturbance(seed: int) -> None:
    """W not centred at 0: sigma_k is not monotone; the bounds still hold at every k."""
    A, E, W, C = reach_case(seed, centered=False)
    reach = ReachSums(A, E, W, C)
    J = huge_horizon(A)
    sums = np.array([brute_support_sum(A, E, W, c, J) for c in C])  # (m, J + 1)
    assert np.all(reach.support_bound() >= sums[:, -1] - 1e-12)
    assert np.all(reach.support_sup_bound() >= sums.max(axis=1) - 1e-12)
    for k in (0, 1, 5, 40):
        np.testing.assert_allclose(reach.support(k), sums[:, k], rtol=1e-10, atol=1e-12)


def test_no_disturbance_gives_zero_sums() -> None:
    A = np.array([[0.5, 0.1], [0.0, 0.3]])
    for W, E in ((Zonotope.origin(1), np.ones((2, 1))),
                 (Zonotope.from_box([-1.0], [1.0]), np.zeros((2, 1)))):
        reach = ReachSums(A, E, W, np.eye(2))
        assert reach.tail_horizon == 0
        np.testing.assert_array_equal(reach.support_bound(), 0.0)
        np.testing.assert_array_equal(reach.support(7), 0.0)


def test_reach_sums_bad_input() -> None:
    W = Zonotope.from_box([-1.0], [1.0])
    with pytest.raises(NotStableError):
        ReachSums(np.diag([0.5, 1.0]), np.ones((2, 1)), W, np.eye(2))
    with pytest.raises(ConfigError):
        ReachSums(np.eye(2) * 0.5, np.ones((3, 1)), W, np.eye(2))
    with pytest.raises(ConfigError):
        ReachSums(np.eye(2) * 0.5, np.ones((2, 2)), W, np.eye(2))
    with pytest.raises(ConfigError):
        ReachSums(np.eye(2) * 0.5, np.ones((2, 1)), W, np.eye(3))
    with pytest.raises(ConfigError):
        ReachSums(np.eye(2) * 0.5, np.ones((2, 1)), np.ones(1), np.eye(2))  # type: ignore[arg-type]
    with pytest.raises(ConfigError):
        ReachSums(np.eye(2) * 0.5, np.ones((2, 1)), W, np.eye(2)).support(-1)


# ------------------------------------------------------------------------ robust linear MOAS
def robust_problem(seed: int, fraction: float):  # noqa: ANN201
    """A random stable system (dims 2-5; seeds >= 6: lightly damped, 4 states, larger t*), box
    or zonotope W at ``fraction`` of the largest."""
    rng = np.random.default_rng(1000 + seed)
    n = int(rng.integers(2, 6))
    A = random_stable_matrix(rng, n, float(rng.uniform(0.5, 0.9)))
    if seed >= 6:
        A = lightly_damped_matrix(rng, 4, 0.95)
        n = 4
    H, h = symmetric_constraints(rng, n, int(rng.integers(1, n + 1)))
    d = int(rng.integers(1, 3))
    E = rng.standard_normal((n, d))
    if seed % 2:
        W = Zonotope.from_box(-np.ones(d), np.ones(d))
    else:
        W = random_zonotope(rng, d, int(rng.integers(2, 4)))
    largest = largest_scale(A, H, h, E, W)
    return A, H, h, E, W.scaled(fraction * largest)


def largest_scale(A, H, h, E, W) -> float:  # noqa: ANN001
    with pytest.raises(DisturbanceTooLargeError) as info:
        robust_maximal_admissible_set(A, H, h, E, W.scaled(1e6))
    return 1e6 * info.value.largest_scale


def simulate_and_check(
    poly: Polyhedron, A: np.ndarray, E: np.ndarray, W: Zonotope, Hc: np.ndarray,
    hc: np.ndarray, X0: np.ndarray, rng: np.random.Generator,
) -> None:
    """From every row of X0 (in ``poly``), 300 steps under random, vertex and greedy sequences:
    never outside ``poly`` and never a violation of ``Hc x <= hc`` (normalised rows)."""
    norms = np.linalg.norm(Hc, axis=1)
    Hn, hn = Hc / norms[:, None], hc / norms
    V = corners(W) @ E.T
    for kind in ("random", "vertex", "greedy"):
        seq = disturbance_sequences(W, rng, kind, STEPS, X0.shape[0])
        X = X0.copy()
        for k in range(STEPS):
            assert np.max(worst_row(poly, X)) <= TRAJECTORY_TOL, (kind, k)
            assert np.max(X @ Hn.T - hn) <= TRAJECTORY_TOL, (kind, k)
            if seq is None:  # greedy: the corner that pushes hardest against the set
                nxt = (X @ A.T)[:, None, :] + V[None, :, :]
                pick = np.argmax(worst_row(poly, nxt), axis=1)
                X = nxt[np.arange(X.shape[0]), pick]
            else:
                X = X @ A.T + seq[k] @ E.T


def test_scalar_system_by_hand() -> None:
    """``x+ = a x + w``, ``|x| <= 1``, ``|w| <= wbar``: ``sigma_inf = wbar/(1 - |a|)``.

    The set is ``[-1, 1]`` whenever ``wbar < 1 - |a|`` (then ``|a x + w| <= |a| + wbar < 1``),
    and no robust set exists beyond: the largest scale is ``(1 - |a|)/wbar`` (to the tail bound
    and ``tol``).
    """
    a, wbar = -0.6, 0.3
    W = Zonotope.from_box([-wbar], [wbar])
    res = robust_maximal_admissible_set([[a]], [[1.0], [-1.0]], [1.0, 1.0], [[1.0]], W)
    assert res.t_star == 0
    assert res.polyhedron.same_representation(Polyhedron([[1.0], [-1.0]], [1.0, 1.0]))
    np.testing.assert_allclose(res.sigma_inf, wbar / (1 - abs(a)), rtol=2e-6)
    assert res.worst_margin == pytest.approx(1 - wbar / (1 - abs(a)), rel=1e-5)
    with pytest.raises(DisturbanceTooLargeError) as info:
        robust_maximal_admissible_set([[a]], [[1.0], [-1.0]], [1.0, 1.0], [[1.0]], W.scaled(2.0))
    assert 2.0 * info.value.largest_scale == pytest.approx((1 - abs(a)) / wbar, rel=1e-5)
    assert isinstance(info.value, RefgovError) and isinstance(info.value, ValueError)
    assert str(info.value).count(".") <= 3  # one sentence (numbers have points)
    copy = pickle.loads(pickle.dumps(info.value))
    assert copy.largest_scale == info.value.largest_scale and str(copy) == str(info.value)


@pytest.mark.parametrize("seed", range(8))
def test_points_of_the_set_stay_in_it_under_every_disturbance(seed: int) -> None:
    """Vertices (boundary), hit-and-run points; random, vertex and greedy sequences, 300 steps."""
    A, H, h, E, W = robust_problem(seed, 0.6)
    res = robust_maximal_admissible_set(A, H, h, E, W)
    poly = res.polyhedron
    rng = np.random.default_rng(seed)
    X0 = np.vstack([lp_vertices(poly, rng, 15), hit_and_run(poly, rng, 15)])
    simulate_and_check(poly, A, E, W, H, h, X0, rng)


def definition_excess(A, H, h, E, W, X, horizon):  # noqa: ANN001, ANN201
    """``max_(i, k <= horizon) (H_i A^k x + sigma_k(H_i) - h_i)`` (normalised), sigma by
    vertex enumeration; also the maximising (i, k) per point."""
    norms = np.linalg.norm(H, axis=1)
    Hn, hn = H / norms[:, None], h / norms
    sig = np.array([brute_support_sum(A, E, W, c, horizon) for c in Hn])  # (m, K + 1)
    excess = np.full(X.shape[0], -np.inf)
    arg = np.zeros((X.shape[0], 2), dtype=int)
    Xk = X.copy()
    for k in range(horizon + 1):
        vals = Xk @ Hn.T + sig[:, k] - hn
        better = vals.max(axis=1) > excess
        arg[better] = np.column_stack([vals.argmax(axis=1), np.full(X.shape[0], k)])[better]
        excess = np.maximum(excess, vals.max(axis=1))
        Xk = Xk @ A.T
    return excess, arg


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 7])
def test_the_set_is_maximal_by_definition_and_by_adversarial_sequences(seed: int) -> None:
    A, H, h, E, W = robust_problem(seed, 0.5)
    poly = robust_maximal_admissible_set(A, H, h, E, W).polyhedron
    rng = np.random.default_rng(seed)
    # Random points around the set: the definition (k <= 300) and the set agree off a 1e-7 band.
    X = hit_and_run(poly, rng, 60) * rng.uniform(0.7, 1.3, size=(60, 1))
    excess, _ = definition_excess(A, H, h, E, W, X, STEPS)
    slack = worst_row(poly, X)
    clear = (np.abs(excess) > 1e-7) & (np.abs(slack) > 1e-7)
    np.testing.assert_array_equal(excess[clear] <= 0, slack[clear] <= 0)
    assert np.count_nonzero(clear & (slack > 0)) > 5 and np.count_nonzero(clear & (slack < 0)) > 5
    # Points pushed 1e-4 out of a facet: the worst-case sequence for their violated (i, k)
    # really breaks row i at step k.
    V = lp_vertices(poly, rng, 10)
    centre = poly.chebyshev_centre()[0]
    out = V + 1e-3 * (V - centre)
    excess, arg = definition_excess(A, H, h, E, W, out, STEPS)
    assert np.all(excess > 0)
    norms = np.linalg.norm(H, axis=1)
    Vw = corners(W)
    for x, (i, k) in zip(out, arg):
        c = H[i] / norms[i]
        state = x.copy()
        for j in range(k):  # w_j maximises c A^(k-1-j) E w
            row = c @ np.linalg.matrix_power(A, k - 1 - j) @ E
            state = A @ state + E @ Vw[int(np.argmax(Vw @ row))]
        assert c @ state > h[i] / norms[i]


@pytest.mark.parametrize("method", ["fast", "reference"])
def test_no_disturbance_gives_the_nominal_set_exactly(method: str) -> None:
    rng = np.random.default_rng(5)
    for _ in range(3):
        n = int(rng.integers(2, 5))
        A = random_stable_matrix(rng, n, 0.9)
        H, h = symmetric_constraints(rng, n, n)
        nominal = maximal_admissible_set(A, H, h, method=method)
        for W, E in ((Zonotope.origin(2), rng.standard_normal((n, 2))),
                     (Zonotope.from_box([-1.0], [1.0]), np.zeros((n, 1)))):
            robust = robust_maximal_admissible_set(A, H, h, E, W, method=method)
            np.testing.assert_array_equal(robust.polyhedron.H, nominal.polyhedron.H)
            np.testing.assert_array_equal(robust.polyhedron.h, nominal.polyhedron.h)
            assert (robust.t_star, robust.rows_total, robust.lp_count) == (
                nominal.t_star, nominal.rows_total, nominal.lp_count)
            assert robust.worst_margin == 1.0 and robust.tail_horizon == 0


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 6])
def test_fast_equals_reference_and_the_set_shrinks_as_w_grows(seed: int) -> None:
    A, H, h, E, W = robust_problem(seed, 1.0)
    sets = []
    for fraction in (0.0, 0.3, 0.6, 0.9):
        fast = robust_maximal_admissible_set(A, H, h, E, W.scaled(fraction))
        ref = robust_maximal_admissible_set(A, H, h, E, W.scaled(fraction), method="reference")
        assert fast.t_star == ref.t_star and fast.rows_total == ref.rows_total
        assert fast.polyhedron.same_representation(ref.polyhedron, rtol=1e-6, atol=1e-7)
        sets.append(fast.polyhedron)
    for larger, smaller in zip(sets, sets[1:]):
        assert larger.contains_set(smaller) and not smaller.contains_set(larger)


@pytest.mark.parametrize("seed", range(3))
def test_too_large_disturbance_is_reported_with_the_largest_scale(seed: int) -> None:
    A, H, h, E, W = robust_problem(seed, 1.0)  # W at exactly its largest scale
    robust_maximal_admissible_set(A, H, h, E, W.scaled(0.99))
    with pytest.raises(DisturbanceTooLargeError) as info:
        robust_maximal_admissible_set(A, H, h, E, W.scaled(1.01))
    assert info.value.largest_scale == pytest.approx(1 / 1.01, rel=1e-9)
    # Brute force: at the largest scale some row's sigma_inf (a direct sum) uses up its bound.
    norms = np.linalg.norm(H, axis=1)
    direct = np.array([brute_support_sum(A, E, W, c, huge_horizon(A))[-1]
                       for c in H / norms[:, None]])
    ratio = np.min((h / norms) / direct)
    assert 1.0 <= ratio <= 1.01


def test_robust_result_fields() -> None:
    A, H, h, E, W = robust_problem(1, 0.5)
    res = robust_maximal_admissible_set(A, H, h, E, W, remove_redundant=False)
    assert res.rows == res.rows_total
    assert res.disturbance is W and res.disturbance_matrix.shape == E.shape
    np.testing.assert_allclose(np.linalg.norm(res.output_rows, axis=1), 1.0, rtol=1e-12)
    assert np.all(res.sigma_inf > 0) and 0 < res.worst_margin < 1
    np.testing.assert_allclose(res.worst_margin,
                               np.min((res.output_bounds - res.sigma_inf) / res.output_bounds))
    calls = []
    robust_maximal_admissible_set(A, H, h, E, W, progress=lambda *a: calls.append(a))
    assert [c[0] for c in calls] == list(range(res.t_star + 1))


def test_robust_linear_bad_input() -> None:
    A = np.array([[0.5, 0.2], [0.0, 0.4]])
    H, h = np.vstack([np.eye(2), -np.eye(2)]), np.ones(4)
    W = Zonotope.from_box([-0.1], [0.1])
    with pytest.raises(NotStableError):
        robust_maximal_admissible_set(np.diag([0.5, 1.2]), H, h, [[0.0], [1.0]], W)
    with pytest.raises(ConfigError):
        robust_maximal_admissible_set(A, H, h, [[0.0, 1.0]], W)
    with pytest.raises(ConfigError):
        robust_maximal_admissible_set(A, H, h, [[0.0], [1.0]], [0.1])  # type: ignore[arg-type]
    with pytest.raises(ConfigError):
        robust_maximal_admissible_set(A, H, h, [[0.0], [np.nan]], W)
    with pytest.raises(ConfigError):
        robust_maximal_admissible_set(A, H, h, [[0.0], [1.0]], W,
                                      method="textbook")  # type: ignore[arg-type]
    with pytest.raises(ConfigError):
        robust_maximal_admissible_set(A, np.ones((2, 3)), h[:2], [[0.0], [1.0]], W)


# ------------------------------------------------------------------------ constant reference
def constant_reference_problem():  # noqa: ANN201
    rng = np.random.default_rng(4)
    A = random_stable_matrix(rng, 3, 0.85)
    B = rng.standard_normal((3, 1))
    C = rng.standard_normal((2, 3))
    D = rng.standard_normal((2, 1)) * 0.1
    H_y, h_y = np.vstack([np.eye(2), -np.eye(2)]), np.ones(4)
    E = rng.standard_normal((3, 2))
    return A, B, C, D, H_y, h_y, E


def test_constant_reference_without_disturbance_is_the_nominal_set() -> None:
    A, B, C, D, H_y, h_y, E = constant_reference_problem()
    nominal = constant_reference_admissible_set(A, B, H_y, h_y, C, D, epsilon=0.05)
    robust = robust_constant_reference_admissible_set(A, B, H_y, h_y, C, D, E,
                                                      Zonotope.origin(2), epsilon=0.05)
    np.testing.assert_array_equal(robust.polyhedron.H, nominal.polyhedron.H)
    np.testing.assert_array_equal(robust.polyhedron.h, nominal.polyhedron.h)
    assert robust.t_star == nominal.t_star


def test_constant_reference_set_is_robustly_admissible() -> None:
    A, B, C, D, H_y, h_y, E = constant_reference_problem()
    W0 = Zonotope.from_box(-np.ones(2), np.ones(2))
    with pytest.raises(DisturbanceTooLargeError) as info:
        robust_constant_reference_admissible_set(A, B, H_y, h_y, C, D, E, W0.scaled(1e3))
    W = W0.scaled(0.4e3 * info.value.largest_scale)
    res = robust_constant_reference_admissible_set(A, B, H_y, h_y, C, D, E, W, epsilon=0.05)
    n, q = 3, 1
    A_aug = np.block([[A, B], [np.zeros((q, n)), np.eye(q)]])
    E_aug = np.vstack([E, np.zeros((q, 2))])
    np.testing.assert_array_equal(res.disturbance_matrix, E_aug)
    H_aug = H_y @ np.hstack([C, D])
    rng = np.random.default_rng(0)
    poly = res.polyhedron
    X0 = np.vstack([lp_vertices(poly, rng, 12), hit_and_run(poly, rng, 12)])
    simulate_and_check(poly, A_aug, E_aug, W, H_aug, h_y, X0, rng)
    # The steady-state bound holds on the set: (1 - eps)(h_y - sigma_inf) with sigma_inf
    # from a direct sum.
    G_ss = C @ np.linalg.solve(np.eye(3) - A, B) + D
    sigma = np.array([brute_support_sum(A, E, W, c, huge_horizon(A))[-1] for c in H_y @ C])
    for row, bound in zip(H_y @ G_ss, 0.95 * (h_y - sigma)):
        assert poly.support(np.concatenate([np.zeros(3), row])) <= bound + 1e-8
    with pytest.raises(ConfigError):
        robust_constant_reference_admissible_set(A, B, H_y, h_y, C, D, E, W, epsilon=1.0)


# ------------------------------------------------------------------------ sampled disturbance
def exact_responses(A: np.ndarray, E: np.ndarray, tau: float, values: np.ndarray) -> np.ndarray:
    """x(tau) from 0 under piecewise-constant d: ``values[t, j]`` on the j-th of the equal
    pieces of [0, tau] (exact: one expm of the augmented matrix). Shape (trials, n)."""
    n, m = E.shape
    steps = values.shape[1]
    aug = np.zeros((n + m, n + m))
    aug[:n, :n], aug[:n, n:] = A, E
    F = scipy.linalg.expm(aug * (tau / steps))
    X = np.zeros((values.shape[0], n))
    for j in range(steps):
        X = X @ F[:n, :n].T + values[:, j] @ F[:n, n:].T
    return X


SAMPLED_CASES = [
    (np.array([[0.0, 1.0], [-4.0, -0.6]]), np.array([[0.0], [1.0]]), np.array([2.0]), 0.5),
    (np.array([[-0.5, 2.0, 0.0], [-1.0, -0.2, 0.5], [0.3, 0.0, -1.0]]),
     np.array([[1.0, 0.0], [0.0, 0.0], [0.5, 1.0]]), np.array([0.3, 1.5]), 0.8),
]


@pytest.mark.parametrize("case", range(len(SAMPLED_CASES)))
def test_sampled_disturbance_contains_every_sampled_disturbance_and_is_tight(case: int) -> None:
    A, E, dbar, tau = SAMPLED_CASES[case]
    Z = sampled_disturbance(A, E, dbar, tau)
    rng = np.random.default_rng(case)
    n, m = E.shape
    # Random piecewise-constant and bang-bang d: values held over random runs of a grid of
    # 1999 steps (not aligned with the zonotope's pieces), 5-300 switches each.
    steps, trials = 1999, 40
    values = np.empty((trials, steps, m))
    for t in range(trials):
        cuts = np.sort(rng.choice(np.arange(1, steps), size=int(rng.integers(5, 300)),
                                  replace=False))
        run = np.searchsorted(cuts, np.arange(steps), side="right")
        u = rng.uniform(-1, 1, size=(cuts.size + 1, m))
        values[t] = (np.sign(u) if t % 2 else u)[run] * dbar
    ends = exact_responses(A, E, tau, values)
    directions = rng.standard_normal((60, n))
    assert np.all(directions @ ends.T <= Z.support(directions)[:, None] + 1e-12)
    # The best disturbance of each direction: d_l = dbar_l sign(c e^(A(tau - s)) E_l), on the
    # grid. Its end point is inside, and the zonotope's support is within a few % of it.
    h = tau / steps
    mid = (np.arange(steps) + 0.5) * h
    step = scipy.linalg.expm(A * h)
    kernels = [scipy.linalg.expm(A * (tau - mid[-1])) @ E]  # e^(A (tau - s)) E at midpoints
    for _ in range(steps - 1):
        kernels.append(step @ kernels[-1])
    kernels = np.array(kernels[::-1])  # (steps, n, m), in the order of mid
    best_values = np.sign(np.einsum("ci,kil->ckl", directions, kernels)) * dbar
    best = np.einsum("ci,ci->c", directions, exact_responses(A, E, tau, best_values))
    support = Z.support(directions)
    assert np.all(best <= support + 1e-12)
    ratios = support / best
    assert np.median(ratios) < 1.03 and np.quantile(ratios, 0.9) < 1.05


@pytest.mark.parametrize("case, period", [(0, 0.1), (0, 0.07), (1, 0.2)])
def test_a_sawtooth_bound_contains_every_disturbance_under_it_and_is_tight(case: int, period: float) -> None:
    """``|d(s)| <= dbar frac(s / P)``: random and best disturbances under the sawtooth (on a
    grid of 1999 steps, each value at its step's worst point of the profile) end inside the
    zonotope, whose support is within a few % of the best's and well inside the constant
    bound's (whole periods in tau, and a period that does not divide it)."""
    A, E, dbar, tau = SAMPLED_CASES[case]
    Z = sampled_disturbance(A, E, dbar, tau, sawtooth=period)
    flat = sampled_disturbance(A, E, dbar, tau)
    rng = np.random.default_rng(7 + case)
    n, m = E.shape
    steps, trials = 1999, 40
    h = tau / steps
    mid = (np.arange(steps) + 0.5) * h
    # The profile's value at each step's midpoint: a piecewise-constant d under the sawtooth
    # (up to the step's O(h) slope, far below the tolerances below).
    phi = np.mod(mid, period) / period
    u = rng.uniform(-1, 1, size=(trials, steps, m))
    values = np.where(np.arange(trials)[:, None, None] % 2 == 1, np.sign(u), u) * dbar * phi[None, :, None]
    ends = exact_responses(A, E, tau, values)
    directions = rng.standard_normal((60, n))
    support = Z.support(directions)
    assert np.all(directions @ ends.T <= support[:, None] + 1e-12)
    step = scipy.linalg.expm(A * h)
    kernels = [scipy.linalg.expm(A * (tau - mid[-1])) @ E]
    for _ in range(steps - 1):
        kernels.append(step @ kernels[-1])
    kernels = np.array(kernels[::-1])
    best_values = np.sign(np.einsum("ci,kil->ckl", directions, kernels)) * dbar * phi[None, :, None]
    best = np.einsum("ci,ci->c", directions, exact_responses(A, E, tau, best_values))
    assert np.all(best <= support + 1e-9)
    ratios = support / best
    assert np.median(ratios) < 1.03 and np.quantile(ratios, 0.9) < 1.06, ratios
    assert np.all(support <= 0.7 * flat.support(directions))  # about half of the constant bound's


def test_sampled_disturbance_pieces_rule_and_structure() -> None:
    A, E, dbar, tau = SAMPLED_CASES[0]
    Z = sampled_disturbance(A, E, dbar, tau)
    n_box = int(np.count_nonzero(np.any(Z.generators[:, -2:] != 0, axis=0)))
    N = Z.n_generators - n_box
    box = np.abs(Z.generators[:, N:]).sum(axis=1)
    main = np.abs(Z.generators[:, :N]).sum(axis=1)
    assert np.all(box <= constants.SAMPLED_REMAINDER_RTOL * main)
    # The same N given explicitly gives the same set; half of it, a looser remainder.
    np.testing.assert_array_equal(sampled_disturbance(A, E, dbar, tau, pieces=N).generators,
                                  Z.generators)
    coarse = sampled_disturbance(A, E, dbar, tau, pieces=max(1, N // 2))
    assert np.all(np.abs(coarse.generators[:, -2:]).sum(axis=1) > box)
    # A coordinate the disturbance cannot reach (a decoupled third state) stays exactly 0.
    A3 = scipy.linalg.block_diag(A, [[-0.3]])
    Z3 = sampled_disturbance(A3, np.vstack([E, [[0.0]]]), dbar, tau)
    np.testing.assert_array_equal(Z3.generators[2], 0.0)
    np.testing.assert_allclose(Z3.radius()[:2], Z.radius(), rtol=1e-12)
    # No disturbance: the origin.
    assert sampled_disturbance(A, E, 0.0, tau).n_generators == 0


@pytest.mark.parametrize(
    "args",
    [
        (np.ones((2, 3)), np.ones((2, 1)), 1.0, 0.1),
        (np.eye(2), np.ones((3, 1)), 1.0, 0.1),
        (np.eye(2), np.ones((2, 1)), [1.0, 2.0], 0.1),
        (np.eye(2), np.ones((2, 1)), -1.0, 0.1),
        (np.eye(2), np.ones((2, 1)), 1.0, 0.0),
        (np.eye(2), np.ones((2, 1)), 1.0, np.nan),
        (np.full((2, 2), np.inf), np.ones((2, 1)), 1.0, 0.1),
    ],
)
def test_sampled_disturbance_bad_input(args) -> None:  # noqa: ANN001
    with pytest.raises(ConfigError):
        sampled_disturbance(*args)
    with pytest.raises(ConfigError):
        sampled_disturbance(np.eye(2), np.ones((2, 1)), 1.0, 0.1, pieces=0)
    with pytest.raises(ConfigError):
        sampled_disturbance(np.eye(2), np.ones((2, 1)), 1.0, 0.1, sawtooth=0.0)


@pytest.mark.parametrize("seed", range(3))
def test_independent_blocks_with_a_disturbance_that_couples_them(seed: int) -> None:
    """Block-diagonal A, rows per block, one disturbance entering both blocks: the fast method
    splits the blocks (each with its own tightening, mapped to its rows) and must return the
    reference method's set, which does not split."""
    rng = np.random.default_rng(70 + seed)
    A1, A2 = random_stable_matrix(rng, 2, 0.8), random_stable_matrix(rng, 3, 0.7)
    A = scipy.linalg.block_diag(A1, A2)
    perm = rng.permutation(5)
    A = A[np.ix_(perm, perm)]
    H1, h1 = symmetric_constraints(rng, 2, 2)
    H2, h2 = symmetric_constraints(rng, 3, 2)
    H = scipy.linalg.block_diag(H1, H2)[:, perm]
    h = np.concatenate([h1, h2])
    E = rng.standard_normal((5, 1))
    W0 = Zonotope.from_box([-1.0], [1.0])
    W = W0.scaled(0.5 * largest_scale(A, H, h, E, W0))
    fast = robust_maximal_admissible_set(A, H, h, E, W)
    ref = robust_maximal_admissible_set(A, H, h, E, W, method="reference")
    assert fast.blocks == 2 and ref.blocks == 1
    assert fast.t_star == ref.t_star and fast.rows_total == ref.rows_total
    assert fast.polyhedron.same_representation(ref.polyhedron, rtol=1e-6, atol=1e-7)
    rng2 = np.random.default_rng(seed)
    X0 = np.vstack([lp_vertices(fast.polyhedron, rng2, 10), hit_and_run(fast.polyhedron, rng2, 10)])
    simulate_and_check(fast.polyhedron, A, E, W, H, h, X0, rng2)
