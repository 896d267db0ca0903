"""Plants flown by the PX4-style cascade (docs/px4-cascade.md): its design model, and the rigid body.

The state both return at each sample ``Ts`` is the cascade's own, per horizontal axis
``[x, v, xi_v, angle, rate, xi_w]`` (world position and velocity, the velocity loop's integrator,
pitch or roll, the body rate, the rate loop's integrator):
``s = [x, v_x, xi_vx, theta, q, xi_q, y, v_y, xi_vy, phi, p, xi_p]`` (12,), SI and rad. The
input held over a sample is the position setpoint ``r = (x_sp, y_sp)``.

- :class:`Px4DesignPlant` advances the linearised cascade exactly (the design model of
  :func:`refgov.quadrotor.px4_cascade.px4_loop` in world coordinates).
- :class:`Px4NonlinearPlant` (:mod:`refgov.flight.plants.px4_rigid`) flies the rigid body with
  PX4's cascade as PX4 implements it.
"""

from __future__ import annotations

import numpy as np

from refgov.base.errors import ConfigError
from refgov.core.polynomials import Polynomial
from refgov.core.systems import zoh_discretise
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.px4_cascade import Px4Gains, axis_loops, px4_loop

__all__ = ["PX4_PLANT_STATE", "Px4DesignPlant", "px4_design_state"]

#: Names of the state the PX4 plants return.
PX4_PLANT_STATE: tuple[str, ...] = (
    "x", "v_x", "xi_vx", "theta", "q", "xi_q", "y", "v_y", "xi_vy", "phi", "p", "xi_p",
)


def px4_design_state(s: np.ndarray, r_prev: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The design state ``z`` (14,) of plant state ``s`` (..., 12) with the setpoint ``r`` applied
    after ``r_prev`` (each (..., 2)): ``e = x - r_prev``, ``Delta = r - r_prev`` per axis.

    Parameters
    ----------
    s : ndarray, shape (..., 12)
    r_prev, r : ndarray, shape (..., 2)

    Returns
    -------
    ndarray, shape (..., 14)
    """
    s = np.asarray(s, dtype=float)
    r_prev = np.asarray(r_prev, dtype=float)
    r = np.asarray(r, dtype=float)
    z = np.zeros(s.shape[:-1] + (14,))
    for axis in (0, 1):
        z[..., 7 * axis:7 * axis + 6] = s[..., 6 * axis:6 * axis + 6]
        z[..., 7 * axis] -= r_prev[..., axis]
        z[..., 7 * axis + 6] = r[..., axis] - r_prev[..., axis]
    return z


class Px4DesignPlant:
    """The linearised cascade advanced exactly: the governor's own model, in world coordinates.

    Parameters
    ----------
    params : QuadrotorParameters
    gains : Px4Gains

    Attributes
    ----------
    name : str
        ``"design"``.
    """

    name = "design"

    def __init__(self, params: QuadrotorParameters, gains: Px4Gains) -> None:
        self.params = params
        self.gains = gains
        loop = px4_loop(params, gains)
        self._thrust = Polynomial(loop.thrust_coefficients, loop.thrust_exponents)
        self._axes = axis_loops(params, gains)
        self._zoh = [zoh_discretise(a.inner, a.inner_input, params.Ts) for a in self._axes]
        self._s = np.zeros(12)

    def reset(self, s0: np.ndarray) -> np.ndarray:
        """Start at ``s0`` (12,)."""
        s0 = np.asarray(s0, dtype=float)
        if s0.shape != (12,) or not np.all(np.isfinite(s0)):
            raise ConfigError(f"'s0' must be 12 finite numbers, got shape {s0.shape}.")
        self._s = s0.copy()
        return self._s.copy()

    def advance(self, r: np.ndarray) -> np.ndarray:
        """One sample ``Ts`` with the setpoint ``r`` (2,) held: PX4's position and velocity update
        at the sample, the attitude and rate loops exact in between."""
        g = self.gains
        Ts = self.params.Ts
        out = np.empty(12)
        for axis, (loop, (Phi, Gam)) in enumerate(zip(self._axes, self._zoh)):
            x, v, xi_v, a, w, xi_w = self._s[6 * axis:6 * axis + 6]
            c = np.array([x - r[axis], v, xi_v, a, w, xi_w])
            angle_sp = float(loop.angle_sp @ c)
            v_sp = -g["MPC_XY_P"] * c[0]
            inner = Phi @ c[[0, 1, 3, 4, 5]] + Gam[:, 0] * angle_sp
            out[6 * axis:6 * axis + 6] = (inner[0] + r[axis], inner[1],
                                          xi_v + g["MPC_XY_VEL_I_ACC"] * Ts * (v_sp - v),
                                          inner[2], inner[3], inner[4])
        self._s = out
        return out.copy()

    def intersample_excess(self, S: np.ndarray, R: np.ndarray, points: int = 10) -> np.ndarray:
        """The largest envelope excess between each sample and the next, at ``points`` instants
        ``j Ts / points`` (``j = 1 .. points - 1``): the attitude and rate loops' exact motion
        with the angle setpoint held, the torques ``J w'`` and the collective of the design.

        Returns
        -------
        ndarray, shape (N,)
            ``-inf`` for the last sample (nothing flown after it).
        """
        from refgov.quadrotor.thrust import envelope_excess, mixing_matrix

        S = np.asarray(S, dtype=float)
        R = np.asarray(R, dtype=float)
        p = self.params
        Minv = np.linalg.inv(mixing_matrix(p))
        J = (p.J_yy, p.J_xx)
        out = np.full(S.shape[0], -np.inf)
        C = np.empty((S.shape[0], 2, 5))
        sp = np.empty((S.shape[0], 2))
        for axis, loop in enumerate(self._axes):
            X = S[:, 6 * axis:6 * axis + 6].copy()
            X[:, 0] -= R[:, axis]
            sp[:, axis] = X @ loop.angle_sp
            C[:, axis] = X[:, [0, 1, 3, 4, 5]]
        for j in range(1, points):
            angles, torques = np.empty((S.shape[0], 2)), np.empty((S.shape[0], 2))
            for axis, loop in enumerate(self._axes):
                Phi, Gam = zoh_discretise(loop.inner, loop.inner_input, j * p.Ts / points)
                W = C[:, axis] @ Phi.T + sp[:, axis:axis + 1] * Gam[:, 0]
                angles[:, axis] = W[:, 2]
                torques[:, axis] = J[axis] * (W @ loop.inner[3] + loop.inner_input[3, 0] * sp[:, axis])
            theta, phi = angles[:, 0], angles[:, 1]
            wrench = np.column_stack([p.m * p.g * (1 + 0.5 * theta**2 + 0.5 * phi**2), torques[:, 1],
                                      torques[:, 0], np.zeros(S.shape[0])])
            excess = envelope_excess(p, wrench @ Minv.T, theta, phi)
            out[:-1] = np.maximum(out[:-1], excess[:-1])
        return out

    def thrusts(self, S: np.ndarray, R: np.ndarray) -> np.ndarray:
        """Rotor thrusts at the samples (the design's polynomial), N: ``S`` (N, 12), ``R`` (N, 2)
        the setpoints applied from them.

        Returns
        -------
        ndarray, shape (N, 4)
        """
        R = np.asarray(R, dtype=float)
        return self._thrust(px4_design_state(S, R, R))
