"""The classic scalar reference governor for constant references.

Gilbert, Kolmanovsky and Tan (1995): for ``x+ = A x + B v`` with the reference held constant,
``O_inf = {(x, v) : H_x x + H_v v <= h}`` is forward invariant for constant ``v``. Each sample the
governor moves ``v = v_prev + kappa (r - v_prev)`` with the largest ``kappa`` in ``[0, 1]`` that
keeps ``(x, v)`` in ``O_inf``; the constraints are linear, so ``kappa`` is closed form.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from refgov.base import constants
from refgov.base.errors import ConfigError
from refgov.core.governors._quadratic import ROOT_SHRINK_START as _ROOT_SHRINK_START
from refgov.core.governors._quadratic import ROUNDOFF_SLACK as _ROUNDOFF_SLACK
from refgov.core.governors.polynomial import GovernorStep, _as_vector, _segment_point, unit_rows

__all__ = ["ScalarReferenceGovernor"]


class ScalarReferenceGovernor:
    """Scalar reference governor over ``[x; v]``.

    Parameters
    ----------
    H : array_like, shape (m, n_state + r)
    h : array_like, shape (m,)
        The invariant set ``{(x, v) : H [x; v] <= h}`` for constant ``v`` (normalised internally).
    n_state : int
        Number of plant states ``x``; the remaining columns are the reference ``v``.
    """

    def __init__(self, H: Any, h: Any, n_state: int) -> None:
        matrix = np.asarray(H, dtype=float)
        if matrix.ndim != 2 or not 0 <= n_state < matrix.shape[1]:
            raise ConfigError(f"need 0 <= n_state < columns of H, got {n_state} and {matrix.shape}")
        self.H, self.h = unit_rows(matrix, h, matrix.shape[1])
        self.n_state = int(n_state)
        self.n_reference = self.H.shape[1] - self.n_state
        self._state_part = np.ascontiguousarray(self.H[:, : self.n_state])
        self._reference_part = np.ascontiguousarray(self.H[:, self.n_state :])

    def _excess(self, x: np.ndarray, v: np.ndarray, allowed: np.ndarray | float) -> float:
        return float(np.max(self._state_part @ x + self._reference_part @ v - self.h - allowed))

    def is_admissible(self, x: Any, v: Any) -> bool:
        """Whether ``(x, v)`` is in the set within ``constants.MEMBERSHIP_TOL``.

        Parameters
        ----------
        x : array_like, shape (n_state,)
            Plant state.
        v : array_like, shape (r,)
            Reference.
        """
        x_array = _as_vector(x, self.n_state, "x")
        v_array = _as_vector(v, self.n_reference, "v")
        return self._excess(x_array, v_array, constants.MEMBERSHIP_TOL) <= 0.0

    def step(self, x: Any, v_prev: Any, v_nom: Any) -> GovernorStep:
        """One update ``v = v_prev + kappa (v_nom - v_prev)``, kappa maximal in ``[0, 1]``.

        The same convention as :meth:`PolynomialReferenceGovernor.step` (whose fallback decays;
        here the reference is held, decay 1). Per row, ``a + kappa b <= 0`` with
        ``a = H_i [x; v_prev] - h_i - level_i`` and ``b = H_v,i (v_nom - v_prev)``; rows with ``b > 0`` bound kappa by ``-a / b``. As in the
        polynomial governor, ``level_i = max(H_i [x; v_prev] - h_i, 0)``: rows are held in the
        true set, or no worse than now if round-off left them marginally outside.

        A missing nominal reference (``v_nom`` None or not finite: a lost link, a failed
        planner) is ``kappa = 0``: the reference is held, ``v = v_prev``.

        Parameters
        ----------
        x : array_like, shape (n_state,)
            Plant state now.
        v_prev : array_like, shape (r,)
            Reference applied at the previous sample.
        v_nom : array_like, shape (r,), or None
            Nominal reference now; None or non-finite entries mean missing (the reference is held).

        Returns
        -------
        GovernorStep
            ``admissible=False`` (and ``kappa = 0``) when ``(x, v_prev)`` is outside the set;
            with a missing reference ``admissible`` is that same test of the held pair.
        """
        x_array = _as_vector(x, self.n_state, "x")
        v_base = _as_vector(v_prev, self.n_reference, "v_prev")
        target = (np.full(self.n_reference, np.nan) if v_nom is None
                  else _as_vector(v_nom, self.n_reference, "v_nom"))
        offset = self._state_part @ x_array + self._reference_part @ v_base - self.h
        if float(np.max(offset)) > constants.MEMBERSHIP_TOL:
            return GovernorStep(v=v_base.copy(), kappa=0.0, admissible=False)
        if not np.all(np.isfinite(target)):
            return GovernorStep(v=v_base.copy(), kappa=0.0, admissible=True)
        level = np.maximum(offset, 0.0)
        direction = target - v_base
        slope = self._reference_part @ direction
        rising = slope > 0.0
        kappa = 1.0
        if np.any(rising):
            bounds = (level - offset)[rising] / slope[rising]
            kappa = min(1.0, max(0.0, float(np.min(bounds))))
        allowed = np.minimum(level + _ROUNDOFF_SLACK, constants.MEMBERSHIP_TOL)
        shrink = _ROOT_SHRINK_START  # guard the round-off of the division
        while kappa > 0.0 and self._excess(
            x_array, _segment_point(v_base, direction, kappa), allowed
        ) > 0.0:
            kappa = kappa * (1.0 - shrink) if shrink < 0.5 else 0.0
            shrink *= 2.0
        return GovernorStep(v=_segment_point(v_base, direction, kappa), kappa=kappa, admissible=True)
