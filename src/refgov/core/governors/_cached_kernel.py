"""The sorted-slack-cache governor step (numba), kept as the cross-check of ``grouped_step``.

Cache arrays (owned by the caller, updated in place): ``zref`` (N,), ``order`` (m,) the rows
sorted by their slack at ``zref``, ``sorted_slack`` (m,), ``valid`` (1,) 0 or 1. ``stats`` (2,)
receives the number of rows evaluated and whether the cache was refreshed. Being loops, it
evaluates the sorted rows one at a time and stops as soon as the bound rules out every remaining
row, and a failing bisection trial stops at its first violated row.
:func:`refgov.core.governors._numba_kernels.grouped_step` gives the same answers bit for bit
(``tests/core/test_grouped_kernel.py``) without a cache to refresh, and is the step the governor
runs; the calling convention of this one is in
:meth:`refgov.core.governors.polynomial.PolynomialReferenceGovernor.kernel_arguments`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from refgov.core.governors._numba_kernels import _lift_into, first_crossing_row

#: Rows a refresh puts in exact order of their slack; the others follow, labelled with a lower
#: bound of their slacks (a full sort of the quadrotor's 1479 rows cost more than the rest of a
#: refresh, and a step rarely looks past the first hundred or so).
SORTED_ROWS_AT_REFRESH = 256


@njit(cache=True)
def _refresh(indptr, indices, data, h, lifted, zref, order, sorted_slack, valid):
    """Make ``lifted`` the reference point: every row's slack, the rows ordered by it.

    The :data:`SORTED_ROWS_AT_REFRESH` - 1 rows of smallest slack come first in exact order;
    every other row follows, in index order, with ``sorted_slack`` set to ``tau``, the
    :data:`SORTED_ROWS_AT_REFRESH`-th smallest slack. Why this is as good as a full sort for the
    step: every use of the cache scans a prefix ``sorted_slack[p] <= bound`` and relies on two
    properties only, (i) ``sorted_slack`` is non-decreasing, so the scan may stop at the first
    entry above ``bound``, and (ii) ``sorted_slack[p]`` is at most the true slack of row
    ``order[p]``, so every row whose true slack is at most ``bound`` lies in the prefix (the rows
    left out are exactly those the slack bound proves inactive). Both hold: the head slacks are
    exact, sorted and below ``tau``, and the tail rows have slacks ``>= tau``. A prefix that
    reaches ``tau`` evaluates the whole tail, which is only more work.
    """
    m = h.size
    slack = np.empty(m)
    for i in range(m):
        slack[i] = h[i] - _row_dot(indptr, indices, data, i, lifted)
    if m <= SORTED_ROWS_AT_REFRESH:
        order[:] = np.argsort(slack)
        for p in range(m):
            sorted_slack[p] = slack[order[p]]
    else:
        tau = np.partition(slack, SORTED_ROWS_AT_REFRESH - 1)[SORTED_ROWS_AT_REFRESH - 1]
        head = np.empty(SORTED_ROWS_AT_REFRESH, dtype=np.int64)
        count = 0
        for i in range(m):
            if slack[i] < tau:
                head[count] = i
                count += 1
        head_slack = np.empty(count)
        for p in range(count):
            head_slack[p] = slack[head[p]]
        head_order = np.argsort(head_slack)
        for p in range(count):
            order[p] = head[head_order[p]]
            sorted_slack[p] = head_slack[head_order[p]]
        p = count
        for i in range(m):
            if slack[i] >= tau:
                order[p] = i
                sorted_slack[p] = tau
                p += 1
    zref[:] = lifted
    valid[0] = 1


@njit(cache=True)
def _row_dot(indptr, indices, data, i, vector):
    """``H_i vector`` on the sparse row i."""
    total = 0.0
    for q in range(indptr[i], indptr[i + 1]):
        total += data[q] * vector[indices[q]]
    return total


@njit(cache=True)
def _row_coefficients(indptr, indices, data, h, i, lifted0, linear, quadratic):
    """``(H_i Z0 - h_i, H_i B1, H_i B2)`` in one pass over the sparse row i."""
    a = 0.0
    b = 0.0
    c = 0.0
    for q in range(indptr[i], indptr[i + 1]):
        j = indices[q]
        a += data[q] * lifted0[j]
        b += data[q] * linear[j]
        c += data[q] * quadratic[j]
    return a - h[i], b, c


@njit(cache=True)
def _cache_row(indptr, indices, data, h, i, slot, lifted0, linear, quadratic,
               level, coefficient_a, coefficient_b, coefficient_c):
    """Store row ``i``'s quadratic in kappa at ``slot``, relative to its level at kappa = 0."""
    offset, b, c = _row_coefficients(indptr, indices, data, h, i, lifted0, linear, quadratic)
    level[slot] = max(offset, 0.0)
    coefficient_a[slot] = offset - level[slot]
    coefficient_b[slot] = b
    coefficient_c[slot] = c


@njit(cache=True)
def governor_step(
    indptr,
    indices,
    data,
    h,
    left,
    right,
    columns1,
    columns2,
    state_index,
    reference_index,
    decay,
    x,
    v_prev,
    v_nom,
    zref,
    order,
    sorted_slack,
    valid,
    bisection,
    bisection_tol,
    max_bisection_iterations,
    refresh_rows,
    refresh_factor,
    margin,
    membership_tol,
    roundoff_slack,
    shrink_start,
    v_out,
    stats,
):
    """One governor update on a degree <= 2 lift; returns ``(kappa, admissible)``, v in v_out.

    A non-finite ``v_nom`` is a missing reference: ``kappa = 0`` and ``v_out = decay * v_prev``,
    ``admissible`` whether that fallback is in the set.
    """
    m = h.size
    size = left.size
    n = state_index.size + reference_index.size
    r = reference_index.size
    extended = np.empty(n + 1)
    direction_extended = np.zeros(n + 1)
    v_base = np.empty(r)
    direction = np.empty(r)
    for s in range(state_index.size):
        extended[state_index[s]] = x[s]
    # a missing (non-finite) nominal reference: kappa = 0, the fallback (docs/design.md section 4)
    missing = False
    for s in range(r):
        if not math.isfinite(v_nom[s]):
            missing = True
    moving = False
    for s in range(r):
        v_base[s] = decay[s] * v_prev[s]
        direction[s] = 0.0 if missing else v_nom[s] - v_base[s]
        extended[reference_index[s]] = v_base[s]
        direction_extended[reference_index[s]] = direction[s]
        if direction[s] != 0.0:
            moving = True
    extended[n] = 1.0
    # Z(k) = Z0 + k B1 + k^2 B2
    lifted0 = np.empty(size)
    linear = np.zeros(size)
    quadratic = np.zeros(size)
    _lift_into(extended, left, right, lifted0)
    for j in columns1:
        linear[j] = (
            extended[left[j]] * direction_extended[right[j]]
            + direction_extended[left[j]] * extended[right[j]]
        )
    for j in columns2:
        quadratic[j] = direction_extended[left[j]] * direction_extended[right[j]]
    refreshed = 0
    if valid[0] == 0:
        _refresh(indptr, indices, data, h, lifted0, zref, order, sorted_slack, valid)
        refreshed = 1
    distance = 0.0
    for j in range(size):
        distance += (lifted0[j] - zref[j]) ** 2
    distance = math.sqrt(distance)
    reach1 = 0.0
    reach2 = 0.0
    if moving:
        for j in columns1:
            reach1 += linear[j] * linear[j]
        for j in columns2:
            reach2 += quadratic[j] * quadratic[j]
        reach1 = math.sqrt(reach1)
        reach2 = math.sqrt(reach2)
    base = distance + margin
    # coefficients of the sorted rows, evaluated lazily: a = offset - level, b, c
    coefficient_a = np.empty(m)
    coefficient_b = np.empty(m)
    coefficient_c = np.empty(m)
    level = np.empty(m)
    evaluated = np.int64(0)  # not the literal 0: one specialisation of _cache_row
    # admissibility at k = 0: every row the cache cannot rule out there
    while evaluated < m and sorted_slack[evaluated] <= base:
        i = order[evaluated]
        offset, b, c = _row_coefficients(
            indptr, indices, data, h, i, lifted0, linear, quadratic
        )
        if offset > membership_tol:
            for s in range(r):
                v_out[s] = v_base[s]
            stats[0] = evaluated + 1
            stats[1] = refreshed
            return 0.0, False
        level[evaluated] = max(offset, 0.0)
        coefficient_a[evaluated] = offset - level[evaluated]
        coefficient_b[evaluated] = b
        coefficient_c[evaluated] = c
        evaluated += 1
    if not moving:
        for s in range(r):
            v_out[s] = v_base[s] + direction[s]
        stats[0] = evaluated
        stats[1] = refreshed
        return (0.0 if missing else 1.0), True

    if not bisection:
        kappa = 1.0
        for p in range(evaluated):
            root = first_crossing_row(
                coefficient_a[p], coefficient_b[p], coefficient_c[p]
            )
            if root < kappa:
                kappa = max(root, 0.0)
        # grow while an unseen row could still cross before kappa
        while evaluated < m and sorted_slack[evaluated] <= base + kappa * (
            reach1 + kappa * reach2
        ):
            _cache_row(indptr, indices, data, h, order[evaluated], evaluated, lifted0, linear,
                       quadratic, level, coefficient_a, coefficient_b, coefficient_c)
            root = first_crossing_row(
                coefficient_a[evaluated],
                coefficient_b[evaluated],
                coefficient_c[evaluated],
            )
            if root < kappa:
                kappa = max(root, 0.0)
            evaluated += 1
    else:
        # the paper's bisection: a trial at k tests the rows' quadratics (the lifted point Z(k))
        low = 0.0
        high = 1.0
        k = 1.0
        iteration = -1
        while True:
            bound = base + k * (reach1 + k * reach2)
            passes = True
            p = np.int64(0)
            while p < m and sorted_slack[p] <= bound:
                if p == evaluated:
                    _cache_row(indptr, indices, data, h, order[p], p, lifted0, linear,
                               quadratic, level, coefficient_a, coefficient_b, coefficient_c)
                    evaluated += 1
                if (
                    coefficient_a[p] + k * (coefficient_b[p] + k * coefficient_c[p])
                    > 0.0
                ):
                    passes = False
                    break
                p += 1
            if iteration == -1:
                if passes:
                    low = 1.0
                    break
            elif passes:
                low = k
            else:
                high = k
            iteration += 1
            if iteration >= max_bisection_iterations or high - low <= bisection_tol:
                break
            k = 0.5 * (low + high)
        kappa = low

    # check the real lifted point on the rows not ruled out for [0, kappa]; shrink on round-off
    point = extended.copy()
    lifted = np.empty(size)
    shrink = shrink_start
    while kappa > 0.0:
        for s in range(r):
            if kappa == 1.0:
                v_out[s] = v_base[s] + direction[s]
            else:
                v_out[s] = v_base[s] + kappa * direction[s]
            point[reference_index[s]] = v_out[s]
        _lift_into(point, left, right, lifted)
        bound = base + kappa * (reach1 + kappa * reach2)
        inside = True
        p = 0
        while p < evaluated and sorted_slack[p] <= bound:
            i = order[p]
            allowance = min(level[p] + roundoff_slack, membership_tol)
            if _row_dot(indptr, indices, data, i, lifted) - h[i] - allowance > 0.0:
                inside = False
                break
            p += 1
        if inside:
            break
        kappa = kappa * (1.0 - shrink) if shrink < 0.5 else 0.0
        shrink *= 2.0
    if kappa <= 0.0:
        kappa = 0.0
        for s in range(r):
            v_out[s] = v_base[s]
    stats[0] = evaluated
    if evaluated > refresh_rows:
        # would a fresh reference point need far fewer rows? (estimated with today's slacks)
        fresh = 0
        reach = margin + kappa * (reach1 + kappa * reach2)
        while fresh < m and sorted_slack[fresh] <= reach:
            fresh += 1
        if evaluated > refresh_factor * fresh:
            _refresh(
                indptr, indices, data, h, lifted0, zref, order, sorted_slack, valid
            )
            refreshed = 1
    stats[1] = refreshed
    return kappa, True
