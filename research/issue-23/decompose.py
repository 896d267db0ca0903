"""(a) Decompose today's derived mismatch bound (quadrotor/mismatch.py) into its terms.

Run: PYTHONPATH=src python research/issue-23/decompose.py [deg ...]
"""
from __future__ import annotations
import dataclasses, math, sys, time, json
import numpy as np
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.robust import DisturbanceSpec, compute_robust_design, design_bounds, _linear_rows
from refgov.quadrotor.mismatch import (MismatchRegion, InnerLoopGains, yaw_altitude_bounds,
                                       residual_bounds, _cells, _tan_minus_identity, _sec_minus_one)
from refgov.quadrotor.closed_loop import design_system
from refgov.core.sets import robust_maximal_admissible_set, Zonotope
from refgov.core.intervals import Interval
from refgov.base.errors import DisturbanceTooLargeError


def terms(params, region):
    """Per-channel split of residual_bounds' velocity channels (magnitudes of each term, max over cells)."""
    p = params
    th, ph, ps = _cells(region, 24)
    st, ct, sf, cf, sp, cp = th.sin(), th.cos(), ph.sin(), ph.cos(), ps.sin(), ps.cos()
    tt, tf = th.tan(), ph.tan()
    sec_t = Interval.point(1.0) / ct
    tf_sec = tf * sec_t
    out = {}
    out["vx: g(tan th - th)"] = float(np.max((p.g * _tan_minus_identity(th)).magnitude()))
    out["vx: g tan th (cos psi-1)"] = float(np.max((p.g * tt * (cp - 1.0)).magnitude()))
    out["vx: g sin psi tan phi/cos th (yaw rot.)"] = float(np.max((p.g * sp * tf_sec).magnitude()))
    out["vy: g(tan ph - ph)"] = float(np.max((p.g * _tan_minus_identity(ph)).magnitude()))
    out["vy: g tan ph (sec th - 1)"] = float(np.max((p.g * tf * _sec_minus_one(th)).magnitude()))
    out["vy: g tan ph/cos th (cos psi-1)"] = float(np.max((p.g * tf_sec * (cp - 1.0)).magnitude()))
    out["vy: g sin psi tan th (yaw rot.)"] = float(np.max((p.g * sp * tt).magnitude()))
    Phi, Theta = region.phi, region.theta
    qcone = min(region.rate * math.sin(Phi), region.coning)
    out["theta: q(cos phi-1)"] = min(region.rate * (1 - math.cos(Phi)), region.coning * math.tan(Phi / 2))
    out["theta: r sin phi"] = region.r * math.sin(Phi)
    out["phi: q sin phi tan th"] = qcone * math.tan(Theta)
    out["phi: r cos phi tan th"] = region.r * math.tan(Theta)
    out["q: r p (Jzz-Jxx)/Jyy"] = region.r * region.rate * abs(p.J_zz - p.J_xx) / p.J_yy
    out["p: q r (Jzz-Jyy)/Jxx"] = region.r * region.rate * abs(p.J_zz - p.J_yy) / p.J_xx
    return out


def run(deg, rate_deg=None, wind=(2.0, 2.0), do_design=True):
    params = QuadrotorParameters(theta_max=math.radians(deg), phi_max=math.radians(deg))
    spec = DisturbanceSpec(wind_max=wind, model_mismatch="nonlinear",
                           **({} if rate_deg is None else {"rate_max_deg_s": rate_deg}))
    H1, h1 = _linear_rows(params, spec.rate_max)
    nominal = robust_maximal_admissible_set(design_system(params), H1, h1, np.eye(8),
                                            Zonotope(np.zeros(8), np.zeros((8, 0))))
    t0 = time.perf_counter()
    db = design_bounds(params, spec, nominal.polyhedron, params.Ts / spec.intersample_points)
    reg = db.region
    res = residual_bounds(params, reg)
    print(f"\n=== {deg} deg, rate {spec.rate_max_deg_s} deg/s, wind {wind} ===")
    print(f"region: psi={reg.psi:.4f} rad r={reg.r:.4f} rad/s vz={reg.vz:.4f} az={reg.az:.4f} vx={reg.vx:.3f} vy={reg.vy:.3f}")
    print("bounds lon", np.round(db.bounds.lon, 4), "lat", np.round(db.bounds.lat, 4),
          "eta_up", round(db.bounds.eta_up, 4), "eta_down", round(db.bounds.eta_down, 4))
    print("mismatch channels", {k: round(v, 4) for k, v in db.bounds.sources["mismatch"]["channels"].items()})
    print("wind", db.bounds.sources["wind"])
    for k, v in terms(params, reg).items():
        print(f"  {k:45s} {v:.4f}")
    if do_design:
        try:
            _, sz, *_r, info = compute_robust_design(params, spec)
            print("DESIGN EXISTS", sz.t_star, sz.rows, info.margins["seconds"], info.worst_margin_Z)
        except DisturbanceTooLargeError as e:
            print("NO DESIGN:", str(e)[:400], "scale", e.largest_scale)


if __name__ == "__main__":
    for a in (sys.argv[1:] or ["25", "20"]):
        deg, _, rate = a.partition("/")
        run(float(deg), float(rate) if rate else None)
