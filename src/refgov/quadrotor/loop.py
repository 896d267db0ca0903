"""The closed loop a design is computed for: the seam between a vehicle's controller and the sets.

A :class:`ClosedLoop` is everything :func:`refgov.quadrotor.design.compute_envelope_design` needs
from a controller: the discrete design model ``z(k+1) = A z(k)`` (the reference coordinates
included, with their fallback ``v+ = decay v``), the rotor thrusts as polynomials over ``z``
(Eq. 34's role), the rows of the linear constraints of ``O_inf,Z1`` and the names of ``z``.
Two controllers provide one:

- :func:`paper_loop`: the paper's velocity loops (Eqs. 20, 31, 35-36), ``z`` of 8 coordinates;
- :func:`refgov.quadrotor.px4_cascade.px4_loop`: a PX4-style multicopter cascade linearised at
  hover, ``z`` of 14 (docs/px4-cascade.md).

The sets themselves (lifting, MOAS) never learn which controller they were given.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from refgov.quadrotor.parameters import QuadrotorParameters

__all__ = ["ClosedLoop", "paper_loop"]


@dataclass(frozen=True)
class ClosedLoop:
    """A controller's closed loop as the design takes it.

    Attributes
    ----------
    name : str
        ``"paper"`` or ``"px4"``.
    dynamics : ndarray, shape (n, n)
        The discrete design model ``z(k+1) = A z(k)`` over one sample ``Ts``.
    reference_index : tuple of int
        Positions of the governed reference's coordinates in ``z``.
    decay : tuple of float
        The fallback ``v+ = decay v`` of each reference coordinate (the dynamics hold it).
    thrust_coefficients : ndarray, shape (4, K)
    thrust_exponents : ndarray of int, shape (K, n)
        Each rotor thrust ``T_i(z) = sum_k c[i, k] prod_j z_j ** e[k, j]``, N.
    linear_H : ndarray, shape (r, n)
    linear_h : ndarray, shape (r,)
        The linear constraint rows of ``O_inf,Z1`` (angles, tilt, torques, ...).
    state_names : tuple of str
        The names of ``z``'s coordinates.
    fingerprint : str
        What identifies the controller in cache keys and ``sets.npz`` ("" for the paper's, whose
        keys predate this object and stay as they were).
    """

    name: str
    dynamics: np.ndarray = field(repr=False)
    reference_index: tuple[int, ...]
    decay: tuple[float, ...]
    thrust_coefficients: np.ndarray = field(repr=False)
    thrust_exponents: np.ndarray = field(repr=False)
    linear_H: np.ndarray = field(repr=False)
    linear_h: np.ndarray = field(repr=False)
    state_names: tuple[str, ...]
    fingerprint: str = ""

    @property
    def n(self) -> int:
        """The number of coordinates of ``z``."""
        return int(self.dynamics.shape[0])


def paper_loop(params: QuadrotorParameters) -> ClosedLoop:
    """The paper's closed loop: :func:`refgov.quadrotor.closed_loop.design_system` (Eqs. 35-36),
    the rotor thrusts of Eq. (34) and the rows of :func:`refgov.quadrotor.design.linear_constraint_rows`.

    Parameters
    ----------
    params : QuadrotorParameters

    Returns
    -------
    ClosedLoop
    """
    from refgov.quadrotor.closed_loop import design_system
    from refgov.quadrotor.design import REFERENCE_INDEX, STATE_NAMES, linear_constraint_rows
    from refgov.quadrotor.thrust import rotor_thrust_polynomials

    coeffs, exps = rotor_thrust_polynomials(params)
    H1, h1 = linear_constraint_rows(params)
    return ClosedLoop(
        name="paper", dynamics=design_system(params), reference_index=REFERENCE_INDEX,
        decay=(params.decay_factor,) * len(REFERENCE_INDEX), thrust_coefficients=coeffs,
        thrust_exponents=np.asarray(exps), linear_H=H1, linear_h=h1, state_names=STATE_NAMES,
    )
