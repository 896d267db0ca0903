"""Sweep the flat-tilt design's options at 25 deg / 2 m/s: yaw loop, speed rows, rate limit.
Run: PYTHONPATH=src python research/issue-23/flat_sweep.py  [omega:yaw:speed:inner_hz:kpsi:kr ...]"""
import math, sys, time, json
from pathlib import Path
sys.path.insert(0, str(Path(__file__).resolve().parent))
import numpy as np
from flat_design import flat_design, summary
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.mismatch import InnerLoopGains

KEYS = ("stage", "scale", "psi_bar", "r_bar", "speeds", "lon", "lat", "eta_up", "eta_down", "yaw_acc",
        "t_star", "rows", "worst_Z1", "worst_Z", "seconds", "msg")


def run(tag, deg=25.0, wind=(2.0, 2.0)):
    om, yaw, sp, hz, kp, kr = (tag.split(":") + [""] * 6)[:6]
    params = QuadrotorParameters(theta_max=math.radians(deg), phi_max=math.radians(deg))
    gains = InnerLoopGains(k_psi=float(kp or 16), k_r=float(kr or 8))
    t0 = time.perf_counter()
    r = flat_design(params, wind=wind, omega_deg=float(om), inner_rate_hz=float(hz or 0) or None,
                    yaw=yaw or "body", speed_max=float(sp) if sp and sp != "none" else None,
                    gains=gains, verbose=False)
    s = summary(r)
    out = {k: s.get(k) for k in KEYS if k in s}
    for k, v in list(out.items()):
        if isinstance(v, (list, tuple, np.ndarray)):
            out[k] = np.round(np.asarray(v, float), 4).tolist()
        elif isinstance(v, float):
            out[k] = round(v, 4)
    print(f"{tag:28s} exists={r.exists} {time.perf_counter() - t0:5.1f}s {out}", flush=True)
    return r


if __name__ == "__main__":
    for tag in sys.argv[1:]:
        run(tag)
