"""Evidence (not proof): sample states of the region, evaluate the rigid body's right-hand side
under FlatTiltLoop (NonlinearPlant.rhs, the library's own), subtract the design model, and
compare with flat_bounds. Run: PYTHONPATH=src python research/issue-23/check_flat_residuals.py"""
import math, sys
from pathlib import Path
import numpy as np
sys.path.insert(0, str(Path(__file__).resolve().parent))
from flat_tilt import FlatTiltPlant, flat_bounds, tilt_state
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.mismatch import InnerLoopGains
from refgov.quadrotor.thrust import mixing_matrix
from refgov.quadrotor.control import wrench_polynomial
from refgov.quadrotor.thrust import rotor_thrust_polynomials

p = QuadrotorParameters()
# argv: omega_deg k_psi k_r speed yaw   (default: the 25 deg / 2 m/s design of research/issue-23/REPORT.md)
_a = sys.argv[1:] + [None] * 5
gains = InnerLoopGains(k_psi=float(_a[1] or 64.0), k_r=float(_a[2] or 16.0))
omega = math.radians(float(_a[0] or 75))
speeds = (float(_a[3] or 3.42), float(_a[3] or 3.42))
YAW = _a[4] or "body"
wind = (2.0, 2.0)
fb = flat_bounds(p, omega, wind, speeds, gains, yaw=YAW)
reg = fb.region
plant = FlatTiltPlant(p, k_psi=gains.k_psi, k_r=gains.k_r, yaw=YAW)
M = mixing_matrix(p); Minv = np.linalg.inv(M)
coeffs, exps = rotor_thrust_polynomials(p)
Wp = wrench_polynomial(p).coefficients
rng = np.random.default_rng(3)
worst = dict(vx=0, vy=0, theta=0, phi=0, q=0, p=0, eta_up=np.zeros(4), eta_down=np.zeros(4))
N = 20000
h = 1e-6
for k in range(N):
    corner = k % 2 == 0
    def u(b):
        x = rng.uniform(-b, b)
        return math.copysign(b, x) if corner and rng.random() < 0.7 else x
    th, ph, ps = u(p.theta_max), u(p.phi_max), u(reg.psi)
    # body rates with |(p,q)|_2 <= omega
    ang = rng.uniform(0, 2 * math.pi); rad = omega * (1.0 if corner else math.sqrt(rng.random()))
    pr, q = rad * math.cos(ang), rad * math.sin(ang)
    # Stay inside the region the bounds are derived for: the yaw loop's r' = -k_psi psi - k_r r
    # (body damping) within its L1 bound fb.yaw_accel, |r| <= r_bar; the altitude command
    # a_z = k_z (z_ref - z) - k_vz v_z within reg.az. (Drawing psi, r, z, v_z independently
    # leaves the region: the first version of this check did.)
    for _ in range(100):
        r = u(reg.r)
        if YAW == "body":
            rdot = -gains.k_psi * ps - gains.k_r * r
        else:
            rdot = -gains.k_psi * ps - gains.k_r * (q * math.sin(ph) + r * math.cos(ph)) / math.cos(th)
        if abs(rdot) <= fb.yaw_accel:
            break
        ps = u(reg.psi)
    else:
        continue
    vz = u(reg.vz)
    a_z = u(reg.az)
    zz = plant.flat.z_ref - (a_z + plant.flat.k_vz * vz) / plant.flat.k_z
    X = np.array([0, 0, zz, u(speeds[0]), u(speeds[1]), vz, ph, th, ps, pr, q, r])
    w = (u(wind[0]), u(wind[1]))
    v = rng.uniform(-3, 3, 2)
    Wc = plant.flat.wrench(X, v)
    T = Minv @ Wc
    f = plant.rhs(X, T, w)
    t, td, n, nd, R = tilt_state(X)
    z = np.array([X[3], t[0], td[0], v[0], X[4], -t[1], -td[1], v[1]])
    # true t'' by a central difference of the flow under the same applied thrusts
    Xp = X + h * f; Xm = X - h * plant.rhs(X - h * f, T, w) * 0 - h * f
    tp = tilt_state(X + h * f)[1]; tm = tilt_state(X - h * f)[1]
    tdd = (tp - tm) / (2 * h)
    mono = np.array((1.0, z[0], z[1], z[2], z[3], z[4], z[5], z[6], z[7], z[1] * z[0], z[5] * z[4]))
    Wd = Wp @ mono
    # design model channels
    dvx = p.g * z[1] - p.d_x * (z[0] - w[0]); dvy = -p.g * z[5] - p.d_y * (z[4] - w[1])
    worst['vx'] = max(worst['vx'], abs(f[3] - dvx)); worst['vy'] = max(worst['vy'], abs(f[4] - dvy))
    worst['theta'] = max(worst['theta'], abs(td[0] - z[2]))       # 0 by definition
    worst['q'] = max(worst['q'], abs(tdd[0] - Wd[2] / p.J_yy))
    worst['p'] = max(worst['p'], abs(-tdd[1] - Wd[1] / p.J_xx))
    # thrust: actual commanded minus the design polynomial (Eq 34 + squares) minus vertex part
    Td = coeffs @ mono + Minv[:, 0] * p.m * p.g * (z[1] ** 2 + z[5] ** 2) / 2
    dT = T - Td
    u_lon, u_lat = Wd[2] / p.J_yy, Wd[1] / p.J_xx
    up = dT - np.maximum(fb.alpha[:, 0] * u_lon, fb.alpha[:, 1] * u_lon) - np.maximum(fb.beta[:, 0] * u_lat, fb.beta[:, 1] * u_lat)
    dn = -dT - np.maximum(-fb.alpha[:, 0] * u_lon, -fb.alpha[:, 1] * u_lon) - np.maximum(-fb.beta[:, 0] * u_lat, -fb.beta[:, 1] * u_lat)
    worst['eta_up'] = np.maximum(worst['eta_up'], up); worst['eta_down'] = np.maximum(worst['eta_down'], dn)
print("bounds : vx %.4f vy %.4f  eta_up %s eta_down %s" % (fb.vx, fb.vy, fb.eta_up.round(4), fb.eta_down.round(4)))
print("sampled:", {k: (np.round(v, 4) if isinstance(v, np.ndarray) else round(v, 6)) for k, v in worst.items()})
print("ratio vx %.2f vy %.2f eta_up %.2f eta_down %.2f" % (worst['vx'] / fb.vx, worst['vy'] / fb.vy,
      np.max(worst['eta_up'] / fb.eta_up), np.max(worst['eta_down'] / fb.eta_down)))
assert worst['vx'] <= fb.vx and worst['vy'] <= fb.vy
assert np.all(worst['eta_up'] <= fb.eta_up) and np.all(worst['eta_down'] <= fb.eta_down)
assert worst['q'] < 1e-3 and worst['p'] < 1e-3, "the tilt linearisation is not exact"
print("OK: no sampled residual above its bound; t'' = u to", max(worst['q'], worst['p']))
