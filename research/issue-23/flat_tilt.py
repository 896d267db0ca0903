"""Prototype: the yaw-invariant "flat tilt" inner loop and its derived mismatch bounds.

Design coordinates (the design model's equations are unchanged, only what the letters mean):

    z = [v_x, t_x, t_x', v_lon, v_y, -t_y, -t_y', v_lat],   t = (n_x, n_y) / n_z,  n = R e3,

i.e. the tangent of the thrust direction's tilt in the WORLD frame (v_x' = g t_x exactly for the
tilt-compensated collective) and its rate. The inner loop makes t'' = (u_lon, -u_lat) EXACTLY
(feedback linearisation of the tilt with the two tilt torques, gyroscopic terms cancelled), for
any yaw, so the thrust direction no longer depends on the heading. The yaw loop is PX4-like
(Euler yaw held with r' = -k_psi psi - k_r r, its gyroscopic term cancelled).

See research/issue-23/REPORT.md for the derivations. Nothing in src/ is edited.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from refgov.core.intervals import Interval
from refgov.flight.plants.nonlinear import NonlinearPlant, _rotation_zyx
from refgov.quadrotor.control import wrench_polynomial
from refgov.quadrotor.mismatch import (InnerLoopGains, MismatchRegion, _cells, _loop_gains,
                                       l1_norms, yaw_altitude_bounds)
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import mixing_matrix


# ----------------------------------------------------------------------------- kinematics
def tilt_state(X):
    """(t, t', n, n', R) at native state X = [x,y,z,vx,vy,vz,phi,theta,psi,p,q,r]."""
    phi, theta, psi, p, q, r = X[6], X[7], X[8], X[9], X[10], X[11]
    R = np.array(_rotation_zyx(phi, theta, psi))
    n = R[:, 2]
    nd = R @ np.array([q, -p, 0.0])
    t = n[:2] / n[2]
    td = (nd[:2] - t * nd[2]) / n[2]
    return t, td, n, nd, R


def design_state_of(X):
    """Engine state [x, y, v_x, t_x, t_x', v_y, -t_y, -t_y'] the governor measures."""
    t, td, *_ = tilt_state(X)
    return np.array([X[0], X[1], X[3], t[0], td[0], X[4], -t[1], -td[1]])


class FlatTiltLoop:
    """Inner loop: exact tilt linearisation + tilt-compensated collective + yaw loop."""

    def __init__(self, params: QuadrotorParameters, z_ref=0.0, k_z=9.0, k_vz=6.0, k_psi=16.0,
                 k_r=8.0, yaw="body"):
        self.p = params
        self.z_ref, self.k_z, self.k_vz, self.k_psi, self.k_r = z_ref, k_z, k_vz, k_psi, k_r
        if yaw not in ("body", "euler"):
            raise ValueError(yaw)
        self.yaw = yaw  # "euler": damp the Euler yaw rate psi' (research/issue-23/yaw_euler_damping.py)
        self.W = np.ascontiguousarray(wrench_polynomial(params).coefficients)

    def wrench(self, X, v):
        p = self.p
        vx, vy, vz = X[3], X[4], X[5]
        psi, pr, q, r = X[8], X[9], X[10], X[11]
        t, td, n, nd, R = tilt_state(X)
        z = np.array([vx, t[0], td[0], v[0], vy, -t[1], -td[1], v[1]])
        mono = np.array((1.0, z[0], z[1], z[2], z[3], z[4], z[5], z[6], z[7], z[1] * z[0], z[5] * z[4]))
        Wd = self.W @ mono
        u_lat, u_lon = Wd[1] / p.J_xx, Wd[2] / p.J_yy     # design p', q' (A = B = 0)
        tdd = np.array([u_lon, -u_lat])                  # wanted t''
        P = np.array([[1.0, 0.0, -t[0]], [0.0, 1.0, -t[1]]])
        wa = np.array([r * pr, r * q, -(pr * pr + q * q)])
        b = n[2] * tdd + 2.0 * nd[2] * td - P @ (R @ wa)
        G = P @ np.column_stack([R[:, 0], -R[:, 1]])
        qd, pd = np.linalg.solve(G, b)                   # body (q', p') that give t'' = tdd
        tau1 = p.J_xx * pd + q * r * (p.J_zz - p.J_yy)
        tau2 = p.J_yy * qd + r * pr * (p.J_xx - p.J_zz)
        damp = r
        if self.yaw == "euler":
            damp = (q * math.sin(X[6]) + r * math.cos(X[6])) / math.cos(X[7])
        tau3 = p.J_zz * (-self.k_psi * psi - self.k_r * damp) + pr * q * (p.J_yy - p.J_xx)
        a_z = self.k_z * (self.z_ref - X[2]) - self.k_vz * vz
        vb0 = R[0, 0] * vx + R[1, 0] * vy + R[2, 0] * vz
        vb1 = R[0, 1] * vx + R[1, 1] * vy + R[2, 1] * vz
        drag_z = R[2, 0] * p.d_x * vb0 + R[2, 1] * p.d_y * vb1
        c = (p.g + drag_z + a_z) / max(R[2, 2], 1e-3)
        return np.array([p.m * c, tau1, tau2, tau3])


class FlatTiltPlant(NonlinearPlant):
    """NonlinearPlant flown by FlatTiltLoop; measures the flat design state."""

    name = "nonlinear-flat"

    def __init__(self, params, **kw):
        loop_kw = {k: kw.pop(k) for k in ("k_psi", "k_r", "yaw") if k in kw}
        super().__init__(params, **kw)
        self.flat = FlatTiltLoop(params, z_ref=self.z_ref, **loop_kw)

    def commanded_wrench(self, X, v):
        return self.flat.wrench(X, v)

    def reset(self, s0):
        super().reset(s0)
        return design_state_of(self._X)

    def advance(self, v, Ts):
        super().advance(v, Ts)
        return design_state_of(self._X)


# ----------------------------------------------------------------------------- the bounds
@dataclasses.dataclass
class FlatBounds:
    region: MismatchRegion
    vx: float
    vy: float
    collective: tuple[float, float]     # interval of c - c_design - g s/2, m/s^2
    alpha: np.ndarray                   # (4, 2) interval of rotor i's coefficient of u_lon
    beta: np.ndarray                    # (4, 2) interval of rotor i's coefficient of u_lat
    additive: np.ndarray                # (4,) |rotor i's share of the rate-quadratic torque|
    yaw_accel: float                    # |r'| bound
    eta_up: np.ndarray                  # (4,) additive thrust bounds (collective, rates, yaw)
    eta_down: np.ndarray


def _inv2(a, b, c, d):
    det = a * d - b * c
    return d / det, -(b / det), -(c / det), a / det


def flat_bounds(params: QuadrotorParameters, omega: float, wind, speeds, gains=None,
                pieces: int = 24, widen: float = 1.0 + 1e-6, yaw: str = "body") -> FlatBounds:
    """Rigorous bounds (interval arithmetic over attitude cells) of what the rigid body flown by
    FlatTiltLoop does beyond the design model, for Euler |theta|,|phi| <= limits, |(p,q)|_2 <=
    omega, |v_x|,|v_y| <= speeds, |w| <= wind, psi/r/v_z/a_z from their loops."""
    p = params
    gains = gains or InnerLoopGains()
    region = MismatchRegion(theta=p.theta_max * widen, phi=p.phi_max * widen, rate=omega * widen,
                            coning=omega * math.sin(p.phi_max) * widen, vx=speeds[0], vy=speeds[1],
                            wind=tuple(wind))
    if yaw == "euler":
        from yaw_euler_damping import region_euler_damping, yaw_bounds_euler_damping
        region = region_euler_damping(p, gains, region)
    else:
        region = yaw_altitude_bounds(p, gains, region)
    th, ph, ps = _cells(region, pieces)
    st, ct, sf, cf, sp, cp = th.sin(), th.cos(), ph.sin(), ph.cos(), ps.sin(), ps.cos()
    one = Interval.point(1.0)
    # R = Rz Ry Rx, columns b1, b2, n
    R = [[cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
         [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
         [-st, ct * sf, ct * cf]]
    b1 = (R[0][0], R[1][0], R[2][0])
    b2 = (R[0][1], R[1][1], R[2][1])
    nz = R[2][2]
    tx, ty = R[0][2] / nz, R[1][2] / nz

    def K(a, b):
        return p.d_x * (b1[a] * b1[b]) + p.d_y * (b2[a] * b2[b])

    V = np.array([region.vx, region.vy, region.vz])
    Wd = np.array([region.wind[0], region.wind[1], 0.0])
    e = lambda i, j: 1.0 if i == j else 0.0  # noqa: E731

    def affine(coefs, bound):
        return sum(c.magnitude() * b for c, b in zip(coefs, bound))

    Kz = [K(2, j) for j in range(3)]
    Kx = [K(0, j) for j in range(3)]
    Ky = [K(1, j) for j in range(3)]
    # v' - design: t (Kv)_z + a_z t - (Kv)_x + d_x v_x + (K w)_x - d_x w_x  (design coordinate = t)
    vx_res = (tx.magnitude() * region.az + affine([tx * Kz[j] - Kx[j] + p.d_x * e(0, j) for j in range(3)], V)
              + affine([Kx[j] - p.d_x * e(0, j) for j in range(3)], Wd))
    vy_res = (ty.magnitude() * region.az + affine([ty * Kz[j] - Ky[j] + p.d_y * e(1, j) for j in range(3)], V)
              + affine([Ky[j] - p.d_y * e(1, j) for j in range(3)], Wd))
    # collective: c - c_d - g s/2 = g (1/n_z - 1 - s/2) + a_z/n_z + (Kv)_z/n_z + d_x t_x v_x + d_y t_y v_y
    inv_nz = one / nz
    s_max = float(np.max((tx.square() + ty.square()).hi))
    base_lo, base_hi = -p.g * s_max * s_max / 8.0, 0.0        # sqrt(1+s) in [1+s/2-s^2/8, 1+s/2]
    extra = (inv_nz.magnitude() * region.az
             + affine([Kz[0] * inv_nz + p.d_x * tx, Kz[1] * inv_nz + p.d_y * ty, Kz[2] * inv_nz], V))
    c_lo, c_hi = base_lo - float(np.max(extra)), base_hi + float(np.max(extra))
    # torques: G = P [R e1, -R e2]
    G11 = b1[0] - tx * b1[2]
    G21 = b1[1] - ty * b1[2]
    G12 = -(b2[0] - tx * b2[2])
    G22 = -(b2[1] - ty * b2[2])
    i11, i12, i21, i22 = _inv2(G11, G12, G21, G22)
    Minv = np.linalg.inv(mixing_matrix(p))
    # q'_c = n_z (i11 u_lon - i12 u_lat) + ..., p'_c = n_z (i21 u_lon - i22 u_lat) + ...
    alpha = np.zeros((4, 2))
    beta = np.zeros((4, 2))
    for i in range(4):
        a_i = Minv[i, 1] * p.J_xx * (nz * i21) + Minv[i, 2] * p.J_yy * (nz * i11 - 1.0)
        b_i = Minv[i, 1] * p.J_xx * (-(nz * i22) - 1.0) + Minv[i, 2] * p.J_yy * (-(nz * i12))
        alpha[i] = [float(np.min(a_i.lo)), float(np.max(a_i.hi))]
        beta[i] = [float(np.min(b_i.lo)), float(np.max(b_i.hi))]
    # the rates' quadratic terms: f = 2 n_z' t' - P R (w x a), then G^-1 f
    w = omega * widen
    Pq = Interval.symmetric(w)
    Pp = Interval.symmetric(w)
    Rr = Interval.symmetric(region.r)
    nd = [R[k][0] * Pq - R[k][1] * Pp for k in range(3)]
    tdx = (nd[0] - tx * nd[2]) * inv_nz
    tdy = (nd[1] - ty * nd[2]) * inv_nz
    wa = (Rr * Pp, Rr * Pq, -(Pp.square() + Pq.square()))
    Rwa = [R[k][0] * wa[0] + R[k][1] * wa[1] + R[k][2] * wa[2] for k in range(3)]
    fx = 2.0 * nd[2] * tdx - (Rwa[0] - tx * Rwa[2])
    fy = 2.0 * nd[2] * tdy - (Rwa[1] - ty * Rwa[2])
    qf = i11 * fx + i12 * fy
    pf = i21 * fx + i22 * fy
    # + the gyroscopic terms the loop adds to tau_1, tau_2 (q r (J_zz - J_yy), r p (J_xx - J_zz)),
    # |p|, |q| <= omega, |r| <= r_bar (missing in the first version of this bound).
    gyro1 = (Pq * Rr) * (p.J_zz - p.J_yy)
    gyro2 = (Rr * Pp) * (p.J_xx - p.J_zz)
    additive = np.array([float(np.max((Minv[i, 1] * (p.J_xx * pf + gyro1)
                                       + Minv[i, 2] * (p.J_yy * qf + gyro2)).magnitude()))
                         for i in range(4)])
    # yaw: r' = -k_psi psi - k_r r; its L1 gain from u1 (psi' = r + u1)
    yaw_A = np.array([[0.0, 1.0], [-gains.k_psi, -gains.k_r]])
    g_acc = float(l1_norms(yaw_A, np.array([[1.0], [0.0]]), np.array([[-gains.k_psi, -gains.k_r]]))[0, 0])
    kappa = max(1.0 / math.cos(region.theta) - 1.0, 1.0 - math.cos(region.phi))
    u1 = min(region.coning, region.rate * math.sin(region.phi)) / math.cos(region.theta) + kappa * region.r
    yaw_accel = g_acc * u1
    if yaw == "euler":   # r' = -k_psi psi - k_r psi' exactly (gyroscopic term cancelled)
        yaw_accel = yaw_bounds_euler_damping(p, gains, region.theta, region.phi,
                                             min(region.coning, region.rate * math.sin(region.phi))).r_dot
    tau3 = p.J_zz * yaw_accel
    eta_up = np.array([max(Minv[i, 0] * p.m * c_hi, Minv[i, 0] * p.m * c_lo) + additive[i]
                       + abs(Minv[i, 3]) * tau3 for i in range(4)])
    eta_down = np.array([max(-Minv[i, 0] * p.m * c_lo, -Minv[i, 0] * p.m * c_hi) + additive[i]
                         + abs(Minv[i, 3]) * tau3 for i in range(4)])
    return FlatBounds(region, float(np.max(vx_res)), float(np.max(vy_res)), (c_lo, c_hi), alpha,
                      beta, additive, yaw_accel, np.maximum(eta_up, 0), np.maximum(eta_down, 0))


if __name__ == "__main__":
    params = QuadrotorParameters()
    for deg_s in (220.0, 120.0, 90.0):
        fb = flat_bounds(params, math.radians(deg_s), (2.0, 2.0), (9.2, 6.7))
        r = fb.region
        print(f"omega {deg_s}: psi {r.psi:.3f} r {r.r:.3f} az {r.az:.3f}  vx {fb.vx:.3f} vy {fb.vy:.3f}"
              f" c {fb.collective} yaw_acc {fb.yaw_accel:.3f}\n  alpha {fb.alpha.tolist()}\n  beta {fb.beta.tolist()}"
              f"\n  additive {fb.additive} eta_up {fb.eta_up} eta_down {fb.eta_down}")
