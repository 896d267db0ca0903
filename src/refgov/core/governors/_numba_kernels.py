"""Compiled governor step (optional, ``refgov[fast]``): :func:`grouped_step`, and the shared helpers.

:func:`grouped_step_exact` is the same step compiled without the bisection (exact governors use
it: less to compile on a first run); the compiled flight loops and bisecting governors call
:func:`grouped_step`.

Imported only when the numba backend is selected. The algorithm is the one documented in
:mod:`refgov.core.governors._quadratic` (same rows, same levels, same root formulas, the same
final check of the real lifted point), on the C export's static grouped layout: no cache to
refresh, a bounded cost per step. The sorted-slack-cache kernel it replaced,
:func:`~refgov.core.governors._cached_kernel.governor_step`, lives in ``_cached_kernel.py`` as its
cross-check (its names are still reachable from here). The compiled flight loops key their
on-disk cache on this file (``refgov.flight._compiled_kernels``).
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


@njit(cache=True)
def _lift_into(extended, left, right, out):
    for j in range(left.size):
        out[j] = extended[left[j]] * extended[right[j]]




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


def _grouped_step(name: str, with_bisection: bool):
    """The grouped step, compiled as ``name``: with the paper's bisection, or (``with_bisection``
    False) the exact root search only. Numba compiles every branch of a function, and the
    bisection is about a sixth of the step's compile time (measured); the exact-only variant
    (what every ``exact`` governor calls) leaves it out, as a constant branch numba prunes before
    typing. The two compile into separate cache entries and give the same bits on exact tables
    (tests/core/test_grouped_kernel.py).
    """

    def step(ints, reals, work, x, v_prev, v_nom, v_out, stats):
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
        # the last step's Z0, each group's rows with a slack bound there and its move since, and
        # whether those are valid; then the row (stored order) and group that bound the last step
        previous, o = work[o:o + size], o + size
        known, o = work[o:o + G], o + G
        drift, o = work[o:o + G], o + G  # a known row's slack is at least slack[p] - drift[g] ...
        least, o = work[o:o + G], o + G  # ... and every one's slack[p] at least least[g]
        memory, o = work[o:o + 1], o + 1
        hint = work[o:o + 2]

        if bisection and not with_bisection:
            raise ValueError("bisection tables need grouped_step, not grouped_step_exact")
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
        remembered = memory[0] != 0.0
        memory[0] = 0.0  # valid again only once every bound refers to this step's Z0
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
            # rows [start, last) are known: their slack at the last step's Z0 was at least
            # slack[p] - drift[g], and each moved by at most ||Z0_P - Z0_P(last step)|| since (unit
            # rows), so drift[g] grows by that. While a bound keeps a row's slack above reach + margin
            # it needs no evaluation (offset < -margin, level 0, no crossing before kappa); when
            # every known row's does (least[g]), the group's known rows are passed at once.
            last = start[g]
            shift = 0.0
            if remembered:
                last = int(known[g])
                shift = drift[g] + _distance(cols, c0, width, z_group, previous)
            drift[g] = shift
            lowest = np.inf
            if last > p and least[g] - shift > reach + margin:
                lowest = least[g]
                wo += (last - p) * width
                p = last
            while p < stop and not (h[p] > bound):
                if p < last and slack[p] - shift > reach + margin:
                    lowest = min(lowest, slack[p])
                    p += 1
                    wo += width
                    continue
                # four rows at a time while all four are within the radius (sorted by h) and new
                batch = 4 if p + 3 < stop and p >= last and not (h[p + 3] > bound) else 1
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
                    slack[p] += shift
                    lowest = min(lowest, slack[p])
                    if coefficient_a[p] + reach >= 0.0:
                        coefficient_b[p], coefficient_c[p] = _two_dots(w, wo, width, l_group, q_group)
                        if exact:
                            root = first_crossing_row(coefficient_a[p], coefficient_b[p],
                                                      coefficient_c[p])
                            if root < kappa:
                                kappa = max(root, 0.0)
                                reach = REACH_FACTOR * kappa * (r1 + kappa * r2)
                                binding, binding_group = p, g
                        elif with_bisection and moving:  # the bisection's rows
                            count = _activate(p, count, active, coefficient_a, coefficient_b,
                                              coefficient_c, margin)
                    p += 1
                    wo += width
                    evaluated += 1
            scanned[g] = p
            least[g] = lowest
        if not moving:
            for s in range(r):
                v_out[s] = v_out[s] + direction_extended[reference_index[s]]
            stats[0] = evaluated
            _remember(lifted0, previous, scanned, known, memory)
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
                last = int(known[g]) if remembered else start[g]
                shift = drift[g]
                lowest = least[g]
                while p < start[g + 1] and not (h[p] > bound):
                    if p < last and slack[p] - shift > reach + margin:
                        lowest = min(lowest, slack[p])  # as above: a bound keeps it from crossing
                        p += 1
                        wo += width
                        continue
                    value = _dot(w, wo, width, z_group)
                    _store_row(p, value, value - h[p], h, slack, level, coefficient_a)
                    slack[p] += shift
                    lowest = min(lowest, slack[p])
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
                least[g] = lowest
            hint[0] = binding if kappa < 1.0 else -1.0  # for the next step (a speed-up only)
            hint[1] = binding_group
        elif with_bisection:  # a constant: numba drops this branch when False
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
                        last = int(known[g]) if remembered else start[g]
                        shift = drift[g]
                        lowest = least[g]
                        while p < start[g + 1] and not (h[p] > bound):
                            if p < last and slack[p] - shift > reach + margin:
                                lowest = min(lowest, slack[p])  # passes every trial (as above)
                                p += 1
                                wo += width
                                continue
                            value = _dot(w, wo, width, z_group)
                            _store_row(p, value, value - h[p], h, slack, level, coefficient_a)
                            slack[p] += shift
                            lowest = min(lowest, slack[p])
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
                        least[g] = lowest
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
                shift = drift[g]
                if least[g] - shift > reach:  # every scanned row's bound clears the distance
                    wo += (stop - p) * width
                    p = stop
                while p < stop:
                    if slack[p] - shift <= reach:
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
        _remember(lifted0, previous, scanned, known, memory)
        return kappa, True

    step.__name__ = step.__qualname__ = name  # its own entry in numba's on-disk cache
    # No reference counting (_nrt=False): the step allocates nothing and every array it views
    # is its caller's, alive for the whole call, so the ~40 views need no incref/decref
    # (measured: ~6 % less to compile, 0.6 us less per call, the same bits)
    return njit(cache=True, _nrt=False)(step)


grouped_step = _grouped_step("grouped_step", True)
grouped_step_exact = _grouped_step("grouped_step_exact", False)


@njit(cache=True, inline="always")
def _distance(cols, c0, width, z_group, previous):
    """``||Z0_P - Z0_P(last step)||`` over a group's coordinates."""
    total = 0.0
    for q in range(width):
        total += (z_group[q] - previous[cols[c0 + q]]) ** 2
    return math.sqrt(total)


@njit(cache=True, inline="always")
def _remember(lifted0, previous, scanned, known, memory):
    """Every scanned row's slack (or its bound) now refers to this step's Z0: keep it."""
    for j in range(lifted0.size):
        previous[j] = lifted0[j]
    for g in range(scanned.size):
        known[g] = scanned[g]
    memory[0] = 1.0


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


def __getattr__(name: str):  # noqa: ANN202 - the moved kernel's names, imported on first use
    if name in ("governor_step", "SORTED_ROWS_AT_REFRESH", "_refresh", "_row_dot",
                "_row_coefficients", "_cache_row"):
        from refgov.core.governors import _cached_kernel

        return getattr(_cached_kernel, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
