"""Which disturbance channel uses up which linear row of R (the robust O_inf,Z1).

sigma_inf(row) = sum_j h_W(A^j' row) is linear in the channel bounds dbar (each channel's
generators scale with its dbar), so  sigma_inf(row) = sum_c G[row, c] dbar_c  with G the
per-unit-channel tightening. This prints G, and G * dbar for the library's derived bounds.

Run: PYTHONPATH=src python research/issue-23/tightening.py [deg/rate ...]
"""
from __future__ import annotations
import math, sys
import numpy as np
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.robust import DisturbanceSpec, DisturbanceBounds, _reach, _linear_rows, design_bounds
from refgov.quadrotor.closed_loop import design_system
from refgov.core.sets import robust_maximal_admissible_set, Zonotope

CH = ["vx'", "theta'", "q'", "vy'", "phi'", "p'"]


def unit_gains(params, K=3000):
    """G[row, c]: sigma_inf of each linear row of R for a unit bound on channel c alone."""
    A = design_system(params)
    H, h = _linear_rows(params, 1.0)
    G = np.zeros((H.shape[0], 6))
    for c in range(6):
        lon, lat = np.zeros(3), np.zeros(3)
        (lon if c < 3 else lat)[c % 3] = 1.0
        W = _reach(params, DisturbanceBounds(lon, lat, 0.0, 0.0), params.Ts)
        Gw = W.generators
        R = H.copy()
        s = np.zeros(H.shape[0])
        for _ in range(K):
            s += np.abs(R @ Gw).sum(axis=1)
            R = R @ A
        G[:, c] = s
    return H, h, G


def names(H):
    out = []
    lab = ["vx", "theta", "q", "vlon", "vy", "phi", "p", "vlat"]
    for r in H:
        nz = np.flatnonzero(np.abs(r) > 1e-12)
        out.append("+".join(f"{r[j]:+.3g}{lab[j]}" for j in nz))
    return out


if __name__ == "__main__":
    for a in (sys.argv[1:] or ["25/220", "25/90", "15/90", "15/60"]):
        deg, _, rate = a.partition("/")
        params = QuadrotorParameters(theta_max=math.radians(float(deg)), phi_max=math.radians(float(deg)))
        spec = DisturbanceSpec(wind_max=(2.0, 2.0), model_mismatch="nonlinear", rate_max_deg_s=float(rate))
        H, h, G = unit_gains(params)
        H1, h1 = _linear_rows(params, spec.rate_max)
        nominal = robust_maximal_admissible_set(design_system(params), H1, h1, np.eye(8),
                                                Zonotope(np.zeros(8), np.zeros((8, 0))))
        db = design_bounds(params, spec, nominal.polyhedron, params.Ts / spec.intersample_points)
        dbar = np.concatenate([db.bounds.lon, db.bounds.lat])
        wind = np.array([params.d_x * 2, 0, 0, params.d_y * 2, 0, 0])
        print(f"\n== {deg} deg, {rate} deg/s: dbar = {np.round(dbar, 3)} (wind part {np.round(wind, 3)})")
        for i, (nm, hi) in enumerate(zip(names(H1), h1)):
            if i % 2:  # rows come in +/- pairs
                continue
            contrib = G[i] * dbar
            print(f"  row {nm:28s} bound {hi:7.4f} tightening {contrib.sum():7.4f}  "
                  + " ".join(f"{CH[c]}:{contrib[c]:.3f}" for c in range(6))
                  + f"   (wind alone {G[i] @ wind:.4f})")
        print("  unit gains (rows theta, q, phi, p):")
        for i, nm in enumerate(names(H1)):
            if i % 2 == 0 and nm.count("+") == 0 and any(k in nm for k in ("theta", "phi", "q", "p")):
                print(f"    {nm:12s}", np.round(G[i], 5))
