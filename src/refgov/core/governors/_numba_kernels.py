"""Compiled governor step (optional, ``refgov[fast]``): the numpy path of ``_quadratic`` as loops.

Imported only when the numba backend is selected. The algorithm is the one documented in
:mod:`refgov.core.governors._quadratic` (same rows, same levels, same root formulas, same slack-cache
bound and the same final check of the real lifted point); being loops, it evaluates the
sorted rows one at a time and stops as soon as the bound rules out every remaining row, and a
failing bisection trial stops at its first violated row.

Cache arrays (owned by the caller, updated in place): ``zref`` (N,), ``order`` (m,) the rows
sorted by their slack at ``zref``, ``sorted_slack`` (m,), ``valid`` (1,) 0 or 1. ``stats`` (2,)
receives the number of rows evaluated and whether the cache was refreshed.

:func:`grouped_step` is the step the governor runs: the same answers on the C export's static
grouped layout, with no cache to refresh (a bounded cost per step); :func:`governor_step`, the
sorted-slack-cache kernel, stays as its cross-check. This module is long because both kernels
share their root, lift and row helpers here, and the compiled flight loops key their on-disk
cache on this one file.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def first_crossing_row(a: float, b: float, c: float) -> float:
    """Smallest nonnegative root of ``a + b k + c k^2`` (``a <= 0``) if it can be in [0, 1], else inf."""
    if a + max(b, 0.0) + max(c, 0.0) <= 0.0:
        return np.inf
    discriminant = b * b - 4.0 * a * c
    root_of_discriminant = math.sqrt(max(discriminant, 0.0))
    if b > 0.0:
        if discriminant >= 0.0:
            return -2.0 * a / (b + root_of_discriminant)
        return np.inf
    if c > 0.0:
        return (root_of_discriminant - b) / (2.0 * c)
    return np.inf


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
def _lift_into(extended, left, right, out):
    for j in range(left.size):
        out[j] = extended[left[j]] * extended[right[j]]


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
    evaluated = 0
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
            p = 0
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


# -- the grouped static scan (the C export's layout, float64) ----------------------------------
#
# Tables (built by refgov.core.governors._quadratic.grouped_tables): ``ints`` and ``reals`` hold a
# header of sizes and offsets, then the arrays; ``work`` is the step's scratch (no allocation per
# call). Rows are grouped by the lifted coordinates P they use, stored densely over them, and
# sorted by h_i inside a group. The reference point of every bound is Zref = 0, so a row needs
# no cache: H_i Z(k) - h_i <= ||Z_P(k)|| - h_i <= r0 + k (r1 + k r2) - h_i (unit rows,
# Cauchy-Schwarz; r0, r1, r2 the norms of Z0, B1, B2 on P), and a group's scan stops at its first
# row with h_i > r0 + k (r1 + k r2) + margin. A step evaluates each row at most once (its
# coefficients are kept in ``work``), so no step costs more than one pass over the rows plus the
# final check's passes over the rows it evaluated.

#: Header of ``ints``: number of its entries before the tables.
GROUPED_INT_HEADER = 16
#: Header of ``reals``: bisection tol, margin, membership tol, round-off slack, shrink start.
GROUPED_REAL_HEADER = 5
#: ``reach(k) = REACH_FACTOR k (r1 + k r2)`` bounds ``k |b| + k^2 |c|`` with the rounding of the
#: norms and products covered (the C export's ``REFGOV_REACH_FACTOR``).
REACH_FACTOR = 1.0 + 2.0 ** -10


@njit(cache=True, inline="always")
def _gather(cols, c0, width, lifted0, linear, quadratic, z_group, l_group, q_group):
    """A group's coordinates of ``Z0``, ``B1``, ``B2``, contiguous."""
    for q in range(width):
        j = cols[c0 + q]
        z_group[q] = lifted0[j]
        l_group[q] = linear[j]
        q_group[q] = quadratic[j]


@njit(cache=True, inline="always")
def _dot(w, wo, width, vector):
    total = 0.0
    for q in range(width):
        total += w[wo + q] * vector[q]
    return total


@njit(cache=True, inline="always")
def _dot4(w, wo, width, vector, out):
    """Four consecutive rows' ``w Z_P`` into ``out[:4]``: four independent chains, each summed
    in column order (the bits of :func:`_dot`), so their latencies overlap."""
    t0 = 0.0
    t1 = 0.0
    t2 = 0.0
    t3 = 0.0
    for q in range(width):
        value = vector[q]
        t0 += w[wo + q] * value
        t1 += w[wo + width + q] * value
        t2 += w[wo + 2 * width + q] * value
        t3 += w[wo + 3 * width + q] * value
    out[0] = t0
    out[1] = t1
    out[2] = t2
    out[3] = t3


@njit(cache=True, inline="always")
def _norm(vector, width):
    total = 0.0
    for q in range(width):
        total += vector[q] * vector[q]
    return math.sqrt(total)


@njit(cache=True)
def grouped_step(ints, reals, work, x, v_prev, v_nom, v_out, stats):
    """One governor update on the grouped static tables; returns ``(kappa, admissible)``.

    The answers of :func:`governor_step`: the same row values (summed in the same column order),
    root formula, levels, final check and shrink, and the same rows can bind, since both scans
    keep every row that a sound bound cannot rule out; only the bound that skips rows differs.
    A row's ``b, c`` are computed only when ``a + reach(k) >= 0``, ``reach(k) = (1 + 2^-10) k (r1
    + k r2) >= k |b| + k^2 |c|`` (unit rows): otherwise it stays below 0 on ``[0, k]`` with room
    to spare over round-off (its computed root would exceed ``k``; every bisection trial at
    ``k' <= k`` passes it), and ``k`` never grows; the exact search starts from the root of the
    row that bound the previous step (kappa is a minimum: the order of the rows does not change
    it, only how many need ``b, c``). A non-finite ``v_nom`` is a missing reference
    (``kappa = 0``, ``v_out = decay * v_prev``, ``admissible`` whether that is in the set); a
    non-finite ``x`` or ``v_prev`` is inadmissible (the fallback).
    """
    G, m, size, n, r, nx = ints[0], ints[1], ints[2], ints[3], ints[4], ints[5]
    bisection, max_iterations = ints[6] != 0, ints[7]
    o = GROUPED_INT_HEADER
    start, o = ints[o:o + G + 1], o + G + 1
    colptr, o = ints[o:o + G + 1], o + G + 1
    cols = ints[o:o + colptr[G]]
    o += colptr[G]
    woff, o = ints[o:o + G], o + G
    left, o = ints[o:o + size], o + size
    right, o = ints[o:o + size], o + size
    n1, n2 = ints[8], ints[9]
    columns1, o = ints[o:o + n1], o + n1
    columns2, o = ints[o:o + n2], o + n2
    state_index, o = ints[o:o + nx], o + nx
    reference_index = ints[o:o + r]
    bisection_tol, margin, tol, roundoff, shrink = (
        reals[0], reals[1], reals[2], reals[3], reals[4])
    o = GROUPED_REAL_HEADER
    decay, o = reals[o:o + r], o + r
    h, o = reals[o:o + m], o + m
    w = reals[o:]
    # scratch: a, b, c, level, slack per row; Z0, B1, B2, Z; [z, 1], [d, 0], point; per group
    # r0, r1, r2 and how far it was scanned; one group's coordinates; the bisection's rows;
    # four rows' values
    coefficient_a = work[0:m]
    coefficient_b = work[m:2 * m]
    coefficient_c = work[2 * m:3 * m]
    level = work[3 * m:4 * m]
    slack = work[4 * m:5 * m]
    active = work[5 * m:6 * m]
    o = 6 * m
    lifted0, o = work[o:o + size], o + size
    linear, o = work[o:o + size], o + size
    quadratic, o = work[o:o + size], o + size
    lifted, o = work[o:o + size], o + size
    extended, o = work[o:o + n + 1], o + n + 1
    direction_extended, o = work[o:o + n + 1], o + n + 1
    point, o = work[o:o + n + 1], o + n + 1
    radius0, o = work[o:o + G], o + G
    radius1, o = work[o:o + G], o + G
    radius2, o = work[o:o + G], o + G
    scanned = work[o:o + G]  # rows [start, scanned) were evaluated (stored as floats)
    o += G
    z_group, o = work[o:o + size], o + size
    l_group, o = work[o:o + size], o + size
    q_group, o = work[o:o + size], o + size
    values, o = work[o:o + 4], o + 4
    hint = work[o:o + 2]  # the row (stored order) and group that bound the last exact step

    finite = True
    missing = False
    for s in range(nx):
        if not math.isfinite(x[s]):
            finite = False
        extended[state_index[s]] = x[s]
        direction_extended[state_index[s]] = 0.0
    for s in range(r):
        if not math.isfinite(v_prev[s]):
            finite = False
        if not math.isfinite(v_nom[s]):
            missing = True
    moving = False
    for s in range(r):
        v_base = decay[s] * v_prev[s]
        v_out[s] = v_base
        d = 0.0 if missing else v_nom[s] - v_base
        extended[reference_index[s]] = v_base
        direction_extended[reference_index[s]] = d
        if d != 0.0:
            moving = True
    stats[1] = 0
    if not finite:
        stats[0] = 0
        return 0.0, False
    extended[n] = 1.0
    direction_extended[n] = 0.0
    # Z(k) = Z0 + k B1 + k^2 B2
    _lift_into(extended, left, right, lifted0)
    for j in range(size):
        linear[j] = 0.0
        quadratic[j] = 0.0
    for j in columns1:
        linear[j] = (extended[left[j]] * direction_extended[right[j]]
                     + direction_extended[left[j]] * extended[right[j]])
    for j in columns2:
        quadratic[j] = direction_extended[left[j]] * direction_extended[right[j]]

    exact = moving and not bisection
    kappa = 1.0
    evaluated = 0
    count = 0
    binding = -1
    binding_group = 0
    if exact and hint[0] >= 0.0:
        # the row that bound the last step first: its root bounds kappa from above (kappa is the
        # minimum over all rows, in any order), so the scans below compute b, c for fewer rows
        binding, g = int(hint[0]), int(hint[1])
        binding_group = g
        c0 = colptr[g]
        width = colptr[g + 1] - c0
        _gather(cols, c0, width, lifted0, linear, quadratic, z_group, l_group, q_group)
        wo = woff[g] + (binding - start[g]) * width
        offset = _dot(w, wo, width, z_group) - h[binding]
        a = offset - max(offset, 0.0)
        b, c = _two_dots(w, wo, width, l_group, q_group)
        root = first_crossing_row(a, b, c)
        if root < kappa:
            kappa = max(root, 0.0)
    # kappa = 0: every row within its group's radius must hold; the same pass starts the search
    for g in range(G):
        c0 = colptr[g]
        width = colptr[g + 1] - c0
        _gather(cols, c0, width, lifted0, linear, quadratic, z_group, l_group, q_group)
        r0 = _norm(z_group, width)
        r1 = _norm(l_group, width) if moving else 0.0
        r2 = _norm(q_group, width) if moving else 0.0
        radius0[g], radius1[g], radius2[g] = r0, r1, r2
        reach = REACH_FACTOR * kappa * (r1 + kappa * r2)
        bound = r0 + margin
        p = start[g]
        wo = woff[g]
        stop = start[g + 1]
        while p < stop and not (h[p] > bound):
            # four rows at a time while all four are within the radius (sorted by h)
            batch = 4 if p + 3 < stop and not (h[p + 3] > bound) else 1
            if batch == 4:
                _dot4(w, wo, width, z_group, values)
            else:
                values[0] = _dot(w, wo, width, z_group)
            for b in range(batch):
                value = values[b]
                offset = value - h[p]
                if offset > tol:
                    stats[0] = evaluated + 1
                    return 0.0, False
                _store_row(p, value, offset, h, slack, level, coefficient_a)
                if coefficient_a[p] + reach >= 0.0:
                    coefficient_b[p], coefficient_c[p] = _two_dots(w, wo, width, l_group, q_group)
                    if exact:
                        root = first_crossing_row(coefficient_a[p], coefficient_b[p],
                                                  coefficient_c[p])
                        if root < kappa:
                            kappa = max(root, 0.0)
                            reach = REACH_FACTOR * kappa * (r1 + kappa * r2)
                            binding, binding_group = p, g
                    elif moving:
                        count = _activate(p, count, active, coefficient_a, coefficient_b,
                                          coefficient_c, margin)
                p += 1
                wo += width
                evaluated += 1
        scanned[g] = p
    if not moving:
        for s in range(r):
            v_out[s] = v_out[s] + direction_extended[reference_index[s]]
        stats[0] = evaluated
        return (0.0 if missing else 1.0), True

    if exact:
        # grow each group while an unseen row could still cross before kappa
        for g in range(G):
            r0, r1, r2 = radius0[g], radius1[g], radius2[g]
            p = int(scanned[g])
            bound = r0 + kappa * (r1 + kappa * r2) + margin
            if (r1 == 0.0 and r2 == 0.0) or p >= start[g + 1] or h[p] > bound:
                continue
            c0 = colptr[g]
            width = colptr[g + 1] - c0
            wo = woff[g] + (p - start[g]) * width
            reach = REACH_FACTOR * kappa * (r1 + kappa * r2)
            _gather(cols, c0, width, lifted0, linear, quadratic, z_group, l_group, q_group)
            while p < start[g + 1] and not (h[p] > bound):
                value = _dot(w, wo, width, z_group)
                _store_row(p, value, value - h[p], h, slack, level, coefficient_a)
                if coefficient_a[p] + reach >= 0.0:
                    coefficient_b[p], coefficient_c[p] = _two_dots(w, wo, width, l_group, q_group)
                    root = first_crossing_row(coefficient_a[p], coefficient_b[p],
                                              coefficient_c[p])
                    if root < kappa:
                        kappa = max(root, 0.0)
                        reach = REACH_FACTOR * kappa * (r1 + kappa * r2)
                        bound = r0 + kappa * (r1 + kappa * r2) + margin
                        binding, binding_group = p, g
                p += 1
                wo += width
                evaluated += 1
            scanned[g] = p
        hint[0] = binding if kappa < 1.0 else -1.0  # for the next step (a speed-up only)
        hint[1] = binding_group
    else:
        # the paper's bisection: a trial at k tests the rows' quadratics (the lifted point Z(k)).
        # Only rows that can reach 0 on [0, 1] take part (``active``): a + b k + c k^2 <= a + b+
        # + c+ there, so a row with a + b+ + c+ < -margin passes every trial. A trial fails at
        # its first row above 0: the rows evaluated so far first (the one that failed last
        # before them); only a trial they pass evaluates the rows the bound at k cannot rule out.
        low = 0.0
        high = 1.0
        k = 1.0
        iteration = -1
        failed = -1
        while True:
            passes = True
            if failed >= 0 and (coefficient_a[failed] + k * (coefficient_b[failed]
                                                             + k * coefficient_c[failed]) > 0.0):
                passes = False
            else:
                for q in range(count):
                    p = int(active[q])
                    if coefficient_a[p] + k * (coefficient_b[p] + k * coefficient_c[p]) > 0.0:
                        passes = False
                        failed = p
                        break
            g = 0
            while passes and g < G:
                r0, r1, r2 = radius0[g], radius1[g], radius2[g]
                bound = r0 + k * (r1 + k * r2) + margin
                p = int(scanned[g])
                if p < start[g + 1] and not (h[p] > bound):
                    c0 = colptr[g]
                    width = colptr[g + 1] - c0
                    wo = woff[g] + (p - start[g]) * width
                    reach = REACH_FACTOR * (r1 + r2)  # every trial is at k <= 1
                    _gather(cols, c0, width, lifted0, linear, quadratic, z_group, l_group,
                            q_group)
                    while p < start[g + 1] and not (h[p] > bound):
                        value = _dot(w, wo, width, z_group)
                        _store_row(p, value, value - h[p], h, slack, level, coefficient_a)
                        evaluated += 1
                        if coefficient_a[p] + reach >= 0.0:
                            coefficient_b[p], coefficient_c[p] = _two_dots(
                                w, wo, width, l_group, q_group)
                            count = _activate(p, count, active, coefficient_a, coefficient_b,
                                              coefficient_c, margin)
                            if coefficient_a[p] + k * (coefficient_b[p]
                                                       + k * coefficient_c[p]) > 0.0:
                                passes = False
                                failed = p
                        p += 1
                        wo += width
                        if not passes:
                            break
                    scanned[g] = p
                g += 1
            if iteration == -1:
                if passes:
                    low = 1.0
                    break
            elif passes:
                low = k
            else:
                high = k
            iteration += 1
            if iteration >= max_iterations or high - low <= bisection_tol:
                break
            k = 0.5 * (low + high)
        kappa = low

    # check the real lifted point; shrink on round-off. A row evaluated at kappa = 0 holds if its
    # slack there exceeds the distance its coordinates moved (+ margin); a row never evaluated
    # holds if h_i exceeds ||Z_P|| (+ margin): both by Cauchy-Schwarz on unit rows.
    for j in range(n + 1):
        point[j] = extended[j]
    factor = shrink
    while kappa > 0.0:
        for s in range(r):
            i = reference_index[s]
            if kappa == 1.0:
                value = extended[i] + direction_extended[i]
            else:
                value = extended[i] + kappa * direction_extended[i]
            v_out[s] = value
            point[i] = value
        _lift_into(point, left, right, lifted)
        inside = True
        for g in range(G):
            if radius1[g] == 0.0 and radius2[g] == 0.0 and int(scanned[g]) == start[g]:
                continue  # nothing moved and nothing was close at kappa = 0
            c0 = colptr[g]
            width = colptr[g + 1] - c0
            moved = 0.0
            for q in range(width):
                j = cols[c0 + q]
                z_group[q] = lifted[j]
                l_group[q] = lifted0[j]
                moved += (lifted[j] - lifted0[j]) ** 2
            reach = math.sqrt(moved) + margin
            wo = woff[g]
            p = start[g]
            stop = int(scanned[g])
            while p < stop:
                if slack[p] <= reach:
                    allowance = min(level[p] + roundoff, tol)
                    if _dot(w, wo, width, z_group) - h[p] - allowance > 0.0:
                        inside = False
                        break
                p += 1
                wo += width
            if not inside:
                break
            bound = _norm(z_group, width) + margin
            while p < start[g + 1] and not (h[p] > bound):
                offset = _dot(w, wo, width, l_group) - h[p]
                allowance = min(max(offset, 0.0) + roundoff, tol)
                if _dot(w, wo, width, z_group) - h[p] - allowance > 0.0:
                    inside = False
                    break
                p += 1
                wo += width
            if not inside:
                break
        if inside:
            break
        kappa = kappa * (1.0 - factor) if factor < 0.5 else 0.0
        factor *= 2.0
    if kappa <= 0.0:
        kappa = 0.0
        for s in range(r):
            v_out[s] = extended[reference_index[s]]
    stats[0] = evaluated
    return kappa, True


@njit(cache=True, inline="always")
def _store_row(p, value, offset, h, slack, level, coefficient_a):
    """Row ``p``'s slack at kappa = 0, its level and ``a = offset - level``."""
    slack[p] = h[p] - value
    level[p] = max(offset, 0.0)
    coefficient_a[p] = offset - level[p]


@njit(cache=True, inline="always")
def _two_dots(w, wo, width, l_group, q_group):
    """``b = w B1_P``, ``c = w B2_P`` of row ``p``, summed in column order (the sparse row's
    order; the zeros of B1, B2 add exact zeros), as two independent chains."""
    b = 0.0
    c = 0.0
    for q in range(width):
        weight = w[wo + q]
        b += weight * l_group[q]
        c += weight * q_group[q]
    return b, c


@njit(cache=True, inline="always")
def _activate(p, count, active, coefficient_a, coefficient_b, coefficient_c, margin):
    """Append row ``p`` to the bisection's rows when it can reach 0 on [0, 1]."""
    if coefficient_a[p] + max(coefficient_b[p], 0.0) + max(coefficient_c[p], 0.0) >= -margin:
        active[count] = p
        return count + 1
    return count
