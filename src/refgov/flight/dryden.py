"""The Dryden gust model of MIL-HDBK-1797 (low altitude): scale length, intensity, filters, sampling.

The numbers of the handbook's low-altitude model (the scale length and RMS as functions of the
altitude, the W20 of light, moderate and severe turbulence), the filters of the longitudinal and
lateral gusts as state-space systems, their exact discretisation over one sample (covariance
included), and the sampling of a filter started in its stationary law. :class:`DrydenWind`
(:mod:`refgov.flight.wind`) draws its gusts through these.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from types import MappingProxyType

import numpy as np
import scipy.linalg

from refgov.base.constants import FOOT_M, KNOT_MPS
from refgov.base.errors import ConfigError
from refgov.quadrotor.wind_spec import _real

__all__ = [
    "DRYDEN_W20_MPS",
    "dryden_scale_length",
    "dryden_intensity",
    "dryden_state_space",
    "exact_discretisation",
]

#: Wind speed at 20 ft, W20, of MIL-HDBK-1797's light / moderate / severe turbulence, m/s.
DRYDEN_W20_MPS: Mapping[str, float] = MappingProxyType(
    {"light": 15.0 * KNOT_MPS, "moderate": 30.0 * KNOT_MPS, "severe": 45.0 * KNOT_MPS}
)

# MIL-HDBK-1797 (MIL-F-8785C) low-altitude model, h in ft: L_u = h / (a + b h)^1.2 and
# sigma_u = sigma_w / (a + b h)^0.4 with sigma_w = 0.1 W20; valid for 10 ft <= h <= 1000 ft.
_DRYDEN_A = 0.177
_DRYDEN_B = 0.000823
_DRYDEN_SCALE_EXPONENT = 1.2
_DRYDEN_INTENSITY_EXPONENT = 0.4
_DRYDEN_SIGMA_W_PER_W20 = 0.1
_DRYDEN_MIN_ALTITUDE_FT = 10.0
_DRYDEN_MAX_ALTITUDE_FT = 1000.0


def _altitude_ft(altitude_m: object) -> float:
    h_m = _real("altitude", altitude_m)
    h_ft = h_m / FOOT_M
    if not (_DRYDEN_MIN_ALTITUDE_FT <= h_ft <= _DRYDEN_MAX_ALTITUDE_FT):
        low, high = _DRYDEN_MIN_ALTITUDE_FT * FOOT_M, _DRYDEN_MAX_ALTITUDE_FT * FOOT_M
        raise ConfigError(
            f"Wind 'altitude' must lie in the Dryden low-altitude range [{low!r}, {high!r}] m "
            f"(10 to 1000 ft), got {h_m!r}."
        )
    return h_ft


def dryden_scale_length(altitude_m: float) -> float:
    """Longitudinal and lateral scale length ``L_u = L_v`` of the low-altitude Dryden model, m.

    ``L_u = h / (0.177 + 0.000823 h)^1.2`` with ``h`` in ft (MIL-HDBK-1797, MIL-F-8785C), for
    10 ft <= h <= 1000 ft; converted with 1 ft = 0.3048 m exactly.

    Parameters
    ----------
    altitude_m : float
        Height above ground, m (3.048 to 304.8).
    """
    h_ft = _altitude_ft(altitude_m)
    return h_ft / (_DRYDEN_A + _DRYDEN_B * h_ft) ** _DRYDEN_SCALE_EXPONENT * FOOT_M


def dryden_intensity(w20_mps: float, altitude_m: float) -> float:
    """Longitudinal (= lateral) turbulence intensity ``sigma_u`` of the low-altitude model, m/s.

    ``sigma_w = 0.1 W20`` and ``sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4`` with
    ``h`` in ft (MIL-HDBK-1797). W20 is the wind speed at 20 ft: see :data:`DRYDEN_W20_MPS` for
    light, moderate and severe turbulence. The result is the SIGMA of a ``dryden:`` spec.

    Parameters
    ----------
    w20_mps : float
        Wind speed at 20 ft, m/s (>= 0).
    altitude_m : float
        Height above ground, m (3.048 to 304.8).
    """
    w20 = _real("w20", w20_mps)
    if w20 < 0.0:
        raise ConfigError(f"Dryden 'w20' must be >= 0 m/s, got {w20!r}.")
    h_ft = _altitude_ft(altitude_m)
    return _DRYDEN_SIGMA_W_PER_W20 * w20 / (_DRYDEN_A + _DRYDEN_B * h_ft) ** _DRYDEN_INTENSITY_EXPONENT


def dryden_state_space(sigma: float, scale_length: float, airspeed: float) -> tuple[
    tuple[np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]
]:
    """State-space realisations ``(A, B, C)`` of the longitudinal and lateral Dryden filters.

    With ``tau = L / V``:

    - ``H_u(s) = sigma sqrt(2 L / (pi V)) / (1 + tau s)``,
    - ``H_v(s) = sigma sqrt(L / (pi V)) (1 + sqrt(3) tau s) / (1 + tau s)^2``.

    Normalisation: the handbook's spectra ``Phi(omega) = |H(j omega)|^2`` integrate to
    ``int_0^inf Phi d omega = sigma^2``. White noise ``n`` of unit intensity
    (``E[n(t) n(s)] = delta(t - s)``) through ``H`` has variance ``(1/2pi) int_{-inf}^{inf}
    |H|^2 d omega = sigma^2 / pi``, not ``sigma^2``; so the realisations returned here are of
    ``sqrt(pi) H``, and unit-intensity noise through them has RMS ``sigma`` exactly (the
    handbook's spectrum corresponds to noise of intensity pi).

    The lateral filter is realised as the cascade ``x1 = k/(1 + tau s) n``,
    ``x2 = x1/(1 + tau s)``, ``y = sqrt(3) x1 + (1 - sqrt(3)) x2``, since
    ``(1 + sqrt(3) tau s) / (1 + tau s)^2 = sqrt(3)/(1 + tau s) + (1 - sqrt(3))/(1 + tau s)^2``.

    Parameters
    ----------
    sigma : float
        RMS of the output, m/s (>= 0).
    scale_length : float
        L, m (> 0).
    airspeed : float
        V, m/s (> 0).

    Returns
    -------
    (A_u, B_u, C_u), (A_v, B_v, C_v)
        Arrays of shapes (1, 1), (1, 1), (1,) and (2, 2), (2, 1), (2,); ``x' = A x + B n``,
        ``gust = C x``, ``n`` unit-intensity white noise.
    """
    tau = scale_length / airspeed
    gain_u = sigma * math.sqrt(2.0 * tau / math.pi)  # sigma sqrt(2 L / (pi V))
    gain_v = sigma * math.sqrt(tau / math.pi)  # sigma sqrt(L / (pi V))
    root_pi = math.sqrt(math.pi)
    lon = (np.array([[-1.0 / tau]]), np.array([[root_pi * gain_u / tau]]), np.array([1.0]))
    lat = (
        np.array([[-1.0 / tau, 0.0], [1.0 / tau, -1.0 / tau]]),
        np.array([[root_pi * gain_v / tau], [0.0]]),
        np.array([math.sqrt(3.0), 1.0 - math.sqrt(3.0)]),
    )
    return lon, lat


def exact_discretisation(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact sampling of ``x' = A x + B n`` (n unit-intensity white noise) with step ``dt``.

    ``x[k+1] = Ad x[k] + w[k]`` with ``Ad = e^{A dt}`` and ``w[k] ~ N(0, Qd)`` independent,
    ``Qd = int_0^dt e^{A s} B B^T e^{A^T s} ds``, both from one matrix exponential (Van Loan,
    1978): ``F = expm([[-A, B B^T], [0, A^T]] h)``, ``Ad = F22^T``, ``Qd = Ad F12``. The block
    ``e^{-A h}`` grows like ``e^{h |A|}``, so for a long step the exponential is taken over
    ``h = dt / 2^j`` with ``h |A|_1 <= 1`` and doubled ``j`` times, exactly:
    ``Ad(2h) = Ad(h)^2``, ``Qd(2h) = Ad(h) Qd(h) Ad(h)^T + Qd(h)`` (the noise of the first half
    propagated through the second, plus the second's own). The sampled sequence has exactly the
    joint distribution of the continuous process at the grid instants.

    Returns
    -------
    Ad, Qd : ndarray
        Shapes (n, n); ``Qd`` symmetrised.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    n = A.shape[0]
    norm = float(np.abs(A).sum(axis=0).max()) * dt
    doublings = max(0, math.ceil(math.log2(norm))) if norm > 1.0 else 0
    h = dt / 2.0**doublings
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A
    M[:n, n:] = B @ B.T
    M[n:, n:] = A.T
    F = scipy.linalg.expm(M * h)
    Ad = F[n:, n:].T
    Qd = Ad @ F[:n, n:]
    for _ in range(doublings):
        Qd = Ad @ Qd @ Ad.T + Qd
        Ad = Ad @ Ad
    return Ad, 0.5 * (Qd + Qd.T)


def _psd_factor(S: np.ndarray) -> np.ndarray:
    """``G`` with ``G G^T = S`` for a symmetric positive semi-definite ``S`` (eigenvalues < 0 from
    rounding are set to 0)."""
    eigval, eigvec = np.linalg.eigh(0.5 * (S + S.T))
    return eigvec * np.sqrt(np.clip(eigval, 0.0, None))


@functools.lru_cache(maxsize=64)
def _discrete_filters(sigma: float, scale_length: float, airspeed: float, dt: float) -> tuple[
    tuple[tuple[tuple[float, ...], ...], np.ndarray, np.ndarray, tuple[float, ...]], ...
]:
    """Per Dryden filter (u, then v): ``Ad`` (rows, as floats), the factors ``G_P`` and ``G_Q``
    (``G G^T`` = the stationary covariance P, the step covariance Qd) and ``C``. Cached: every
    seed of the same model and step shares them (the matrix exponential dominates a short run)."""
    out = []
    for A, B, C in dryden_state_space(sigma, scale_length, airspeed):
        Ad, Qd = exact_discretisation(A, B, dt)
        P = scipy.linalg.solve_discrete_lyapunov(Ad, Qd)  # Ad P Ad^T - P + Qd = 0
        factors = [_psd_factor(P), _psd_factor(Qd)]
        for factor in factors:
            factor.setflags(write=False)
        rows = tuple(tuple(float(v) for v in row) for row in Ad)
        out.append((rows, factors[0], factors[1], tuple(float(v) for v in C)))
    return tuple(out)


def _sample_filter(rows: tuple[tuple[float, ...], ...], factor_P: np.ndarray, factor_Q: np.ndarray,
                   c: tuple[float, ...], n_points: int, rng: np.random.Generator) -> np.ndarray:
    """Filter output at ``k dt``, ``k = 0 .. n_points - 1``, started in its stationary law:
    ``x[0] ~ N(0, P)``, ``x[k+1] = Ad x[k] + w[k]``, ``w[k] ~ N(0, Qd)``, output ``C x[k]``."""
    n = len(rows)
    state = (factor_P @ rng.standard_normal(n)).tolist()
    noise = (rng.standard_normal((n_points - 1, n)) @ factor_Q.T).tolist()
    out = np.empty(n_points)
    out[0] = sum(ci * si for ci, si in zip(c, state))
    for k in range(n_points - 1):  # a scalar loop (n <= 2 states)
        state = [sum(r * s for r, s in zip(row, state)) + wi for row, wi in zip(rows, noise[k])]
        out[k + 1] = sum(ci * si for ci, si in zip(c, state))
    return out
