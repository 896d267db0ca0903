"""A rigorous bound on the float32 rounding error of the exported governor's row tests.

The float32 export claims: when ``refgov_step`` (or ``refgov_is_admissible``) says a reference
``v`` is admissible for the state ``x``, then ``H lift(z(x, v)) <= h`` holds **in exact
arithmetic** for the design's float64 rows ``H, h``. This module computes the tightened bounds
and the constants that make this true; the argument follows.

Notation: ``u = 2^-24`` (float32 unit roundoff), ``gamma_n = n u / (1 - n u)``, ``tiny = 2^-120``.
Model of every float32 operation (``+ - * /`` and ``sqrt``, correctly rounded, round to
nearest): ``fl(a op b) = (a op b)(1 + delta) + eta``, ``|delta| <= u``, ``|eta| <= 2^-126``. The
absolute term covers gradual underflow and a flush-to-zero unit (results, and subnormal inputs
read as zero, move by less than ``2^-126``); ``tiny`` dominates every sum of such terms below.
The C code is compiled with ``-ffp-contract=off`` (no fused multiply-add), no fast-math, and
float literals only (no promotion to double).

1. **Inputs and the box.** ``x`` and ``v`` are float32 numbers, exact as given. Before a point
   ``z`` is called admissible the code checks ``lo_i <= z_i <= hi_i`` for its ``n`` coordinates,
   where ``[lo, hi]`` is the set's bounding box of the degree-1 coordinates rounded outward to
   float32 (:func:`outward_box_f32`; the comparisons are exact). Every point the code calls
   admissible is in this box, so ``|Z_j| <= M_j`` for each lifted coordinate, ``M_j`` the product
   of the coordinate bounds ``max(|lo_a|, |hi_a|)`` over its factors (:func:`monomial_magnitudes`).
2. **The lift.** A degree-1 coordinate is copied (exact); a degree-2 one is one product,
   ``Zh_j = fl(z_a z_b)``, so ``|Zh_j - Z_j| <= u M_j + tiny`` and ``|Zh_j| <= (1 + u) M_j + tiny``.
3. **The row.** Row ``i`` is stored as ``Ht_i = fl32(H_i)`` on its ``n_i`` coded terms and
   evaluated as the dot product ``s_i = fl(sum_j fl(Ht_ij Zh_j))`` in the code's order. The
   standard bound (Higham, *Accuracy and Stability of Numerical Algorithms*, Sec. 3.1; any
   order of the additions) with the absolute terms added gives
   ``|s_i - Ht_i Zh| <= gamma_{n_i} sum_j |Ht_ij| |Zh_j| + tiny``.
4. **Together.** ``H_i Z = s_i + (Ht_i Zh - s_i) + Ht_i (Z - Zh) + (H_i - Ht_i) Z``, so
   ``H_i Z <= s_i + err_i`` with (:func:`row_error_bounds`)::

       err_i = gamma_{n_i} sum_j |Ht_ij| ((1 + u) M_j + tiny)
             + sum_{j of degree 2} |Ht_ij| (u M_j + tiny)
             + sum_j |Ht_ij - H_ij| M_j + tiny.

   ``err_i`` is computed in exact rational arithmetic (:class:`fractions.Fraction`) from the
   float64 ``H_ij`` and the float32 ``Ht_ij``, and the code compares ``s_i`` with
   ``hc_i = round_down_f32(h_i - err_i)``, the largest float32 not above the exact
   ``h_i - err_i`` (:func:`round_down_f32`). ``s_i <= hc_i`` then gives ``H_i Z <= h_i``. (The
   code tests ``fl(s_i - hc_i) > 0``: with gradual underflow this is exactly ``s_i > hc_i``.)
5. **Rows it skips.** Rows are grouped by the coordinates ``P`` they use, and a row whose
   threshold ``t_i`` exceeds a radius computed at run time is not evaluated (the static slack
   cache, reference point 0). For the group's computed norm ``r = fl(sqrt(sum_{j in P} Zh_j^2))``
   (``k = |P|`` terms): ``sum Zh_j^2 <= (fl-sum + 2k 2^-126) / (1 - gamma_k)`` and
   ``fl(sqrt(S)) >= sqrt(S)(1 - u)``, and ``||Z_P|| <= (||Zh_P|| + sqrt(k) 2^-126) / (1 - u)``,
   so ``||Z_P|| <= G r + tiny`` with ``G = 1 / ((1 - u)^2 sqrt(1 - gamma_k))``. The code
   computes ``q = fl(F r)`` with ``F >= G / (1 - u)`` (:func:`radius_factor`, rounded up), so
   ``q >= G r - 2^-126`` and ``||Z_P|| <= q + 2 tiny``. Thresholds are
   ``t_i <= h_i / ||H_i|| - 2 tiny`` (:func:`skip_thresholds`, checked on squares in exact
   arithmetic). A skipped row has ``t_i > q``, hence by Cauchy-Schwarz
   ``H_i Z <= ||H_i|| ||Z_P|| < ||H_i|| (t_i + 2 tiny) <= h_i``.

6. **The final check reuses the slacks at kappa = 0.** Each row evaluated at ``z0 = (x, v_base)``
   stores ``S_i``, an 8-bit code of a lower bound of its slack (:func:`slack_code`): the float32
   ``y = fl(hc_i - s_i)`` with the low 19 of its 23 fraction bits dropped, minus one. Write
   ``W(c)`` for the float32 whose bit pattern is ``c 2^19`` (``c`` an integer: a sign bit, the
   8 exponent bits and the 4 leading fraction bits), ``K`` for :data:`SLACK_CODE_OFFSET` and
   ``raw(y) = bits(y) >> 19``. Then ``S_i = min(raw(y) - 1 - K, 255)`` when ``y > 0`` and
   ``raw(y) - 1 - K >= 1``, else ``S_i = 0``; a code ``S >= 1`` stands for
   ``L(S) = W(K + S) = 2^(e0 + S // 16) (1 + (S mod 16) / 16)``, ``e0`` =
   :data:`SLACK_CODE_LOWEST_EXPONENT` (:func:`slack_code_value`: from ``17/16 2^e0`` to
   ``31/16 2^(e0 + 15)``), and ``S = 0`` stands for nothing known (the row is never skipped).
   ``W`` is increasing, ``W(raw(y)) <= y < W(raw(y) + 1)`` for every finite ``y > 0``
   (truncating the bits rounds towards zero; ``W(0xFF0)`` is infinity), and one code below a
   normal ``W(c)`` is at least a factor ``1 - 2^-5`` below it (the 4 fraction bits). So
   ``S_i >= 1`` gives ``L(S_i) <= W(raw(y) - 1) <= (1 - 2^-5) y`` and ``y >= W(K + 2) > 2^e0``.
   With ``x_i = hc_i - s_i`` the model gives ``y <= (1 + u) x_i + 2^-126``, so
   ``x_i > 2^(e0 - 1)`` and ``L(S_i) <= (1 - 2^-5)((1 + u) x_i + 2^-126) < x_i``. By step 4
   ``h_i - H_i Z0 >= hc_i - s_i``. At the final point ``zf = (x, v)`` only the moving
   coordinates ``Q`` (monomials with a reference factor) of a group differ. With
   ``d_j = fl(Zh_f,j - Zh_0,j)`` and ``r = fl(sqrt(sum_Q d_j^2))``, step 2 and the argument of step
   5 give ``||Zf - Z0||_Q <= r / ((1 - u)^2 sqrt(1 - gamma_k)) + E0``,
   ``E0 = 2 sum_Q (u M_j + tiny) + (2k + 2) tiny``. The code computes ``D = fl(fl(F2 r) + E)``
   with ``F2 >= N / ((1 - u)^4 (1 - gamma_k))`` and ``E >= (N E0 + 3 tiny) / (1 - u)``
   (:func:`distance_constants`; ``N >= max_i ||H_i||``), so ``D >= ||H_i|| ||Zf - Z0||_Q``. It
   codes ``D`` as ``R = min(max(raw(D) - K, 0), 255)`` (:func:`reach_code`; a negative or NaN
   ``D`` would give 255) and skips a row with ``S_i > R``, an integer comparison. That implies
   ``L(S_i) > D``: ``K + S_i >= raw(D) + 1`` (when ``R = raw(D) - K`` or ``R = 0 > raw(D) - K``;
   no code exceeds ``R = 255``), so ``L(S_i) >= W(raw(D) + 1) > D``. A skipped row therefore
   has ``h_i - H_i Zf >= (hc_i - s_i) - D > L(S_i) - D > 0``. Rows
   that were not evaluated at ``z0`` get the test of step 5 at ``zf`` (and step 4 if needed).

5b. **Weighted radii.** A group may carry an upper-triangular float32 matrix ``L`` (its
   ``w`` columns; exact as stored), and then the radius is ``||L Z_P||`` instead of ``||Z_P||``:
   with ``g_i = L^-T H_i`` (exact, :func:`weighted_norms_squared`),
   ``H_i Z = g_i . (L Z_P) <= ||g_i|| ||L Z_P||``. The code computes ``y_a = fl(sum_j L_aj Zh_j)``,
   a dot product like a row's, so step 4 with ``H = Ht = L`` gives ``|y_a - (L Z)_a| <= e_a``
   and ``||L Z_P|| <= ||y|| + E`` with ``E = sum_a e_a``; step 5's argument on ``y`` gives
   ``||y|| <= q + 2 tiny``. The thresholds fold ``E`` in: ``t_i`` is the largest float32 with
   ``(t_i + 2 tiny + E)^2 ||g_i||^2 <= h_i^2`` (:func:`weighted_skip_thresholds`), so a row with
   ``t_i > q`` has ``H_i Z < ||g_i|| (t_i + 2 tiny + E) <= h_i``. ``L`` itself (how it was found)
   does not enter the argument: any invertible ``L`` is sound, a good one skips more rows.

So every row is either skipped, and holds by step 5 or 6, or evaluated, and holds by step 4: a
point the float32 code calls admissible is admissible in exact arithmetic. A point outside the
box is never called admissible (step 1). The bound is pessimistic (it uses the box, not the
point), which makes the float32 governor slightly more cautious than the float64 one; see
``docs/embedded.md`` for the measured effect.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from fractions import Fraction

import numpy as np

__all__ = [
    "TINY",
    "SLACK_CODE_LOWEST_EXPONENT",
    "SLACK_CODE_MAX",
    "SLACK_CODE_OFFSET",
    "UNIT_ROUNDOFF",
    "weighted_norms_squared",
    "weighted_skip_thresholds",
    "distance_constants",
    "gamma",
    "row_norm_bound",
    "monomial_magnitudes",
    "outward_box_f32",
    "radius_factor",
    "round_down_f32",
    "reach_code",
    "round_up_f32",
    "row_error_bounds",
    "skip_thresholds",
    "slack_code",
    "slack_code_value",
]

#: Unit roundoff of float32 (round to nearest), exact.
UNIT_ROUNDOFF = Fraction(1, 2**24)

#: Dominates every sum of absolute underflow terms ``2^-126`` in the argument above.
TINY = Fraction(1, 2**120)

#: Slack codes (step 6): code 1 stands for ``17/16 2^e0``, code 16 for ``2^(e0 + 1)``.
SLACK_CODE_LOWEST_EXPONENT = -12

#: The largest slack code (8 bits): it stands for ``31/16 2^(e0 + 15)`` = 15.5.
SLACK_CODE_MAX = 255

#: ``K`` of step 6: a code is the float32's bits ``>> 19`` minus ``K`` (127 is float32's bias,
#: 16 codes per binade from its 4 leading fraction bits).
SLACK_CODE_OFFSET = (127 + SLACK_CODE_LOWEST_EXPONENT) * 16

#: Bits of a float32 below the 4 leading fraction bits that the codes keep.
_SLACK_CODE_SHIFT = 19

_F32_MAX = float(np.finfo(np.float32).max)


def gamma(n: int) -> Fraction:
    """``gamma_n = n u / (1 - n u)`` for float32, exact.

    Parameters
    ----------
    n : int
        Number of float32 operations, ``>= 0``.

    Raises
    ------
    ValueError
        If ``n u >= 1`` (the bound does not exist).
    """
    nu = n * UNIT_ROUNDOFF
    if nu >= 1:
        raise ValueError(f"gamma_{n} does not exist in float32")
    return nu / (1 - nu)


def _next_f32(value: np.float32, direction: float) -> np.float32:
    return np.nextafter(np.float32(value), np.float32(direction), dtype=np.float32)


def round_down_f32(value: Fraction | float) -> np.float32:
    """The largest float32 that is ``<= value`` (exact comparison on rationals).

    Parameters
    ----------
    value : fractions.Fraction or float
        The exact value.

    Raises
    ------
    ValueError
        If ``value`` is below the most negative finite float32.
    """
    exact = Fraction(value)
    candidate = np.float32(min(max(float(exact), -_F32_MAX), _F32_MAX))
    while Fraction(float(candidate)) > exact:
        if candidate == np.float32(-_F32_MAX):
            raise ValueError(f"{float(exact)!r} is below every finite float32")
        candidate = _next_f32(candidate, -math.inf)
    while candidate != np.float32(_F32_MAX):
        up = _next_f32(candidate, math.inf)
        if Fraction(float(up)) > exact:
            break
        candidate = up
    return candidate


def round_up_f32(value: Fraction | float) -> np.float32:
    """The smallest float32 that is ``>= value`` (exact comparison on rationals).

    Parameters
    ----------
    value : fractions.Fraction or float
        The exact value.

    Raises
    ------
    ValueError
        If ``value`` is above the largest finite float32.
    """
    return np.float32(-round_down_f32(-Fraction(value)))


def outward_box_f32(
    lower: Sequence[float] | np.ndarray, upper: Sequence[float] | np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The box ``[lower, upper]`` rounded outward to float32 (step 1 of the module docstring).

    Parameters
    ----------
    lower, upper : sequence of float or numpy.ndarray, shape (n,)
        The float64 box.

    Returns
    -------
    lo, hi : numpy.ndarray of float32
        ``lo <= lower`` and ``hi >= upper`` entrywise, exactly.
    """
    lo = np.array([round_down_f32(Fraction(float(x))) for x in np.asarray(lower, float)],
                  dtype=np.float32)
    hi = np.array([round_up_f32(Fraction(float(x))) for x in np.asarray(upper, float)],
                  dtype=np.float32)
    return lo, hi


def monomial_magnitudes(
    exponents: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> list[Fraction]:
    """``M_j``: a bound on ``|Z_j|`` over the box, exact (product of coordinate bounds).

    Parameters
    ----------
    exponents : numpy.ndarray, shape (N, n)
        Exponents of each lifted coordinate over the ``n`` base coordinates.
    lo, hi : numpy.ndarray, shape (n,)
        The (float32) box of the base coordinates.
    """
    bounds = [max(abs(Fraction(float(a))), abs(Fraction(float(b)))) for a, b in zip(lo, hi)]
    magnitudes = []
    for row in np.asarray(exponents, dtype=int):
        value = Fraction(1)
        for variable, power in enumerate(row):
            value *= bounds[variable] ** int(power)
        magnitudes.append(value)
    return magnitudes


def row_error_bounds(
    H: np.ndarray,
    H32: np.ndarray,
    columns: Sequence[Sequence[int]],
    degrees: Sequence[int],
    magnitudes: Sequence[Fraction],
) -> list[Fraction]:
    """``err_i`` of step 4: ``|H_i Z - s_i| <= err_i`` over the box, exact rationals.

    Parameters
    ----------
    H : numpy.ndarray, shape (m, N)
        The exact (float64) rows.
    H32 : numpy.ndarray, shape (m, N)
        The stored float32 rows.
    columns : sequence of sequences of int
        For each row, the coordinates its dot product codes (its ``n_i`` terms); every other
        entry of ``H`` and ``H32`` in the row is zero.
    degrees : sequence of int
        Degree of each lifted coordinate (1 or 2).
    magnitudes : sequence of Fraction
        ``M_j`` of :func:`monomial_magnitudes`.
    """
    u = UNIT_ROUNDOFF
    bounds = []
    for i, coded in enumerate(columns):
        coded = list(coded)
        outside = np.setdiff1d(np.flatnonzero(H[i]), coded)
        if outside.size or np.setdiff1d(np.flatnonzero(H32[i]), coded).size:
            raise ValueError(f"row {i} has entries outside its coded columns")
        g = gamma(max(len(coded), 1))
        stored_sum = Fraction(0)
        lift_sum = Fraction(0)
        representation = Fraction(0)
        for j in coded:
            stored = abs(Fraction(float(H32[i, j])))
            exact = Fraction(float(H[i, j]))
            stored_sum += stored * ((1 + u) * magnitudes[j] + TINY)
            if degrees[j] == 2:
                lift_sum += stored * (u * magnitudes[j] + TINY)
            representation += abs(Fraction(float(H32[i, j])) - exact) * magnitudes[j]
        bounds.append(g * stored_sum + lift_sum + representation + TINY)
    return bounds


def radius_factor(terms: int) -> np.float32:
    """``F`` of step 5 for groups of at most ``terms`` coordinates, a float32 rounded up.

    ``F >= 1 / ((1 - u)^3 sqrt(1 - gamma_terms))``; the square root is bounded through
    ``1 / sqrt(y) <= 1 / y`` for ``0 < y <= 1``, which only enlarges ``F`` (by about
    ``gamma_terms / 2``).

    Parameters
    ----------
    terms : int
        The largest number of coordinates in a group (``>= 1``; 0 is taken as 1).
    """
    u = UNIT_ROUNDOFF
    exact_upper = 1 / ((1 - u) ** 3 * (1 - gamma(max(terms, 1))))
    return round_up_f32(exact_upper)


def skip_thresholds(H: np.ndarray, h: np.ndarray) -> np.ndarray:
    """``t_i`` of step 5: the largest float32 with ``(t_i + 2 tiny) ||H_i|| <= h_i``, exact.

    Rows with ``h_i <= 2 tiny`` can never be skipped: their threshold is ``-FLT_MAX``.

    Parameters
    ----------
    H : numpy.ndarray, shape (m, N)
        The exact (float64) rows.
    h : numpy.ndarray, shape (m,)
    """
    margin = 2 * TINY
    thresholds = np.empty(H.shape[0], dtype=np.float32)
    for i in range(H.shape[0]):
        bound = Fraction(float(h[i]))
        norm_squared = sum((Fraction(float(a)) ** 2 for a in H[i] if a != 0.0), Fraction(0))
        if bound <= margin or norm_squared == 0:
            thresholds[i] = np.float32(-_F32_MAX) if bound <= margin else np.float32(_F32_MAX)
            continue
        # candidate from float64, then walk down until (t + margin)^2 ||H_i||^2 <= h_i^2
        t = round_down_f32(Fraction(float(h[i]) / math.sqrt(float(norm_squared))))
        while (Fraction(float(t)) + margin) ** 2 * norm_squared > bound**2:
            t = _next_f32(t, -math.inf)
        thresholds[i] = t
    return thresholds


def weighted_norms_squared(L32: np.ndarray, rows: np.ndarray) -> list[Fraction]:
    """``||g_i||^2`` of step 5b, exact: ``g_i = L^-T H_i`` by forward substitution in rationals.

    Parameters
    ----------
    L32 : numpy.ndarray, shape (w, w)
        The stored upper-triangular float32 matrix (its diagonal nonzero).
    rows : numpy.ndarray, shape (m, w)
        The exact (float64) rows on the group's columns.

    Returns
    -------
    list of Fraction

    Raises
    ------
    ValueError
        If ``L32`` is not upper triangular with a nonzero diagonal.
    """
    w = L32.shape[0]
    L = [[Fraction(float(L32[a, j])) for j in range(w)] for a in range(w)]
    if any(L[a][a] == 0 for a in range(w)) or any(L[a][j] != 0 for a in range(w) for j in range(a)):
        raise ValueError("the weighting is not upper triangular with a nonzero diagonal")
    out = []
    for row in np.asarray(rows, dtype=float):
        g: list[Fraction] = []
        for j in range(w):  # L^T g = H_i, L^T lower triangular
            rest = Fraction(float(row[j])) - sum((L[a][j] * g[a] for a in range(j) if L[a][j]), Fraction(0))
            g.append(rest / L[j][j])
        out.append(sum((x * x for x in g), Fraction(0)))
    return out


def weighted_skip_thresholds(norms_squared: Sequence[Fraction], h: np.ndarray,
                             offset: Fraction) -> np.ndarray:
    """``t_i`` of step 5b: the largest float32 with ``(t_i + 2 tiny + E)^2 ||g_i||^2 <= h_i^2``.

    Rows with ``h_i <= 2 tiny + E`` can never be skipped: their threshold is ``-FLT_MAX``.

    Parameters
    ----------
    norms_squared : sequence of Fraction
        ``||g_i||^2`` (:func:`weighted_norms_squared`).
    h : numpy.ndarray, shape (m,)
        The exact bounds.
    offset : Fraction
        ``E`` of step 5b (the rounding of the weighted coordinates).

    Returns
    -------
    numpy.ndarray of float32
    """
    margin = 2 * TINY + offset
    thresholds = np.empty(len(norms_squared), dtype=np.float32)
    for i, norm_squared in enumerate(norms_squared):
        bound = Fraction(float(h[i]))
        if bound <= margin or norm_squared == 0:
            thresholds[i] = np.float32(-_F32_MAX) if bound <= margin else np.float32(_F32_MAX)
            continue
        t = round_down_f32(Fraction(float(h[i]) / math.sqrt(float(norm_squared))) - margin)
        while (Fraction(float(t)) + margin) ** 2 * norm_squared > bound**2:
            t = _next_f32(t, -math.inf)
        thresholds[i] = t
    return thresholds


def row_norm_bound(H: np.ndarray) -> Fraction:
    """``N``: a float64 value with ``N >= ||H_i||`` for every row, checked on squares exactly.

    Parameters
    ----------
    H : numpy.ndarray, shape (m, N)
        The rows.
    """
    worst = max(sum((Fraction(float(a)) ** 2 for a in row if a != 0.0), Fraction(0))
                for row in np.asarray(H, dtype=float))
    candidate = math.sqrt(float(worst))
    while Fraction(candidate) ** 2 < worst:
        candidate = math.nextafter(candidate, math.inf)
    return Fraction(candidate)


def _float32_bits(value: float | np.float32) -> int:
    return int(np.array(value, dtype=np.float32).view(np.uint32))


def slack_code(y: float | np.float32) -> int:
    """``S`` of step 6: the C code's ``refgov_slack_code`` of a float32 slack ``y``, bit for bit.

    ``0`` for ``y <= 0`` and for slacks below two codes' worth of ``2^e0``; otherwise the
    float32's bits ``>> 19`` minus ``K + 1``, at most :data:`SLACK_CODE_MAX`. Like the C code,
    it flips the sign bit first (a negative ``y`` comes out below 0); a NaN, which the code never
    codes, gives 0 or 255 by its sign bit.

    Parameters
    ----------
    y : float or numpy.float32
        The slack, converted to float32.
    """
    flipped = _float32_bits(np.float32(y)) ^ 0x80000000
    code = (flipped >> _SLACK_CODE_SHIFT) - (0x1000 + SLACK_CODE_OFFSET + 1)
    return min(max(code, 0), SLACK_CODE_MAX)


def slack_code_value(code: int) -> Fraction:
    """``L(S)`` of step 6, exact: the slack a code ``S >= 1`` stands for (0 for ``S = 0``).

    Parameters
    ----------
    code : int
        A slack code, in ``[0, SLACK_CODE_MAX]``.
    """
    if not 0 <= code <= SLACK_CODE_MAX:
        raise ValueError(f"a slack code is in [0, {SLACK_CODE_MAX}], not {code}")
    if code == 0:
        return Fraction(0)
    exponent = SLACK_CODE_LOWEST_EXPONENT + code // 16
    return Fraction(16 + code % 16, 16) * Fraction(2) ** exponent


def reach_code(reach: float | np.float32) -> int:
    """``R`` of step 6: the C code's ``refgov_reach_code`` of a float32 reach, bit for bit.

    A row with ``slack_code > reach_code`` is skipped, and then ``slack_code_value > reach``.

    Parameters
    ----------
    reach : float or numpy.float32
        The row's reach, converted to float32.
    """
    raw = _float32_bits(np.float32(reach)) >> _SLACK_CODE_SHIFT
    return min(max(raw - SLACK_CODE_OFFSET, 0), SLACK_CODE_MAX)


def distance_constants(
    terms: int, moving_magnitudes: Sequence[Fraction], norm_bound: Fraction
) -> tuple[np.float32, np.float32]:
    """``(F2, E)`` of step 6 for a group whose moving coordinates have bounds ``M_j``.

    Parameters
    ----------
    terms
        ``k``, the number of moving coordinates (the terms of the distance's sum).
    moving_magnitudes
        ``M_j`` of those coordinates.
    norm_bound
        ``N`` of :func:`row_norm_bound`.
    """
    u = UNIT_ROUNDOFF
    k = max(terms, 1)
    factor = norm_bound / ((1 - u) ** 4 * (1 - gamma(k)))
    e0 = 2 * sum((u * m + TINY for m in moving_magnitudes), Fraction(0)) + (2 * k + 2) * TINY
    offset = (norm_bound * e0 + 3 * TINY) / (1 - u)
    return round_up_f32(factor), round_up_f32(offset)
