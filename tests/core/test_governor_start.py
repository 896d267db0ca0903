"""The start-up problem of a degree <= 2 lift (refgov.core.governors._start): rows as quadratics in the
reference, the screening of rows by the disc, and the certificate of global optimality, each
checked against brute force."""

from __future__ import annotations

import numpy as np
import pytest

from refgov.core.governors import PolynomialReferenceGovernor
from refgov.core.governors._start import START_OPTIMALITY_GAP, StartRows
from refgov.core.lifting import monomial_basis
from refgov.quadrotor.governor import _PLANT_TO_DESIGN, EnvelopeGovernor
from refgov.quadrotor.scenarios import get_scenario
from refgov.flight.simulation import simulate

#: Round-off of a row value or gradient assembled from the quadratic coefficients, against the
#: lifted row (|H| <= 1, |Z| <= ~30 on these points).
EXPANSION_ATOL = 1e-11


def _plane_basis():  # noqa: ANN202
    """z = (x, v1, v2), monomials of degree 1 and 2."""
    return monomial_basis(3, 2)


def _row(basis, coefficients: dict[tuple[int, ...], float]) -> np.ndarray:  # noqa: ANN001
    row = np.zeros(basis.size)
    for j, t in enumerate(basis.index_tuples):
        row[j] = coefficients.get(tuple(t), 0.0)
    return row


def _outside_the_unit_disc() -> tuple[np.ndarray, np.ndarray]:
    """``1 - v1^2 - v2^2 <= 0`` and ``|v_j| <= 3``: a set that is not convex in v."""
    basis = _plane_basis()
    rows = [_row(basis, {(1, 1): -1.0, (2, 2): -1.0})]
    bounds = [-1.0]
    for j in (1, 2):
        rows += [_row(basis, {(j,): 1.0}), _row(basis, {(j,): -1.0})]
        bounds += [3.0, 3.0]
    return np.array(rows), np.array(bounds)


def _start_rows(H: np.ndarray, h: np.ndarray) -> StartRows:
    basis = _plane_basis()
    return StartRows(H, h, np.ascontiguousarray(basis._gather), 3, np.array([1, 2]))


def test_rows_are_the_lifted_rows_as_quadratics_in_the_reference(default_design) -> None:  # noqa: ANN001
    """Value and Jacobian of every row equal ``h - H lift(z(x, v))`` and ``-H dlift/dv`` at random
    states and references, whatever the disc's centre (the expansion is exact, degree 2)."""
    governor = EnvelopeGovernor(default_design).governor
    rows = governor._start_rows
    assert rows is not None
    rng = np.random.default_rng(5)
    for _ in range(20):
        x = rng.normal(0.0, 0.3, governor.state_index.size)
        centre = rng.normal(0.0, 2.0, 2)
        constraint, jacobian, kept = rows.problem(governor._extended(x, centre), np.inf)
        assert kept == governor.H.shape[0]
        for v in rng.normal(0.0, 3.0, (5, 2)):
            z = governor.compose(x, v)
            np.testing.assert_allclose(constraint(v), governor.h - governor.H @ governor._lift(z),
                                       rtol=0.0, atol=EXPANSION_ATOL)
            lifted_jacobian = governor.basis.jacobian(z)[:, governor.reference_index]
            np.testing.assert_allclose(jacobian(v), -governor.H @ lifted_jacobian, rtol=0.0,
                                       atol=EXPANSION_ATOL)


def test_screened_rows_hold_strictly_on_the_whole_disc(default_design) -> None:  # noqa: ANN001
    """Every row the screening drops is strictly inside at 4,000 random points of the disc and
    400 points on its boundary: it cannot bind at any point closer than the known candidate."""
    governor = EnvelopeGovernor(default_design).governor
    rows = governor._start_rows
    assert rows is not None
    rng = np.random.default_rng(11)
    dropped_total = 0
    for radius in (0.1, 0.5, 2.0):
        x = rng.normal(0.0, 0.2, governor.state_index.size)
        centre = rng.normal(0.0, 1.0, 2)
        extended = governor._extended(x, centre)
        _, _, kept = rows.problem(extended, radius)
        a, B = rows.expansion(extended)
        upper = a + np.linalg.norm(B, axis=1) * radius + np.abs(rows.C).sum(axis=1) * radius**2
        dropped = np.flatnonzero(upper < -1e-9)
        assert kept == governor.H.shape[0] - dropped.size
        dropped_total += dropped.size
        angle = rng.uniform(0.0, 2 * np.pi, 4400)
        scale = np.concatenate([np.sqrt(rng.uniform(0.0, 1.0, 4000)), np.ones(400)])
        points = centre + radius * scale[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])
        values = np.array([governor.H[dropped] @ governor._lift(governor.compose(x, v))
                           - governor.h[dropped] for v in points])
        assert np.all(values < 0.0)
    assert dropped_total > 0  # the screening did drop rows


def test_certificate_proves_the_global_minimum_and_refuses_a_local_one() -> None:
    """Outside the unit disc, from t = (0.1, 0): (1, 0) is the global answer (gap 0: the KKT
    multiplier 0.9 is below the curvature bound 1), (-1, 0) only a KKT point (multiplier 1.1:
    no bound, inf), and a feasible point that is not a KKT point gets a gap of its own size."""
    H, h = _outside_the_unit_disc()
    rows = _start_rows(H, h)
    np.testing.assert_allclose(rows.curvature_deficit, [1.0, 0, 0, 0, 0], rtol=0, atol=1e-15)
    t = np.array([0.1, 0.0])

    def gap(v: list[float]) -> float:
        return rows.optimality_gap(np.array([0.0, *v, 1.0]), t)

    assert gap([1.0, 0.0]) <= 1e-15
    assert gap([-1.0, 0.0]) == np.inf
    far = gap([0.0, 2.0])  # feasible, distance^2 4.01, the true minimum 0.81
    assert far >= 4.01 - 0.81


@pytest.mark.parametrize("seed", range(12))
def test_certificate_against_brute_force(seed: int) -> None:
    """Random quadratic rows in v (convex and not), a random infeasible target, SLSQP's answer
    from it: whenever the certificate gives a gap, no feasible point of a 601 x 601 grid (f <= 0
    exactly) is closer to t than ``d*^2 - gap``."""
    import scipy.optimize

    basis = _plane_basis()
    rng = np.random.default_rng(seed)
    H = np.zeros((6, basis.size))
    quadratic = [j for j, t in enumerate(basis.index_tuples) if 0 not in t]
    H[:, quadratic] = rng.normal(0.0, 1.0, (6, len(quadratic)))
    h = rng.uniform(0.2, 1.0, 6)
    rows = _start_rows(H, h)
    grid = np.linspace(-3.0, 3.0, 601)
    V = np.stack(np.meshgrid(grid, grid), axis=-1).reshape(-1, 2)
    lifted = basis.lift(np.column_stack([np.zeros(len(V)), V]))
    feasible = np.all(lifted @ H.T - h <= 0.0, axis=1) & np.all(np.abs(V) <= 3.0, axis=1)
    checked = 0
    for _ in range(6):
        t = rng.uniform(-2.0, 2.0, 2)
        constraint, jacobian, _ = rows.problem(np.array([0.0, *t, 1.0]), np.inf)
        result = scipy.optimize.minimize(
            lambda v: float(np.sum((v - t) ** 2)), t, jac=lambda v: 2.0 * (v - t), method="SLSQP",
            constraints=[{"type": "ineq", "fun": constraint, "jac": jacobian}],
            options={"maxiter": 200, "ftol": 1e-12})
        v = result.x
        if not np.all(constraint(v) >= -1e-9) or not feasible.any():
            continue
        gap = rows.optimality_gap(np.array([0.0, *v, 1.0]), t)
        if not np.isfinite(gap):
            continue
        nearest = float(np.min(np.sum((V[feasible] - t) ** 2, axis=1)))
        assert nearest >= float(np.sum((v - t) ** 2)) - gap - 1e-9
        checked += 1
    assert checked > 0


def test_governor_start_up_finds_the_global_answer_outside_a_disc() -> None:
    """The whole start-up on the non-convex set: from v_nom = (0.1, 0) with the admissible guess
    (-1.5, 0) (whose own move stops at (-1, 0)), it returns (1, 0), the global answer."""
    H, h = _outside_the_unit_disc()
    governor = PolynomialReferenceGovernor(H, h, _plane_basis(), [1, 2], 0.9)
    v = governor.initialise([0.0], [0.1, 0.0], v_guess=[-1.5, 0.0])
    np.testing.assert_allclose(v, [1.0, 0.0], rtol=0.0, atol=1e-6)
    assert governor.is_admissible(governor.compose([0.0], v))


def test_quadrotor_start_ups_agree_with_the_full_multistart(default_design) -> None:  # noqa: ANN001
    """On the quadrotor's set, starts that need the solver (paper-c's and random ones): the
    screened, certified start-up returns the answer of the full-row multi-start to 1e-9, no
    farther from v_nom (squared) than START_OPTIMALITY_GAP, and each answer is proved optimal
    within START_OPTIMALITY_GAP."""
    fast_governor = EnvelopeGovernor(default_design).governor
    full_governor = EnvelopeGovernor(default_design).governor
    full_governor._start_rows = None  # the generic path: every row, every start
    sc = get_scenario("paper-c")
    params = default_design.params
    s0 = sc.initial_state(params)
    v_nom0 = simulate(params, sc.trajectory(), s0, params.Ts, None).v_nom[0]
    problems = [(s0[_PLANT_TO_DESIGN], v_nom0)]
    rng = np.random.default_rng(3)
    while len(problems) < 12:
        x = s0[_PLANT_TO_DESIGN] + rng.normal(0.0, 0.3, 6)
        target = v_nom0 * rng.uniform(0.5, 1.5) + rng.normal(0.0, 0.5, 2)
        if not fast_governor.is_admissible(fast_governor.compose(x, target)) and \
                fast_governor.is_admissible(fast_governor.compose(x, np.zeros(2))):
            problems.append((x, target))
    for x, target in problems:
        v = fast_governor.initialise(x, target)
        v_full = full_governor.initialise(x, target)
        np.testing.assert_allclose(v, v_full, rtol=0.0, atol=1e-9)
        assert np.sum((v - target) ** 2) <= np.sum((v_full - target) ** 2) + START_OPTIMALITY_GAP
        assert fast_governor.is_admissible(fast_governor.compose(x, v))
        gap = fast_governor._start_rows.optimality_gap(fast_governor._extended(x, v), target)
        assert gap <= START_OPTIMALITY_GAP
