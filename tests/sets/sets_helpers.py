"""Shared checks for the tests of refgov.core.sets: invariance by LP, sampling, simulation."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from refgov.core.sets import Polyhedron
from refgov.core.sets.lp import maximise_each

#: Absolute tolerance of the invariance and trajectory checks (normalised rows).
CHECK_ATOL = 1e-7


def random_stable_matrix(rng: np.random.Generator, n: int, radius: float) -> NDArray[np.float64]:
    """A random real n x n matrix with spectral radius ``radius``."""
    M = rng.standard_normal((n, n))
    return radius * M / np.max(np.abs(np.linalg.eigvals(M)))


def symmetric_constraints(
    rng: np.random.Generator, n: int, m: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``m`` random directions and their negatives, with random positive bounds."""
    D = rng.standard_normal((m, n))
    H = np.vstack([D, -D])
    h = rng.uniform(0.5, 2.0, size=2 * m)
    return H, h


def max_invariance_violation(poly: Polyhedron, A: NDArray[np.float64]) -> float:
    """``max_i (max_{x in P} H_i A x - h_i)`` by LP: <= 0 iff ``A P`` is inside ``P``."""
    results = maximise_each(poly.H @ A, poly.H, poly.h)
    values = np.array([r.value for r in results])
    return float(np.max(values - poly.h))


def hit_and_run(
    poly: Polyhedron, rng: np.random.Generator, count: int, thin: int = 5
) -> NDArray[np.float64]:
    """``count`` points of a bounded polyhedron by hit-and-run from its Chebyshev centre."""
    x, _ = poly.chebyshev_centre()
    out = []
    for _ in range(count * thin):
        d = rng.standard_normal(poly.dim)
        d /= np.linalg.norm(d)
        slope = poly.H @ d
        slack = poly.h - poly.H @ x
        with np.errstate(divide="ignore"):
            ratios = slack / slope
        t_hi = np.min(ratios[slope > 0])
        t_lo = np.max(ratios[slope < 0])
        x = x + rng.uniform(t_lo, t_hi) * d
        out.append(x.copy())
    return np.asarray(out[thin - 1 :: thin])


def max_trajectory_violation(
    A: NDArray[np.float64],
    H: NDArray[np.float64],
    h: NDArray[np.float64],
    x0: NDArray[np.float64],
    steps: int,
) -> float:
    """Largest normalised violation of ``H x(k) <= h``, k = 0..steps, from each row of ``x0``."""
    norms = np.linalg.norm(H, axis=1)
    Hn, hn = H / norms[:, None], h / norms
    x = np.atleast_2d(x0).copy()
    worst = -np.inf
    for _ in range(steps + 1):
        worst = max(worst, float(np.max(x @ Hn.T - hn)))
        x = x @ A.T
    return worst


def lightly_damped_matrix(rng: np.random.Generator, n: int, radius: float) -> NDArray[np.float64]:
    """A random n x n (n even) matrix similar to n/2 slow rotations of modulus <= ``radius``.

    Lightly damped oscillators need many steps to be finitely determined (large t*).
    """
    import scipy.linalg

    blocks = []
    for _ in range(n // 2):
        theta = rng.uniform(0.05, 0.5)
        r = radius * rng.uniform(0.97, 1.0)
        c, s = np.cos(theta), np.sin(theta)
        blocks.append(r * np.array([[c, -s], [s, c]]))
    T = rng.standard_normal((n, n))
    return T @ scipy.linalg.block_diag(*blocks) @ np.linalg.inv(T)
