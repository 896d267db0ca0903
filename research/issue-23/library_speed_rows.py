"""Route check (and, with rate:V:k_psi:k_r, a stiffer yaw loop): today's library design (Euler design, library inner loop) with speed rows
|v_x|, |v_y| <= V added to R (the only change; patched locally, nothing in src/ edited).
Run: PYTHONPATH=src python research/issue-23/library_speed_rows.py rate:V ..."""
import math, sys
import numpy as np
import refgov.quadrotor.robust as rb
from refgov.base.errors import DisturbanceTooLargeError
from refgov.quadrotor.parameters import QuadrotorParameters

orig = rb._linear_rows


def with_speed(V):
    def rows(params, omega):
        H, h = orig(params, omega)
        Hv = np.zeros((4, 8)); Hv[0, 0], Hv[1, 0], Hv[2, 4], Hv[3, 4] = 1, -1, 1, -1
        return np.vstack([H, Hv]), np.concatenate([h, np.full(4, V)])
    return rows


import refgov.quadrotor.mismatch as mm
_Gains = mm.InnerLoopGains
for a in sys.argv[1:]:
    rate, V, *yaw = (float(x) for x in a.split(":"))   # rate:V[:k_psi:k_r] (yaw gains of the plant's loop)
    if yaw:
        mm.InnerLoopGains = lambda kp=yaw[0], kr=yaw[1]: _Gains(k_psi=kp, k_r=kr)
    rb._linear_rows = with_speed(V)
    spec = rb.DisturbanceSpec(wind_max=(2.0, 2.0), model_mismatch="nonlinear", rate_max_deg_s=rate)
    try:
        z1, z, *_r, info = rb.compute_robust_design(QuadrotorParameters(), spec)
        print(a, "EXISTS", z.t_star, info.worst_margin_Z, flush=True)
    except DisturbanceTooLargeError as e:
        print(a, "none, scale", round(e.largest_scale, 3), str(e)[60:260], flush=True)
