"""Split the flat-tilt velocity-channel bound (flat_tilt.flat_bounds's vx_res, vy_res) into its
three parts: the altitude command a_z t, the speed terms v.(t K_z - K_x + d e_x), the wind terms
w.(K_x - d e_x). Each is the max over the attitude cells of that part alone (so the parts'
sum is >= the bound, which takes the max of the sum).
Run: PYTHONPATH=src python research/issue-23/flat_terms.py"""
import math, sys
from pathlib import Path
sys.path.insert(0, str(Path(__file__).resolve().parent))
import numpy as np
from refgov.core.intervals import Interval
from refgov.quadrotor.mismatch import MismatchRegion, InnerLoopGains, _cells, yaw_altitude_bounds
from refgov.quadrotor.parameters import QuadrotorParameters
from yaw_euler_damping import region_euler_damping


def parts(p, region, pieces=24):
    th, ph, ps = _cells(region, pieces)
    st, ct, sf, cf, sp, cp = th.sin(), th.cos(), ph.sin(), ph.cos(), ps.sin(), ps.cos()
    R = [[cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
         [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
         [-st, ct * sf, ct * cf]]
    b1 = (R[0][0], R[1][0], R[2][0]); b2 = (R[0][1], R[1][1], R[2][1]); nz = R[2][2]
    t = (R[0][2] / nz, R[1][2] / nz)
    K = lambda a, b: p.d_x * (b1[a] * b1[b]) + p.d_y * (b2[a] * b2[b])  # noqa: E731
    V = [region.vx, region.vy, region.vz]; Wd = [region.wind[0], region.wind[1], 0.0]
    d = (p.d_x, p.d_y)
    out = {}
    for ax, name in ((0, "vx"), (1, "vy")):
        e = lambda j: 1.0 if j == ax else 0.0  # noqa: E731
        az = t[ax].magnitude() * region.az
        sp_h = sum((t[ax] * K(2, j) - K(ax, j) + d[ax] * e(j)).magnitude() * V[j] for j in range(2))
        sp_z = (t[ax] * K(2, 2) - K(ax, 2)).magnitude() * V[2]
        wi = sum((K(ax, j) - d[ax] * e(j)).magnitude() * Wd[j] for j in range(3))
        out[name] = dict(az=float(np.max(az)), speed_h=float(np.max(sp_h)), speed_vz=float(np.max(sp_z)),
                         wind=float(np.max(wi)), total=float(np.max(az + sp_h + sp_z + wi)))
    return out


if __name__ == "__main__":
    p = QuadrotorParameters()
    for rate, yaw, V, (kp, kr) in ((90, "body", 10, (16, 8)), (90, "euler", 3, (16, 8)), (60, "euler", 3, (16, 8)),
                                   (60, "euler", 3, (4, 4))):
        w = math.radians(rate)
        gains = InnerLoopGains(k_psi=kp, k_r=kr)
        reg = MismatchRegion(theta=p.theta_max, phi=p.phi_max, rate=w, coning=w * math.sin(p.phi_max),
                             vx=V, vy=V, wind=(2.0, 2.0))
        reg = region_euler_damping(p, gains, reg) if yaw == "euler" else yaw_altitude_bounds(p, gains, reg)
        print(f"{rate} deg/s, yaw {yaw} ({kp},{kr}), V {V}: psi {reg.psi:.3f} az {reg.az:.3f} vz {reg.vz:.3f}")
        for k, v in parts(p, reg).items():
            print("   ", k, {a: round(b, 3) for a, b in v.items()})
    # psi = 0 exactly (the floor of any yaw loop)
    reg = MismatchRegion(theta=p.theta_max, phi=p.phi_max, rate=1.0, coning=0.0, vx=3, vy=3, wind=(2.0, 2.0),
                         psi=0.0, r=0.0, vz=0.2287, az=1.1848)
    print("psi = 0:", {k: {a: round(b, 3) for a, b in v.items()} for k, v in parts(p, reg).items()})
