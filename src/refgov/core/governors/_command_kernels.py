"""The command governor's branch and bound compiled (optional, ``refgov[fast]``).

Imported only when the numba backend is selected. The algorithm is
:func:`refgov.core.governors.command.branch_and_bound_numpy` written as loops (same bounds, same
order of pruning, incumbent updates, row dropping, truncation and splitting); a box is declared
empty at its first row with a positive lower bound. ``tests/core/test_command_governor.py``
checks that both give answers of the same distance (within the tolerance) on random problems.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from refgov.core.governors.command import squared_distance_bound as _squared_distance_bound_py

#: The one-row dual bound of :mod:`refgov.core.governors.command`, compiled as it is written there.
squared_distance_bound = njit(cache=True)(_squared_distance_bound_py)


#: Most rows in the working set of the dual bound.
DUAL_ROWS = 16
#: Tightening of the rows in the dual ascent (unit-norm rows: a distance in the lifted space).
DUAL_MARGIN = 1e-11
#: Newton iterations per working set, and halvings of a Newton step.
DUAL_ITERATIONS = 40
DUAL_HALVINGS = 40


@njit(cache=True)
def _row_value(a, b, C, i, d):
    """``a_i + b_i . d + d^T C_i d``."""
    r = d.size
    value = a[i]
    for j in range(r):
        s = 0.0
        for l in range(r):
            s += C[i, j, l] * d[l]
        value += (b[i, j] + s) * d[j]
    return value


@njit(cache=True)
def _dual_point(a, b, C, rows, mu, w, d):
    """``theta(mu)`` and ``d(mu) = -1/2 M^-1 beta`` (into ``d``) on the working set; ``-inf``
    when ``M = I + sum mu_q C_q`` is not positive definite (Cholesky fails)."""
    r = d.size
    M = np.eye(r)
    beta = np.zeros(r)
    theta = 0.0
    for q in range(w):
        i = rows[q]
        theta += mu[q] * a[i]
        for j in range(r):
            beta[j] += mu[q] * b[i, j]
            for l in range(r):
                M[j, l] += mu[q] * C[i, j, l]
    L = np.zeros((r, r))
    for j in range(r):
        total = M[j, j]
        for k in range(j):
            total -= L[j, k] * L[j, k]
        if not total > 1e-12:
            return -np.inf
        L[j, j] = math.sqrt(total)
        for i2 in range(j + 1, r):
            total = M[i2, j]
            for k in range(j):
                total -= L[i2, k] * L[j, k]
            L[i2, j] = total / L[j, j]
    y = np.zeros(r)
    for j in range(r):
        total = -0.5 * beta[j]
        for k in range(j):
            total -= L[j, k] * y[k]
        y[j] = total / L[j, j]
    for j in range(r - 1, -1, -1):
        total = y[j]
        for k in range(j + 1, r):
            total -= L[k, j] * d[k]
        d[j] = total / L[j, j]
    for j in range(r):
        theta += 0.5 * beta[j] * d[j]
    return theta


@njit(cache=True)
def _maximise_dual(a, b, C, rows, mu, w, d):
    """Projected Newton ascent of the concave ``theta`` over ``mu >= 0`` on the working set.

    Starts from ``mu`` (feasible: ``M`` positive definite), never accepts a step that lowers
    ``theta`` or leaves the domain; returns the best ``theta`` (``d`` holds its ``d(mu)``)."""
    r = d.size
    theta = _dual_point(a, b, C, rows, mu, w, d)
    trial = np.zeros(w)
    d_trial = np.zeros(r)
    gradient = np.zeros(w)
    G = np.zeros((w, r))
    for _ in range(DUAL_ITERATIONS):
        M = np.eye(r)
        for q in range(w):
            i = rows[q]
            gradient[q] = _row_value(a, b, C, i, d)
            for j in range(r):
                s = 0.0
                for l in range(r):
                    s += C[i, j, l] * d[l]
                    M[j, l] += mu[q] * C[i, j, l]
                G[q, j] = b[i, j] + 2.0 * s
        free = np.zeros(w, dtype=np.bool_)
        n_free = 0
        for q in range(w):
            if mu[q] > 0.0 or gradient[q] > 0.0:
                free[q] = True
                n_free += 1
        if n_free == 0:
            break
        index = np.zeros(n_free, dtype=np.int64)
        t = 0
        for q in range(w):
            if free[q]:
                index[t] = q
                t += 1
        X = np.linalg.solve(M, G.T.copy())  # M^-1 G^T, (r, w)
        A = np.zeros((n_free, n_free))
        g = np.zeros(n_free)
        scale = 0.0
        for u in range(n_free):
            g[u] = gradient[index[u]]
            for v in range(n_free):
                total = 0.0
                for j in range(r):
                    total += G[index[u], j] * X[j, index[v]]
                A[u, v] = 0.5 * total
            scale = max(scale, A[u, u])
        for u in range(n_free):
            A[u, u] += 1e-10 * scale + 1e-300
        step = np.linalg.solve(A, g)
        factor = 1.0
        improved = False
        for _h in range(DUAL_HALVINGS):
            for q in range(w):
                trial[q] = mu[q]
            for u in range(n_free):
                trial[index[u]] = max(mu[index[u]] + factor * step[u], 0.0)
            value = _dual_point(a, b, C, rows, trial, w, d_trial)
            if value > theta:
                improved = True
                break
            factor *= 0.5
        if not improved:
            break
        gain = value - theta
        theta = value
        for q in range(w):
            mu[q] = trial[q]
        for j in range(r):
            d[j] = d_trial[j]
        if gain <= 1e-15 * max(1.0, abs(theta)):
            break
    return theta


@njit(cache=True)
def dual_bound(a, b, C, offset, margin):
    """Lagrangian dual bound of the squared distance, and its minimiser ``d(mu)``.

    The ascent runs on the rows tightened by ``margin`` (``a_i + margin``), so that ``d(mu)``,
    when it meets them, meets the rows as given with ``margin`` to spare against round-off; the
    bound returned is that of the rows as given, ``theta - margin sum(mu)``.

    The working set starts with the row most binding at ``offset`` and grows by the row most
    violated at ``d(mu)`` (at most :data:`DUAL_ROWS`). Every ``theta(mu)`` with ``mu >= 0`` and
    ``M`` positive definite is a lower bound of the squared distance of every admissible offset
    (weak duality, as :func:`refgov.core.governors.command.squared_distance_bound`), whatever rows
    are in the set.

    Returns
    -------
    theta : float
        The best bound found (>= 0).
    d : ndarray, shape (r,)
        ``d(mu)`` of the last working set.
    feasible : bool
        Whether ``d`` meets every row (it is then an admissible offset).
    """
    rows_total, r = b.shape
    rows = np.zeros(DUAL_ROWS, dtype=np.int64)
    mu = np.zeros(DUAL_ROWS)
    d = np.zeros(r)
    worst, worst_value = 0, -np.inf
    for i in range(rows_total):
        value = _row_value(a, b, C, i, offset)
        if value > worst_value:
            worst, worst_value = i, value
    rows[0] = worst
    w = np.int64(1)  # not the literal 1: one specialisation of _maximise_dual, _dual_point
    best = 0.0
    feasible = False
    tightened = a + margin
    for _cut in range(DUAL_ROWS):
        theta = _maximise_dual(tightened, b, C, rows, mu, w, d)
        weight = 0.0
        for q in range(w):
            weight += mu[q]
        best = max(best, theta - margin * weight)  # the bound of the rows as given
        worst, worst_value = -1, -np.inf
        for i in range(rows_total):
            value = _row_value(a, b, C, i, d) + margin
            if value > worst_value:
                worst, worst_value = i, value
        if worst_value <= 0.0:
            feasible = True
            break
        known = False
        for q in range(w):
            if rows[q] == worst:
                known = True
        if known or w == DUAL_ROWS:
            break
        rows[w] = worst
        mu[w] = 0.0
        w += 1
    return best, d, feasible


@njit(cache=True)
def segment_point(a, b, C, start, target, out):
    """The farthest point of the segment from ``start`` (admissible) towards ``target`` whose
    whole segment meets every row, into ``out``; returns the fraction reached in ``[0, 1]``.

    Along ``start + t (target - start)`` each row is ``alpha + beta t + gamma t^2``; its first
    crossing of 0 in ``(0, 1]`` is taken with the cancellation-free formulas of the paper's
    governor (:func:`refgov.core.governors._quadratic.first_crossing`); the point is then checked on
    every row and the fraction shrunk geometrically until it passes (0 passes: ``start``)."""
    r = start.size
    direction = target - start
    fraction = 1.0
    for i in range(a.size):
        alpha = _row_value(a, b, C, i, start)
        beta = 0.0
        gamma = 0.0
        for j in range(r):
            s_start = 0.0
            s_dir = 0.0
            for l in range(r):
                s_start += C[i, j, l] * start[l]
                s_dir += C[i, j, l] * direction[l]
            beta += (b[i, j] + 2.0 * s_start) * direction[j]
            gamma += s_dir * direction[j]
        alpha = min(alpha, 0.0)
        if alpha + max(beta, 0.0) + max(gamma, 0.0) <= 0.0:
            continue
        discriminant = beta * beta - 4.0 * alpha * gamma
        root_d = math.sqrt(max(discriminant, 0.0))
        root = np.inf
        if beta > 0.0:
            if discriminant >= 0.0:
                root = -2.0 * alpha / (beta + root_d)
        elif gamma > 0.0:
            root = (root_d - beta) / (2.0 * gamma)
        if root < fraction:
            fraction = max(root, 0.0)
    shrink = 4.0 * 2.220446049250313e-16
    while True:
        for j in range(r):
            out[j] = start[j] + fraction * direction[j] if fraction < 1.0 else target[j]
        worst = -np.inf
        for i in range(a.size):
            worst = max(worst, _row_value(a, b, C, i, out))
        if worst <= 0.0 or fraction == 0.0:
            break
        fraction = fraction * (1.0 - shrink) if shrink < 0.5 else 0.0
        shrink *= 2.0
    if fraction == 0.0:
        for j in range(r):
            out[j] = start[j]
    return fraction


@njit(cache=True)
def _binding_row_bound(a, b, C, offset):
    """``sqrt`` of the dual bound from the rows binding at ``offset`` (:func:`dual_bound`)."""
    theta, _d, _feasible = dual_bound(a, b, C, offset, DUAL_MARGIN)
    return math.sqrt(max(theta, 0.0))


@njit(cache=True)
def branch_and_bound(a, b, C, start, rho, tol, max_boxes, max_levels):  # noqa: C901 - one loop nest
    """Best offset, gap and certified flag (see ``branch_and_bound_numpy`` for the contract)."""
    rows_total = a.size
    r = start.size
    best = rho
    best_offset = start.copy()
    if rows_total == 0:
        return np.zeros(r), 0.0, True
    theta, candidate, feasible = dual_bound(a, b, C, start, DUAL_MARGIN)
    dual = math.sqrt(max(theta, 0.0))
    if not feasible:  # round-off (or a duality gap) left d(mu) outside: the segment from start
        reached = np.zeros(r)
        segment_point(a, b, C, start, candidate, reached)
        candidate = reached
        feasible = True
    if feasible:
        norm = 0.0
        for j in range(r):
            norm += candidate[j] * candidate[j]
        norm = math.sqrt(norm)
        if norm < best:
            best = norm
            for j in range(r):
                best_offset[j] = candidate[j]
    discarded = np.inf
    cap = max_boxes
    centres = np.zeros((cap, r))
    half = np.zeros((cap, r))
    closest = np.zeros((cap, r))
    distance = np.zeros(cap)
    alive = np.zeros(cap, dtype=np.bool_)
    survivors = np.zeros(cap, dtype=np.int64)
    for j in range(r):
        half[0, j] = rho
    count = 1
    rows = np.arange(rows_total)
    n_rows = rows_total
    needed = np.zeros(rows_total, dtype=np.bool_)
    flags = np.zeros(rows_total, dtype=np.bool_)
    grad = np.zeros(r)
    for _level in range(max_levels):
        if best - dual <= tol:
            break
        # 1. closest points; keep the boxes that may beat the incumbent by tol
        kept = 0
        for k in range(count):
            d2 = 0.0
            for j in range(r):
                p = min(max(0.0, centres[k, j] - half[k, j]), centres[k, j] + half[k, j])
                closest[kept, j] = p
                d2 += p * p
            dist = math.sqrt(d2)
            if dist < best - tol:
                for j in range(r):
                    centres[kept, j] = centres[k, j]
                    half[kept, j] = half[k, j]
                distance[kept] = dist
                kept += 1
        count = kept
        if count == 0:
            break
        # 2. bounds of every row on every box
        for q in range(n_rows):
            needed[q] = False
        any_alive = False
        best_k = -1
        best_d = np.inf
        for k in range(count):
            dead = False
            value_max = -np.inf
            for q in range(n_rows):
                i = rows[q]
                value_c = a[i]
                for j in range(r):
                    value_c += b[i, j] * centres[k, j]
                for j in range(r):
                    s = 0.0
                    for l in range(r):
                        s += C[i, j, l] * centres[k, l]
                    value_c += centres[k, j] * s
                    grad[j] = b[i, j] + 2.0 * s
                spread = 0.0
                quad_low = 0.0
                quad_high = 0.0
                for j in range(r):
                    spread += abs(grad[j]) * half[k, j]
                    w2 = half[k, j] * half[k, j]
                    cjj = C[i, j, j]
                    if cjj < 0.0:
                        quad_low += cjj * w2
                    else:
                        quad_high += cjj * w2
                    for l in range(r):
                        if l != j:
                            cross = abs(C[i, j, l]) * half[k, j] * half[k, l]
                            quad_low -= cross
                            quad_high += cross
                lower = value_c - spread + quad_low
                if lower > 0.0:
                    dead = True
                    break
                flags[q] = value_c + spread + quad_high > 0.0
                value_p = a[i]
                for j in range(r):
                    s = 0.0
                    for l in range(r):
                        s += C[i, j, l] * closest[k, l]
                    value_p += (b[i, j] + s) * closest[k, j]
                if value_p > value_max:
                    value_max = value_p
            alive[k] = not dead
            if dead:
                continue
            any_alive = True
            for q in range(n_rows):
                if flags[q]:
                    needed[q] = True
            if value_max <= 0.0 and distance[k] < best_d:
                best_d = distance[k]
                best_k = k
        if not any_alive:
            count = 0
            break
        if best_k >= 0 and best_d < best:
            best = best_d
            for j in range(r):
                best_offset[j] = closest[best_k, j]
            dual = max(dual, _binding_row_bound(a, b, C, best_offset))
        # 3. drop the rows no remaining box can violate
        kept_rows = 0
        for q in range(n_rows):
            if needed[q]:
                rows[kept_rows] = rows[q]
                kept_rows += 1
        n_rows = kept_rows
        # 4. survivors, truncated to half the capacity (then no longer certified)
        n_survivors = 0
        for k in range(count):
            if alive[k] and distance[k] < best - tol:
                survivors[n_survivors] = k
                n_survivors += 1
        if n_survivors == 0:
            count = 0
            break
        if 2 * n_survivors > cap:
            order = np.argsort(distance[survivors[:n_survivors]], kind="mergesort")
            discarded = min(discarded, distance[survivors[order[cap // 2]]])
            chosen = survivors[:n_survivors][order[: cap // 2]].copy()
            n_survivors = cap // 2
            survivors[:n_survivors] = chosen
        # 5. halve each survivor along its widest side
        new_centres = np.empty((2 * n_survivors, r))
        new_half = np.empty((2 * n_survivors, r))
        for t in range(n_survivors):
            k = survivors[t]
            axis = 0
            for j in range(1, r):
                if half[k, j] > half[k, axis]:
                    axis = j
            for j in range(r):
                new_centres[t, j] = centres[k, j]
                new_centres[n_survivors + t, j] = centres[k, j]
                new_half[t, j] = half[k, j]
                new_half[n_survivors + t, j] = half[k, j]
            w = half[k, axis] * 0.5
            new_half[t, axis] = w
            new_half[n_survivors + t, axis] = w
            new_centres[t, axis] -= w
            new_centres[n_survivors + t, axis] += w
        count = 2 * n_survivors
        centres[:count] = new_centres
        half[:count] = new_half
    remaining = best - tol
    if count > 0:
        remaining = np.inf
        for k in range(count):
            d2 = 0.0
            for j in range(r):
                p = min(max(0.0, centres[k, j] - half[k, j]), centres[k, j] + half[k, j])
                d2 += p * p
            remaining = min(remaining, math.sqrt(d2))
    gap = max(best - max(dual, min(remaining, discarded, best - tol)), 0.0)
    return best_offset, gap, gap <= tol + 8.0 * 2.220446049250313e-16 * max(best, 1.0)
