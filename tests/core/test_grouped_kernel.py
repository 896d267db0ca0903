"""The grouped static scan (the governor's compiled step) against the sorted-slack-cache kernel.

Both kernels evaluate each row in the same column order and keep every row a sound bound cannot
rule out, so they must agree bit for bit: kappa, the reference and the admissible flag.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba")

from refgov.core.governors import _numba_kernels as kernels  # noqa: E402
from refgov.core.governors._quadratic import row_groups  # noqa: E402


def _cases(governor, count: int, seed: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:  # noqa: ANN001
    """States near the origin, references pushed hard (mostly binding), a few far out."""
    rng = np.random.default_rng(seed)
    nx, r = governor.state_index.size, governor.reference_index.size
    cases = []
    for k in range(count):
        spread = 0.05 if k % 5 else 0.6  # every fifth state far out: inadmissible ones too
        cases.append((rng.normal(0.0, spread, nx), rng.normal(0.0, 0.5, r),
                      rng.normal(0.0, 3.0, r)))
    return cases


def _cached_step(governor, case):  # noqa: ANN001, ANN202
    arrays, cache, settings, stats = governor.kernel_arguments()
    v = np.empty(governor.reference_index.size)
    kappa, admissible = kernels.governor_step(*arrays[:11], *case, *cache, *settings, v, stats)
    return v, kappa, admissible


@pytest.mark.parametrize("method", ["exact", "bisection"])
def test_grouped_step_gives_the_cached_kernels_answers_bit_for_bit(default_design, method: str) -> None:  # noqa: ANN001
    """400 random cases on the quadrotor's 1479 rows, consecutive so the hint of the previous
    binding row is exercised: every kappa, reference and flag identical (no tolerance)."""
    governor = default_design.reference_governor(method, "numba")
    outcomes = set()
    for case in _cases(governor, 400, seed=3):
        v_new, kappa_new, admissible_new = governor.step_trusted(*case)
        v_old, kappa_old, admissible_old = _cached_step(governor, case)
        assert (kappa_new, admissible_new) == (kappa_old, admissible_old)
        assert np.array_equal(v_new, v_old)
        outcomes.add((admissible_new, 0.0 < kappa_new < 1.0))
    assert {(True, True), (False, False)} <= outcomes  # binding and inadmissible cases both seen


def test_the_hint_changes_no_answer(default_design) -> None:  # noqa: ANN001
    """The row tried first (the previous step's binding row) is a speed-up only: any hint, or
    none, gives the same bits."""
    governor = default_design.reference_governor("exact", "numba")
    work = governor._grouped[2]
    rng = np.random.default_rng(5)
    starts = np.cumsum([0] + [len(rows) for _, rows in row_groups(governor.H, governor.h)])
    for case in _cases(governor, 60, seed=9):
        governor.reset_cache()
        reference = governor.step_trusted(*case)
        g = int(rng.integers(len(starts) - 1))
        work[-2], work[-1] = float(rng.integers(starts[g], starts[g + 1])), float(g)
        hinted = governor.step_trusted(*case)
        assert hinted[1:] == reference[1:] and np.array_equal(hinted[0], reference[0])


def test_non_finite_state_is_the_inadmissible_fallback(default_design) -> None:  # noqa: ANN001
    governor = default_design.reference_governor("exact", "numba")
    v_prev = np.array([0.4, -0.2])
    for bad in (np.nan, np.inf):
        x = np.zeros(6)
        x[2] = bad
        v, kappa, admissible = governor.step_trusted(x, v_prev, np.array([1.0, 1.0]))
        assert (kappa, admissible) == (0.0, False)
        np.testing.assert_array_equal(v, governor.decay * v_prev)


def test_row_groups_partition_the_rows_by_their_columns(default_design) -> None:  # noqa: ANN001
    """Every row once; a group's columns hold each of its rows' nonzeros; h ascending inside."""
    H, h = default_design.Z.H, default_design.Z.h
    groups = row_groups(H, h)
    rows = [i for _, members in groups for i in members]
    assert sorted(rows) == list(range(H.shape[0]))
    for columns, members in groups:
        outside = np.setdiff1d(np.arange(H.shape[1]), columns)
        assert not np.any(H[np.ix_(members, outside)])
        assert np.all(np.diff(h[members]) >= 0.0)


@pytest.mark.parametrize("method", ["exact", "bisection"])
def test_remembered_slack_bounds_skip_rows_and_change_no_answer(default_design, method: str) -> None:  # noqa: ANN001
    """A slow random walk (consecutive states close, as in flight): the same bits as the cached
    kernel and as a step with its memory reset, on every step; the exact step that remembers the
    last step's slack bounds evaluates fewer than half the rows of one without."""
    governor = default_design.reference_governor(method, "numba")
    fresh = default_design.reference_governor(method, "numba")
    rng = np.random.default_rng(21)
    x, v_prev, v_nom = np.zeros(6), np.array([0.5, -0.5]), np.array([4.0, 3.0])
    remembered, reset = [], []
    for _ in range(150):
        x = x + rng.normal(0.0, 2e-3, 6)
        v_nom = v_nom + rng.normal(0.0, 1e-2, 2)
        v, kappa, admissible = governor.step_trusted(x, v_prev, v_nom)
        remembered.append(int(governor._kernel_stats[0]))
        fresh.reset_cache()
        assert fresh.step_trusted(x, v_prev, v_nom)[1:] == (kappa, admissible)
        reset.append(int(fresh._kernel_stats[0]))
        v_old, kappa_old, admissible_old = _cached_step(governor, (x, v_prev, v_nom))
        assert (kappa, admissible) == (kappa_old, admissible_old) and np.array_equal(v, v_old)
        v_prev = v
    assert 0.0 < kappa < 1.0  # the walk binds
    if method == "exact":  # the bisection's rows are bounded for every trial up to k = 1: few skip
        assert np.mean(remembered[1:]) < 0.5 * np.mean(reset[1:])


@pytest.mark.parametrize("method", ["exact", "bisection"])
def test_more_patterns_than_groups_merge_and_keep_the_bits(method: str) -> None:
    """300 random sparse rows (about 300 sparsity patterns, more than MAX_ROW_GROUPS): the
    patterns beyond the limit share one dense group whose zeros add exact zeros, so the answers
    are still the cached kernel's bit for bit."""
    from refgov.core.governors._quadratic import MAX_ROW_GROUPS
    from refgov.core.governors.polynomial import PolynomialReferenceGovernor
    from refgov.core.lifting import monomial_basis

    rng = np.random.default_rng(4)
    basis = monomial_basis(8, 2)
    rows = rng.normal(size=(300, basis.size)) * (rng.random((300, basis.size)) < 0.3)
    z0 = 0.1 * rng.normal(size=8)
    bounds = rows @ basis.lift(z0) + rng.uniform(0.05, 1.0, size=300)
    governor = PolynomialReferenceGovernor(rows, bounds, basis, [3, 7], 0.98, kappa_method=method,
                                           backend="numba")
    assert len(row_groups(governor.H, governor.h)) == MAX_ROW_GROUPS
    x0, v_prev = np.delete(z0, [3, 7]), z0[[3, 7]]
    binding = 0
    for _ in range(200):
        x = x0 + rng.normal(0.0, 1e-4, 6)  # near the interior point: mostly admissible, binding
        v_nom = v_prev + rng.normal(0.0, 1.0, 2)
        v, kappa, admissible = governor.step_trusted(x, v_prev, v_nom)
        v_old, kappa_old, admissible_old = _cached_step(governor, (x, v_prev, v_nom))
        assert (kappa, admissible) == (kappa_old, admissible_old) and np.array_equal(v, v_old)
        binding += 0.0 < kappa < 1.0
        v_prev = v if admissible else v_prev
    assert binding >= 100


def test_the_exact_only_variant_is_the_full_step_on_exact_tables(default_design) -> None:  # noqa: ANN001
    """An exact governor runs grouped_step_exact (compiled without the bisection), a bisecting
    one grouped_step; on exact tables the two give the same bits, memory included, and the
    exact-only variant refuses bisection tables instead of answering for them."""
    exact = default_design.reference_governor("exact", "numba")
    bisecting = default_design.reference_governor("bisection", "numba")
    assert exact._kernel is kernels.grouped_step_exact
    assert bisecting._kernel is kernels.grouped_step
    ints, reals, work = exact._grouped
    twin = work.copy()
    stats = np.zeros(2, dtype=np.int64)
    for case in _cases(exact, 200, seed=17):  # consecutive: both remember the same last step
        v_exact, v_full = np.empty(2), np.empty(2)
        answer = kernels.grouped_step_exact(ints, reals, work, *case, v_exact, stats)
        assert kernels.grouped_step(ints, reals, twin, *case, v_full, stats) == answer
        assert np.array_equal(v_exact, v_full) and np.array_equal(work, twin)
    with pytest.raises(ValueError, match="bisection"):
        kernels.grouped_step_exact(*bisecting._grouped, *case, np.empty(2), stats)
