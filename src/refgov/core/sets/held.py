"""Linear systems whose feedback is sampled and held: their exact flow and a disturbance's reach.

An inner loop evaluated every ``period`` s, its command held in between, makes a linear plant
under a linear law a *sampled-data* system: with ``t_j = j period`` (``j = 0, 1, ...``),

    x'(t) = A_c x(t) + A_h x(t_j) + E d(t),        t in [t_j, t_j + period),

``A_c`` the part of the closed loop that acts continuously and ``A_h`` the part the law computes
at its samples (``A_c + A_h`` is the closed loop of the same law evaluated continuously). On
``[x; x_j]`` the flow between samples is linear and autonomous, with the generator ``G =
[[A_c, A_h], [0, 0]]`` (``x_j`` does not move), and at each sample ``x_j`` is reset to ``x``.
So over ``s <= period`` from a sample, ``x(t_j + s) = P(s) x(t_j)`` with

    P(s) = [I 0] expm(G s) [I; I],

and over ``tau = m period + r`` (``0 <= r < period``) from ``t_0 = 0``, ``x(tau) = P(r) P(period)^m
x(0)`` (:func:`held_flow`): exact, no approximation of the sampling.

A disturbance acts linearly on top. Its effect over hold ``i`` starts from 0 (both ``x`` and
``x_j``), is ``[I 0]`` of the reach of ``G`` under ``[E; 0] d`` over that hold, and then moves with
the flow of the later holds. :func:`held_disturbance` sums these (Minkowski sums of zonotopes are
exact images), each hold's reach by :func:`refgov.core.sets.sampled_disturbance`'s rigorous outer
zonotope. A *sawtooth* bound ``|d_l(t)| <= dbar_l (t - t_j) / period`` (a residual that the law makes
0 at each of its samples and that grows at most linearly in between) restarts with each hold:
each hold's reach is taken with ``sampled_disturbance(..., sawtooth=period)``.

The flow is continuous in ``tau`` (``P(period) = P(0) P(period)`` at a sample), so where ``tau /
period`` lands on a whole number up to rounding either split gives the same map.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from refgov.base.errors import ConfigError
from refgov.core.reproducible import expm, matmul
from refgov.core.sets.robust import _input_matrix, _sampled_parts
from refgov.core.sets.zonotope import Zonotope

__all__ = ["held_disturbance", "held_flow"]

#: Relative distance of ``tau / period`` from a whole number under which ``tau`` counts as a
#: sample instant (the flow is continuous there, so this only saves a near-identity piece).
_WHOLE_RTOL = 1e-9
#: Pieces per hold of :func:`held_disturbance` (the remainder box shrinks like ``1 / pieces``).
HOLD_PIECES = 4


def _checked(A_c: ArrayLike, A_h: ArrayLike, period: float, tau: float,
             ) -> tuple[NDArray[np.float64], NDArray[np.float64], float, float]:
    Ac = np.array(A_c, dtype=np.float64)
    Ah = np.array(A_h, dtype=np.float64)
    if Ac.ndim != 2 or Ac.shape[0] != Ac.shape[1] or Ac.shape[0] == 0:
        raise ConfigError(f"A_c must be a non-empty square matrix, got shape {Ac.shape}")
    if Ah.shape != Ac.shape:
        raise ConfigError(f"A_h must have A_c's shape {Ac.shape}, got {Ah.shape}")
    if not (np.all(np.isfinite(Ac)) and np.all(np.isfinite(Ah))):
        raise ConfigError("A_c and A_h must be finite")
    if not (math.isfinite(period) and float(period) > 0.0):
        raise ConfigError(f"the hold period must be positive and finite, got {period!r}")
    if not (math.isfinite(tau) and float(tau) >= 0.0):
        raise ConfigError(f"tau must be finite and >= 0, got {tau!r}")
    return Ac, Ah, float(period), float(tau)


def _generator(Ac: NDArray[np.float64], Ah: NDArray[np.float64]) -> NDArray[np.float64]:
    n = Ac.shape[0]
    G = np.zeros((2 * n, 2 * n))
    G[:n, :n], G[:n, n:] = Ac, Ah
    return G


def _piece(G: NDArray[np.float64], n: int, s: float) -> NDArray[np.float64]:
    """``P(s) = [I 0] expm(G s) [I; I]``."""
    Phi = expm(G * s)
    return Phi[:n, :n] + Phi[:n, n:]


def _holds(period: float, tau: float) -> tuple[int, float]:
    """``tau = m period + r``, ``0 <= r < period`` (a ``tau`` within rounding of a sample is one)."""
    ratio = tau / period
    m = round(ratio)
    if abs(ratio - m) <= _WHOLE_RTOL * max(1.0, ratio):
        return int(m), 0.0
    m = math.floor(ratio)
    return int(m), max(0.0, tau - m * period)


def held_flow(A_c: ArrayLike, A_h: ArrayLike, period: float, tau: float) -> NDArray[np.float64]:
    """The state map over ``tau`` of a loop whose law is sampled and held (module docstring).

    Parameters
    ----------
    A_c : array_like, shape (n, n)
        The part of the closed loop acting continuously, 1/s.
    A_h : array_like, shape (n, n)
        The part the law computes at its samples and holds, 1/s.
    period : float
        The law's sample period, s (its samples at ``0, period, 2 period, ...``).
    tau : float
        Time from the sample at 0, s (``>= 0``).

    Returns
    -------
    ndarray, shape (n, n)
        ``M`` with ``x(tau) = M x(0)`` (the undisturbed flow).

    Raises
    ------
    ConfigError
        On shapes that do not match, non-finite entries, ``period <= 0`` or ``tau < 0``.
    """
    Ac, Ah, period, tau = _checked(A_c, A_h, period, tau)
    n = Ac.shape[0]
    G = _generator(Ac, Ah)
    m, r = _holds(period, tau)
    M = np.eye(n)
    if m:
        step = _piece(G, n, period)
        for _ in range(m):
            M = matmul(step, M)
    if r > 0.0:
        M = matmul(_piece(G, n, r), M)
    return M


def held_disturbance(A_c: ArrayLike, A_h: ArrayLike, E_c: ArrayLike, dbar: ArrayLike, period: float,
                     tau: float, *, sawtooth: bool = False, pieces: int = HOLD_PIECES) -> Zonotope:
    """Rigorous outer zonotope of what a bounded disturbance does over ``tau`` to a held loop.

    The set is ``{x(tau) : x(0) = 0, |d_l(t)| <= dbar_l phi(t)}`` under the dynamics of the
    module docstring, ``phi = 1``, or with ``sawtooth`` ``phi(t) = (t - t_j) / period`` on each
    hold (the residual of a law exact at its samples).

    **Construction.** Hold ``i``'s reach is that of :func:`refgov.core.sets.sampled_disturbance`
    for ``G`` over the hold, with ``pieces`` pieces: main generators ``g`` and a remainder box
    ``b`` (half-widths) that together contain it. The later holds move it by the linear map
    ``K_i`` (:func:`held_flow` of the rest of ``tau``), so ``K_i g`` are generators of the sum and
    ``K_i`` times the box lies in the box of half-widths ``|K_i| b``; the boxes of all holds are
    summed into one (``sum_i |K_i| b_i``), which contains their Minkowski sum. The box is of order
    ``||G|| period / (4 pieces)`` of the main term, and the main generators are a midpoint rule of
    the support integral: with a 5 ms motor lag held at 1 kHz, 4 pieces per hold give supports
    within 1.3 % of 16 pieces' (0.02 % without the lag).

    Parameters
    ----------
    A_c, A_h : array_like, shape (n, n)
        As for :func:`held_flow`.
    E_c : array_like, shape (n, m) or (n,)
        Disturbance input matrix.
    dbar : float or array_like, shape (m,)
        Bound of each channel (``>= 0``): its constant bound, or the sawtooth's height.
    period : float
        The law's sample period, s.
    tau : float
        Time from the sample at 0, s (``>= 0``; 0 gives the origin).
    sawtooth : bool, optional
        The sawtooth bound above (default: the constant bound).
    pieces : int, optional
        Pieces per hold (default :data:`HOLD_PIECES`); a partial last hold gets as many.

    Returns
    -------
    Zonotope
        Centre 0, in state coordinates: the holds' main generators moved by the later holds'
        flow, and one generator per coordinate of the summed remainder box (zero ones dropped).

    Raises
    ------
    ConfigError
        On shapes that do not match, non-finite entries, a negative ``dbar``, ``period <= 0``,
        ``tau < 0`` or ``pieces < 1``.
    """
    Ac, Ah, period, tau = _checked(A_c, A_h, period, tau)
    n = Ac.shape[0]
    E = _input_matrix(E_c, n)
    if isinstance(pieces, bool) or int(pieces) != pieces or int(pieces) < 1:
        raise ConfigError(f"pieces must be an integer >= 1, got {pieces!r}")
    m, r = _holds(period, tau)
    if m == 0 and r == 0.0:
        return Zonotope.origin(n)
    G = _generator(Ac, Ah)
    E2 = np.vstack([E, np.zeros_like(E)])
    saw = period if sawtooth else None

    def one_hold(length: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        gens, box = _sampled_parts(G, E2, dbar, length, int(pieces), saw)
        return gens[:n], box[:n]  # x_j does not move inside a hold: its rows are 0

    blocks: list[NDArray[np.float64]] = []
    box = np.zeros(n)
    if r > 0.0:
        gens, b = one_hold(r)
        blocks.append(gens)
        box += b
    if m:
        full, b_full = one_hold(period)
        step = _piece(G, n, period)
        later = _piece(G, n, r) if r > 0.0 else np.eye(n)
        # The last whole hold is moved by the partial piece only; each earlier one by one more hold.
        for _ in range(m):
            blocks.append(matmul(later, full))
            box += matmul(np.abs(later), b_full)
            later = matmul(later, step)
    generators = np.hstack(blocks)
    generators = generators[:, np.any(generators != 0.0, axis=0)]
    keep = box > 0.0
    return Zonotope(np.zeros(n), np.hstack([generators, np.diag(box)[:, keep]]))
