"""Item 1's third route, measured on the bound: a design model driven by the virtual horizontal
acceleration ``mu_h = c n_h`` against the tilt loop's (``t`` the input, ``c n_z = g + (K v)_z + a_z``).

With the tilt loop the velocity residual is ``t ((K v)_z + a_z) - (K v)_h + d v + (K w)_h - d w``
(refgov.quadrotor.tilt_mismatch). Driven by ``mu_h`` itself the thrust's horizontal part is the input,
so the residual loses ``t ((K v)_z + a_z)`` and keeps the drag rotated by the attitude; the exact
linearisation leaves no attitude-tracking error (``|w| = |mu_d| sin(eps)`` with ``eps = 0``). The price
is the tilt row: ``|mu_h| <= (g + c_min) tan(25 deg)`` must hold for the smallest collective the loop
can have, ``g - sup|(K v)_z + a_z|``, so the envelope shrinks by ``sup|(K v)_z + a_z| / g``.

This script evaluates both residual bounds with the same interval arithmetic over the same region
(the library's ``tilt_bounds`` with ``a_z`` and the vertical drag removed from the velocity terms,
by computing them here), at the default 25 deg, 75 and 90 deg/s, speed rows 3 m/s and 2 m/s of wind,
continuous loop. Run: ``PYTHONPATH=src python research/issue-23/virtual_accel.py``.
"""

from __future__ import annotations

import json

import numpy as np

from refgov.quadrotor import tilt_mismatch as tm
from refgov.quadrotor.mismatch import MismatchRegion, yaw_altitude_bounds
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.robust_tilt import tilt_gains


def measure(rate_deg_s: float) -> dict:
    """Both residual bounds and the collective's share at one rate limit (module docstring)."""
    p = QuadrotorParameters()
    omega, wind, speeds = np.radians(rate_deg_s), (2.0, 2.0), (3.03, 3.03)
    gains = tilt_gains()
    tilt = tm.tilt_bounds(p, omega, wind, speeds, gains)
    widen = 1.0 + 1e-6
    region = MismatchRegion(theta=p.theta_max * widen, phi=p.phi_max * widen, rate=omega * widen,
                            coning=omega * np.sin(p.phi_max) * widen, vx=speeds[0], vy=speeds[1],
                            wind=wind)
    region = yaw_altitude_bounds(p, gains, region)
    cells = tm._cell_kinematics(region, tm.ANGLE_PIECES)
    b1, b2 = cells.b1, cells.b2

    def K(a: int, b: int):  # noqa: ANN202
        return p.d_x * (b1[a] * b1[b]) + p.d_y * (b2[a] * b2[b])

    V, Wd = (region.vx, region.vy, region.vz), (wind[0], wind[1], 0.0)

    def affine(coefs, bound):  # noqa: ANN001, ANN202
        return sum(c.magnitude() * b for c, b in zip(coefs, bound))

    e = lambda i, j: 1.0 if i == j else 0.0  # noqa: E731
    Kz, Kx, Ky = ([K(a, j) for j in range(3)] for a in (2, 0, 1))
    # mu_h as the input: the residual is the rotated drag less the design model's d v (and d w)
    vx_mu = float(np.max(affine([-Kx[j] + p.d_x * e(0, j) for j in range(3)], V)
                         + affine([Kx[j] - p.d_x * e(0, j) for j in range(3)], Wd)))
    vy_mu = float(np.max(affine([-Ky[j] + p.d_y * e(1, j) for j in range(3)], V)
                         + affine([Ky[j] - p.d_y * e(1, j) for j in range(3)], Wd)))
    # the smallest collective's share of g: (K v)_z + a_z at its worst over the region
    vertical = float(np.max(affine([Kz[j] for j in range(3)], V))) + region.az
    return {
        "rate_max_deg_s": rate_deg_s,
        "region": {"psi": round(region.psi, 4), "r": round(region.r, 4), "v_z": round(region.vz, 4),
                   "a_z": round(region.az, 4)},
        "tilt loop: velocity residual, m/s^2": [round(tilt.vx, 3), round(tilt.vy, 3)],
        "virtual acceleration: velocity residual, m/s^2": [round(vx_mu, 3), round(vy_mu, 3)],
        "virtual acceleration: sup|(K v)_z + a_z|, m/s^2": round(vertical, 3),
        "virtual acceleration: the tilt row's share lost": round(vertical / p.g, 3),
    }


def main() -> None:
    for rate in (75.0, 90.0):
        print(json.dumps(measure(rate)))


if __name__ == "__main__":
    main()
