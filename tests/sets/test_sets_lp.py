"""Tests of refgov.core.sets.lp: the HiGHS interface."""

from __future__ import annotations

import numpy as np
import pytest

from refgov.base.errors import SolverError
from refgov.core.sets import lp
from refgov.core.sets.lp import IncrementalMaximiser, maximise, maximise_each

RTOL, ATOL = 1e-9, 1e-9


def test_maximise_on_a_box_returns_the_corner() -> None:
    H = np.vstack([np.eye(2), -np.eye(2)])
    h = np.array([1.0, 2.0, 3.0, 4.0])  # -3 <= x1 <= 1, -4 <= x2 <= 2
    res = maximise([1.0, -1.0], H, h)
    assert res.status == "optimal"
    np.testing.assert_allclose(res.value, 1.0 + 4.0, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(res.x, [1.0, -4.0], rtol=RTOL, atol=ATOL)


def test_maximise_with_box_bounds_and_no_rows() -> None:
    res = maximise([2.0, 1.0], np.zeros((0, 2)), np.zeros(0), bounds=([-1, -1], [0.5, 3]))
    np.testing.assert_allclose(res.value, 2 * 0.5 + 3, rtol=RTOL, atol=ATOL)


def test_unbounded_raises_unless_allowed() -> None:
    H, h = np.array([[1.0, 0.0]]), np.array([1.0])
    with pytest.raises(SolverError):
        maximise([0.0, 1.0], H, h)
    res = maximise([0.0, 1.0], H, h, allow_unbounded=True)
    assert res.status == "unbounded" and res.value == np.inf and res.x is None


def test_infeasible_raises_unless_allowed() -> None:
    H, h = np.array([[1.0], [-1.0]]), np.array([-1.0, -1.0])  # x <= -1 and x >= 1
    with pytest.raises(SolverError):
        maximise([1.0], H, h)
    assert maximise([1.0], H, h, allow_infeasible=True).status == "infeasible"
    # An infeasible LP with an unbounded-looking objective is still reported infeasible.
    assert maximise([0.0], H, h, allow_infeasible=True, allow_unbounded=True).status == "infeasible"


def test_maximise_each_matches_one_off_solves() -> None:
    rng = np.random.default_rng(3)
    H = rng.standard_normal((30, 4))
    h = rng.uniform(0.5, 1.5, 30)
    C = rng.standard_normal((6, 4))
    many = maximise_each(C, H, h)
    for c, r in zip(C, many):
        np.testing.assert_allclose(r.value, maximise(c, H, h).value, rtol=1e-8, atol=1e-9)


def test_incremental_maximiser_agrees_with_linprog_as_rows_are_added() -> None:
    """Dual-form persistent model: value, maximiser and warm start against one-off LPs."""
    rng = np.random.default_rng(7)
    n = 5
    G = rng.standard_normal((8, n))
    g = rng.uniform(0.5, 1.5, 8)
    model = IncrementalMaximiser(n, G, g)
    bases = {}
    objectives = rng.standard_normal((3, n))
    for step in range(6):
        for k in range(3):
            # Objectives drift a little between steps, as in the MOAS loop.
            c = objectives[k] + 0.05 * step * rng.standard_normal(n)
            b = 1.0 + abs(c).sum()
            value, x, bases[k] = model.maximise(c, b, bases.get(k))
            ref = maximise(c, np.vstack([G, c]), np.append(g, b))
            np.testing.assert_allclose(value, ref.value, rtol=1e-8, atol=1e-9)
            np.testing.assert_allclose(c @ x, value, rtol=1e-8, atol=1e-9)
            assert np.all(G @ x <= g + 1e-8)
        new = rng.standard_normal((4, n))
        new_g = rng.uniform(0.5, 1.5, 4)
        model.add_rows(new, new_g)
        G, g = np.vstack([G, new]), np.concatenate([g, new_g])
    assert model.solves == 18 and model.m == G.shape[0]


def test_incremental_maximiser_is_bounded_on_an_unbounded_set() -> None:
    """The tested row's own bound keeps the LP bounded while the set is not."""
    model = IncrementalMaximiser(2, np.array([[1.0, 0.0]]), np.array([1.0]))
    value, x, _ = model.maximise(np.array([0.0, 1.0]), 7.0)
    np.testing.assert_allclose(value, 7.0, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(x[1], 7.0, rtol=RTOL, atol=ATOL)


def test_incremental_maximiser_rejects_negative_bounds() -> None:
    with pytest.raises(ValueError):
        IncrementalMaximiser(1, np.array([[1.0]]), np.array([-1.0]))


def test_incremental_maximiser_without_the_tested_row() -> None:
    """On a bounded set the tested row can be dropped; on an unbounded one that fails loudly."""
    H = np.vstack([np.eye(2), -np.eye(2)])
    h = np.array([1.0, 2.0, 3.0, 4.0])
    model = IncrementalMaximiser(2, H, h)
    model.bound_by_tested_row(False)
    value, x, _ = model.maximise(np.array([1.0, 1.0]), None)
    np.testing.assert_allclose(value, 3.0, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(x, [1.0, 2.0], rtol=RTOL, atol=ATOL)
    open_model = IncrementalMaximiser(2, H[:1], h[:1])
    open_model.bound_by_tested_row(False)
    with pytest.raises(SolverError):
        open_model.maximise(np.array([0.0, 1.0]), None)


def test_no_solver_banner_on_stdout() -> None:
    """Command-line --json output must stay pure: HiGHS's start-up banner is muted."""
    import subprocess
    import sys

    code = "from refgov.core.sets.lp import maximise; maximise([1.0], [[1.0]], [1.0])"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout == ""


def test_maximise_each_retries_a_warm_solve_that_ends_without_a_status(monkeypatch) -> None:
    """A warm-started HiGHS model that ends "Not Set" (seen on a robust design's tube LPs) is
    rebuilt for that objective, so the answers equal the one-off solves; a genuinely failing
    objective still raises after its retry."""
    import refgov.core.sets.lp as lp

    rng = np.random.default_rng(3)
    H = rng.normal(size=(30, 4))
    h = rng.uniform(1.0, 2.0, 30)
    C = rng.normal(size=(6, 4))
    real = lp._solve
    calls = {"n": 0}

    def flaky(solver, c, allow_unbounded, allow_infeasible):
        calls["n"] += 1
        if calls["n"] == 3:  # the third warm solve "fails"
            raise SolverError("LP did not solve to optimality: Not Set")
        return real(solver, c, allow_unbounded, allow_infeasible)

    monkeypatch.setattr(lp, "_solve", flaky)
    got = lp.maximise_each(C, H, h)
    monkeypatch.setattr(lp, "_solve", real)
    want = [maximise(c, H, h).value for c in C]
    np.testing.assert_allclose([r.value for r in got], want, rtol=1e-9, atol=1e-9)
    assert calls["n"] == len(C) + 1
    with pytest.raises(SolverError):
        maximise_each(np.array([[1.0, 0.0]]), np.array([[-1.0, 0.0]]), np.array([0.0]))


def test_warm_start_order_is_the_nearest_neighbour_chain():
    """Each objective follows the remaining one closest in angle to the one before (ties to the
    lower index), from row 0: checked against the chain built by brute force."""
    rng = np.random.default_rng(7)
    C = rng.normal(size=(40, 5))
    C[17] = 3.0 * C[4]  # same direction, other length: cosine 1 with row 4
    order = lp.warm_start_order(C)
    assert sorted(order.tolist()) == list(range(40)) and order[0] == 0
    U = C / np.linalg.norm(C, axis=1)[:, None]
    left = list(range(1, 40))
    expected = [0]
    while left:
        cosines = [float(U[expected[-1]] @ U[j]) for j in left]
        expected.append(left.pop(int(np.argmax(cosines))))
    assert order.tolist() == expected
    assert abs(order.tolist().index(17) - order.tolist().index(4)) == 1


def test_warm_start_order_row_by_row_is_the_table_order(monkeypatch):
    """Past the table's size the cosines are formed one row at a time: the same chain."""
    C = np.random.default_rng(3).normal(size=(120, 6))
    whole = lp.warm_start_order(C)
    monkeypatch.setattr(lp, "_WARM_ORDER_MATRIX_ROWS", 10)
    assert lp.warm_start_order(C).tolist() == whole.tolist()


def test_maximise_each_answers_in_the_order_asked():
    """Solved along the warm-start chain, the answers still come back in the objectives' order."""
    rng = np.random.default_rng(11)
    H = rng.normal(size=(60, 4))
    h = np.ones(60)
    C = rng.normal(size=(25, 4))
    each = lp.maximise_each(C, H, h)
    one_by_one = [lp.maximise(c, H, h).value for c in C]
    np.testing.assert_allclose([r.value for r in each], one_by_one, rtol=1e-9, atol=1e-12)
