"""The compiled governor's slack-cache refresh: a partial order that keeps every prefix scan sound."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba")

from refgov.core.governors import _numba_kernels as kernels  # noqa: E402


def _refreshed(governor, lifted: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # noqa: ANN001
    arrays, cache, _, _ = governor.kernel_arguments()
    indptr, indices, data, h = arrays[:4]
    zref, order, sorted_slack, valid = (c.copy() for c in cache)
    kernels._refresh(indptr, indices, data, h, lifted, zref, order, sorted_slack, valid)
    assert valid[0] == 1 and np.array_equal(zref, lifted)
    slack = h - governor.H @ lifted  # every row's slack, by brute force
    return order, sorted_slack, slack


def test_refresh_orders_the_smallest_slacks_and_bounds_the_rest(default_design) -> None:  # noqa: ANN001
    """On the quadrotor's 1479 rows at random lifted points: (i) the order is a permutation,
    (ii) ``sorted_slack`` is non-decreasing, (iii) each entry is at most its row's true slack
    (rtol 1e-12 of the products' round-off), (iv) the head is the exact sorted smallest slacks."""
    governor = default_design.reference_governor("exact", "numba")
    rng = np.random.default_rng(8)
    head = kernels.SORTED_ROWS_AT_REFRESH - 1
    m = governor.h.size
    assert m > kernels.SORTED_ROWS_AT_REFRESH
    for _ in range(20):
        z = rng.normal(0.0, 0.3, governor.basis.n_vars)
        lifted = governor.basis.lift(z)
        order, sorted_slack, slack = _refreshed(governor, lifted)
        assert np.array_equal(np.sort(order), np.arange(m))
        assert np.all(np.diff(sorted_slack) >= 0.0)
        assert np.all(sorted_slack <= slack[order] + 1e-12 * (1.0 + np.abs(slack[order])))
        smallest = np.sort(slack)[:head]
        np.testing.assert_allclose(sorted_slack[:head], smallest, rtol=1e-12, atol=1e-12)
        # every row whose true slack is at most a bound lies in the prefix that bound selects
        for bound in np.quantile(slack, [0.01, 0.1, 0.5]):
            prefix = set(order[: np.searchsorted(sorted_slack, bound, side="right")].tolist())
            assert set(np.flatnonzero(slack <= bound - 1e-12).tolist()) <= prefix


def test_steps_with_a_fresh_cache_and_a_warm_one_agree(default_design) -> None:  # noqa: ANN001
    """The cache is a speed-up only: a governor stepping with its cache warm gives the kappa of a
    governor whose cache is refreshed before every step (to round-off, 1e-12)."""
    from refgov.jobs.runs import run_scenario

    params = default_design.params
    result = run_scenario("paper-c", params, design=default_design, with_ungoverned=False).result
    warm = default_design.reference_governor("exact", "numba")
    cold = default_design.reference_governor("exact", "numba")
    for k in range(1, result.samples, 7):
        case = (result.s[k, 2:8].copy(), result.v[k - 1].copy(), result.v_nom[k].copy())
        cold.reset_cache()
        (v_w, k_w, a_w), (v_c, k_c, a_c) = warm.step_trusted(*case), cold.step_trusted(*case)
        assert a_w == a_c
        assert k_w == pytest.approx(k_c, abs=1e-12)
        np.testing.assert_allclose(v_w, v_c, rtol=0.0, atol=1e-12)
