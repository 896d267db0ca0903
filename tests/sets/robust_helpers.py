"""Brute-force tools for the robust-set tests: zonotope corners, disturbed trajectories."""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import NDArray

from refgov.core.sets import Polyhedron
from refgov.core.sets.lp import maximise
from refgov.core.sets.zonotope import Zonotope

#: Tolerance of membership and constraint checks along simulated trajectories (normalised rows).
TRAJECTORY_TOL = 1e-9


def corners(Z: Zonotope) -> NDArray[np.float64]:
    """``c + G s`` for every sign vector ``s`` in ``{-1, 1}^p`` (a superset of the vertices)."""
    p = Z.n_generators
    if p == 0:
        return Z.center[None, :].copy()
    signs = np.array(list(itertools.product([-1.0, 1.0], repeat=p)))
    return Z.center[None, :] + signs @ Z.generators.T


def sample_zonotope(Z: Zonotope, rng: np.random.Generator, count: int) -> NDArray[np.float64]:
    """``count`` points ``c + G u`` with ``u`` uniform in the unit box."""
    u = rng.uniform(-1.0, 1.0, size=(count, Z.n_generators))
    return Z.center[None, :] + u @ Z.generators.T


def random_zonotope(rng: np.random.Generator, dim: int, generators: int,
                    centered: bool = True) -> Zonotope:
    centre = np.zeros(dim) if centered else rng.standard_normal(dim)
    return Zonotope(centre, rng.standard_normal((dim, generators)))


def brute_support_sum(A: NDArray[np.float64], E: NDArray[np.float64], W: Zonotope,
                      c: NDArray[np.float64], steps: int) -> NDArray[np.float64]:
    """``sum_(j<k) max_(w corner of W) c A^j E w`` for k = 0..steps (vertex enumeration)."""
    V = corners(W) @ E.T  # (V, n): the corners of E W
    total = np.zeros(steps + 1)
    row = np.asarray(c, dtype=float).copy()
    for j in range(steps):
        total[j + 1] = total[j] + np.max(V @ row)
        row = row @ A
    return total


def lp_vertices(poly: Polyhedron, rng: np.random.Generator, count: int) -> NDArray[np.float64]:
    """Maximisers of random directions: boundary points (vertices) of a bounded polyhedron."""
    out = []
    for _ in range(count):
        res = maximise(rng.standard_normal(poly.dim), poly.H, poly.h)
        out.append(res.x)
    return np.asarray(out)


def worst_row(poly: Polyhedron, X: NDArray[np.float64]) -> NDArray[np.float64]:
    """``max_i (H_i x - h_i)`` for each row of ``X`` (rows of ``poly`` are normalised)."""
    return np.max(X @ poly.H.T - poly.h, axis=-1)


def disturbance_sequences(
    W: Zonotope, rng: np.random.Generator, kind: str, steps: int, count: int
) -> NDArray[np.float64] | None:
    """``(steps, count, d)`` disturbances: ``"random"`` uniform, ``"vertex"`` random corners.

    ``"greedy"`` returns None: the caller picks a corner per step.
    """
    if kind == "random":
        return np.stack([sample_zonotope(W, rng, count) for _ in range(steps)])
    if kind == "vertex":
        V = corners(W)
        return V[rng.integers(0, V.shape[0], size=(steps, count))]
    return None
