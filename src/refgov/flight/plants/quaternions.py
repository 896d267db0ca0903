"""ZYX Euler angles and unit quaternions ``[x, y, z, w]``, for the plants whose simulators keep a
quaternion (RotorPy, crazyflow): written once, shared by their wrappers (math and NumPy only, so
crazyflow's process imports it as cheaply as the parent)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["native_from_quaternion", "quaternion_xyzw"]


def native_from_quaternion(pos: np.ndarray, vel: np.ndarray, quat: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``[x, y, z, v_x, v_y, v_z, phi, theta, psi, p, q, r]`` (ZYX Euler) from a position, a
    velocity, a quaternion ``[x, y, z, w]`` (normalised here) and the body rates."""
    qx, qy, qz, qw = (float(a) for a in quat)
    n = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    qx, qy, qz, qw = qx / n, qy / n, qz / n, qw / n
    r31 = 2.0 * (qx * qz - qw * qy)
    r32 = 2.0 * (qy * qz + qw * qx)
    r33 = 1.0 - 2.0 * (qx * qx + qy * qy)
    r21 = 2.0 * (qx * qy + qw * qz)
    r11 = 1.0 - 2.0 * (qy * qy + qz * qz)
    theta = -math.asin(max(-1.0, min(1.0, r31)))
    return np.array([pos[0], pos[1], pos[2], vel[0], vel[1], vel[2], math.atan2(r32, r33), theta,
                     math.atan2(r21, r11), w[0], w[1], w[2]], dtype=float)


def quaternion_xyzw(phi: float, theta: float, psi: float) -> np.ndarray:
    """Unit quaternion ``[x, y, z, w]`` of ``Rz(psi) Ry(theta) Rx(phi)``."""
    cf, sf = math.cos(phi / 2), math.sin(phi / 2)
    ct, st = math.cos(theta / 2), math.sin(theta / 2)
    cp, sp = math.cos(psi / 2), math.sin(psi / 2)
    return np.array([sf * ct * cp - cf * st * sp, cf * st * cp + sf * ct * sp,
                     cf * ct * sp - sf * st * cp, cf * ct * cp + sf * st * sp])
