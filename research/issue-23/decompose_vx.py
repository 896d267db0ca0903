"""Today's (Euler-design, library loop) velocity-channel mismatch bound split into its parts:
g-terms (tan - id, the yaw rotation of the thrust), the altitude command a_z t, the speed terms
v.(t K_z - K_x + d e_x) (drag rotated by the yaw, grows with the speed region V) and the wind
terms w.(K_x - d e_x). Each part is its own max over the cells (their sum >= the bound).
Run: PYTHONPATH=src python research/issue-23/decompose_vx.py"""
import math, sys
import numpy as np
from refgov.core.intervals import Interval
from refgov.quadrotor.mismatch import (MismatchRegion, InnerLoopGains, _cells, yaw_altitude_bounds,
                                       _tan_minus_identity, _sec_minus_one)
from refgov.quadrotor.parameters import QuadrotorParameters


def parts(p, region, pieces=24):
    th, ph, ps = _cells(region, pieces)
    st, ct, sf, cf, sp, cp = th.sin(), th.cos(), ph.sin(), ph.cos(), ps.sin(), ps.cos()
    tt, tf = th.tan(), ph.tan()
    one = Interval.point(1.0)
    b1 = (cp * ct, sp * ct, -st)
    b2 = (cp * st * sf - sp * cf, sp * st * sf + cp * cf, ct * sf)
    K = lambda a, b: p.d_x * (b1[a] * b1[b]) + p.d_y * (b2[a] * b2[b])  # noqa: E731
    sec_t = one / ct
    tf_sec = tf * sec_t
    tx = cp * tt + sp * tf_sec
    ty = sp * tt - cp * tf_sec
    gx = _tan_minus_identity(th) + tt * (cp - 1.0) + sp * tf_sec
    gy = -_tan_minus_identity(ph) - tf * _sec_minus_one(th) - tf_sec * (cp - 1.0) + sp * tt
    V = [region.vx, region.vy, region.vz]; Wd = [region.wind[0], region.wind[1], 0.0]
    out = {}
    for ax, t, g, d in ((0, tx, gx, p.d_x), (1, ty, gy, p.d_y)):
        e = lambda j: 1.0 if j == ax else 0.0  # noqa: E731
        gp = (p.g * g).magnitude()
        az = t.magnitude() * region.az
        spd = sum((t * K(2, j) - K(ax, j) + d * e(j)).magnitude() * V[j] for j in range(3))
        wi = sum((K(ax, j) - d * e(j)).magnitude() * Wd[j] for j in range(3))
        out["vx" if ax == 0 else "vy"] = dict(g_terms=float(np.max(gp)), a_z=float(np.max(az)),
                                              speed=float(np.max(spd)), wind_rot=float(np.max(wi)),
                                              total=float(np.max(gp + az + spd + wi)))
    return out


if __name__ == "__main__":
    for deg, rate, V in ((25, 220, (10.1, 7.4)), (25, 90, (9.9, 7.3)), (15, 90, (6.1, 4.4)), (15, 60, (6.0, 4.4))):
        p = QuadrotorParameters(theta_max=math.radians(deg), phi_max=math.radians(deg))
        w = math.radians(rate)
        reg = MismatchRegion(theta=p.theta_max, phi=p.phi_max, rate=w, coning=w * math.sin(p.phi_max),
                             vx=V[0], vy=V[1], wind=(2.0, 2.0))
        reg = yaw_altitude_bounds(p, InnerLoopGains(), reg)
        print(f"{deg} deg {rate} deg/s V={V} psi={reg.psi:.3f} az={reg.az:.3f}:",
              {k: {a: round(b, 3) for a, b in v.items()} for k, v in parts(p, reg).items()})
