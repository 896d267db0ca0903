"""Discrete-time linear systems: from arrays or python-control ``StateSpace``, ZOH, stability.

The set computations and the governors work on a discrete-time state matrix ``A`` (the system
``z+ = A z``). :func:`as_discrete_matrix` takes it from a plain array or from a python-control
``StateSpace`` with ``dt > 0``; python-control is imported lazily and is never required.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from refgov.base import constants
from refgov.base.errors import ConfigError
from refgov.core.reproducible import expm

__all__ = [
    "as_discrete_matrix",
    "is_schur_stable",
    "state_matrix",
    "spectral_radius",
    "zoh_discretise",
]


def _looks_like_statespace(system: Any) -> bool:
    """Whether ``system`` is a python-control state-space object (without importing control)."""
    module = type(system).__module__ or ""
    return module.split(".")[0] == "control" and all(
        hasattr(system, attribute) for attribute in ("A", "B", "dt")
    )


def _square_finite(matrix: Any, name: str) -> np.ndarray:
    """Return ``matrix`` as a float 2-D square array or raise :class:`ConfigError`."""
    try:
        array = np.array(matrix, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{name} must be a real square matrix: {exc}") from exc
    if array.ndim != 2 or array.shape[0] != array.shape[1] or array.shape[0] == 0:
        raise ConfigError(f"{name} must be a non-empty square matrix, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ConfigError(f"{name} has non-finite entries")
    return array


def as_discrete_matrix(system: Any) -> np.ndarray:
    """Return the state matrix of a discrete-time linear system ``z+ = A z``.

    Parameters
    ----------
    system : array_like or control.StateSpace
        A square matrix (read as the discrete-time ``A``), or a python-control ``StateSpace``
        whose sampling time ``dt`` is positive (or ``True``: discrete with unspecified period).

    Returns
    -------
    numpy.ndarray
        A new float array of shape ``(n, n)``.

    Raises
    ------
    ConfigError
        If the matrix is not square and finite, or the ``StateSpace`` is continuous-time
        (``dt == 0``) or has an unspecified time base (``dt is None``).
    """
    if _looks_like_statespace(system):
        dt = system.dt
        if dt is None or dt is False or (dt is not True and not float(dt) > 0.0):
            raise ConfigError(
                f"a discrete-time StateSpace (dt > 0) is required, got dt={dt!r}; "
                "discretise a continuous-time system first (e.g. zoh_discretise)"
            )
        return _square_finite(system.A, "StateSpace.A")
    return _square_finite(system, "A")


def state_matrix(system: Any, continuous: bool = False) -> np.ndarray:
    """The state matrix of an array or a python-control ``StateSpace``, as a float array.

    Unlike :func:`as_discrete_matrix` the shape is not checked (callers that know the expected
    shape name it in their own message).

    Parameters
    ----------
    system : array_like or control.StateSpace
        A matrix, or a ``StateSpace`` whose ``A`` is taken: discrete-time (``dt > 0``) unless
        ``continuous``, then continuous-time (``dt == 0``).
    continuous : bool, default False
        Whether a continuous-time system is expected.

    Returns
    -------
    numpy.ndarray
        A new float array.

    Raises
    ------
    ConfigError
        If a ``StateSpace`` has the wrong time base, or the entries are not real numbers.
    """
    if _looks_like_statespace(system):
        if not continuous:
            return as_discrete_matrix(system)
        if system.dt is True or system.dt not in (0, None):
            raise ConfigError(f"a continuous-time StateSpace (dt = 0) is required, got dt={system.dt!r}")
        system = system.A
    try:
        return np.array(system, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigError(
            f"A must be a real matrix or a python-control StateSpace, got {type(system).__name__}"
        ) from exc


def zoh_discretise(
    continuous_a: Any, continuous_b: Any, sample_time: float
) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of ``x' = Ac x + Bc u``.

    Uses one matrix exponential of the augmented matrix: ``expm([[Ac, Bc], [0, 0]] Ts) =
    [[Ad, Bd], [0, I]]``, so ``Ad = e^{Ac Ts}`` and ``Bd = int_0^Ts e^{Ac s} ds Bc``. The
    exponential is :func:`refgov.core.reproducible.expm`: the same bits on every machine, so the
    sets designed from ``Ad`` are too.

    Parameters
    ----------
    continuous_a : array_like, shape (n, n)
        Continuous-time state matrix ``Ac``.
    continuous_b : array_like, shape (n, m) or (n,)
        Continuous-time input matrix ``Bc``; a 1-D array is one input column.
    sample_time : float
        Sampling period ``Ts > 0``.

    Returns
    -------
    Ad : numpy.ndarray, shape (n, n)
    Bd : numpy.ndarray, shape (n, m), or (n,) when ``continuous_b`` was 1-D.

    Raises
    ------
    ConfigError
        On shapes that do not match, non-finite entries or ``sample_time <= 0``.
    """
    a_matrix = _square_finite(continuous_a, "Ac")
    n = a_matrix.shape[0]
    b_array = np.array(continuous_b, dtype=float)
    one_dimensional = b_array.ndim == 1
    b_matrix = b_array.reshape(n, 1) if one_dimensional and b_array.size == n else b_array
    if b_matrix.ndim != 2 or b_matrix.shape[0] != n:
        raise ConfigError(f"Bc must have {n} rows, got shape {b_array.shape}")
    if not np.all(np.isfinite(b_matrix)):
        raise ConfigError("Bc has non-finite entries")
    if not (np.isfinite(sample_time) and sample_time > 0.0):
        raise ConfigError(f"sample time must be positive and finite, got {sample_time!r}")
    m = b_matrix.shape[1]
    augmented = np.zeros((n + m, n + m))
    augmented[:n, :n] = a_matrix
    augmented[:n, n:] = b_matrix
    exponential = expm(augmented * sample_time)
    discrete_a = exponential[:n, :n].copy()
    discrete_b = exponential[:n, n:].copy()
    return discrete_a, (discrete_b[:, 0] if one_dimensional else discrete_b)


def spectral_radius(a_matrix: Any) -> float:
    """Largest modulus of the eigenvalues of a square matrix.

    Parameters
    ----------
    a_matrix : array_like, shape (n, n)

    Returns
    -------
    float
    """
    matrix = _square_finite(a_matrix, "A")
    return float(np.max(np.abs(np.linalg.eigvals(matrix))))


def is_schur_stable(a_matrix: Any) -> bool:
    """Whether ``z+ = A z`` is Schur stable: spectral radius below ``constants.SCHUR_MARGIN``.

    Parameters
    ----------
    a_matrix : array_like, shape (n, n)

    Returns
    -------
    bool
    """
    return spectral_radius(a_matrix) < constants.SCHUR_MARGIN
