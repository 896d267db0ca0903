"""Robust design with EXPLICIT disturbance bounds (to measure what a mismatch budget allows).

`design_with_bounds(params, spec, lon, lat, eta_up, eta_down, lon_rate, lat_rate)` runs
refgov.quadrotor.robust.compute_robust_design with its `design_bounds` replaced by one that
returns the given channel bounds (plus the wind's), and the derivative bounds the library
derives for them. Nothing in the library is edited (the patch is local to the call).

Run: PYTHONPATH=src python research/issue-23/budget.py
"""
from __future__ import annotations
import contextlib, dataclasses, math, time
import numpy as np
import refgov.quadrotor.robust as rb
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.base.errors import DisturbanceTooLargeError


@contextlib.contextmanager
def patched_bounds(extra: rb.DisturbanceBounds):
    orig = rb.design_bounds

    def fake(params, spec, polyhedron, step, attempts=8):
        ext = rb.tube_extremes(params, polyhedron)
        wind = rb._wind_bounds(params, spec.wind_max)
        b = rb.DisturbanceBounds(wind.lon + extra.lon, wind.lat + extra.lat,
                                 wind.eta_up + extra.eta_up, wind.eta_down + extra.eta_down,
                                 extra.lon_rate, extra.lat_rate,
                                 {**wind.sources, "mismatch": extra.sources})
        d = rb.derivative_bounds(params, spec, b, ext, step)
        return rb.DesignBounds(b, d, None, 0.0)
    rb.design_bounds = fake
    try:
        yield
    finally:
        rb.design_bounds = orig


def design_with_bounds(params, spec, lon, lat, eta_up=0.0, eta_down=0.0, lon_rate=(0, 0, 0),
                       lat_rate=(0, 0, 0), lifting="full"):
    """Returns dict(exists, scale, t_star, rows, seconds, worst_Z1, worst_Z, msg)."""
    extra = rb.DisturbanceBounds(np.asarray(lon, float), np.asarray(lat, float), float(eta_up),
                                 float(eta_down), np.asarray(lon_rate, float),
                                 np.asarray(lat_rate, float), {})
    spec = dataclasses.replace(spec, model_mismatch="nonlinear", coning_max=None)
    t0 = time.perf_counter()
    with patched_bounds(extra):
        try:
            z1, z, lo, hi, info = rb.compute_robust_design(params, spec, lifting=lifting)
        except DisturbanceTooLargeError as e:
            return dict(exists=False, scale=e.largest_scale, msg=str(e)[:300],
                        seconds=time.perf_counter() - t0)
    return dict(exists=True, t_star=(z1.t_star, z.t_star), rows=(z1.rows if hasattr(z1, 'rows') else None, z.rows),
                seconds=time.perf_counter() - t0, worst_Z1=info.worst_margin_Z1,
                worst_Z=info.worst_margin_Z, margins=info.margins, z1=z1, z=z)


if __name__ == "__main__":
    import sys
    deg = 25.0
    for rate in (220.0, 120.0):
        params = QuadrotorParameters()
        spec = rb.DisturbanceSpec(wind_max=(2.0, 2.0), rate_max_deg_s=rate)
        # budget on each channel alone (on top of the 2 m/s wind)
        for name, lon, lat in (("velocity", (1, 0, 0), (1, 0, 0)), ("angle", (0, 1, 0), (0, 1, 0)),
                               ("rate", (0, 0, 1), (0, 0, 1))):
            r = design_with_bounds(params, spec, np.array(lon) * 1e-9, np.array(lat) * 1e-9)
            base = r
            # bisection on the size of this channel's bound
            lo_, hi_ = 0.0, {"velocity": 20.0, "angle": 5.0, "rate": 100.0}[name]
            for _ in range(9):
                mid = 0.5 * (lo_ + hi_)
                r = design_with_bounds(params, spec, np.array(lon) * mid, np.array(lat) * mid)
                lo_, hi_ = (mid, hi_) if r["exists"] else (lo_, mid)
            print(f"rate {rate}: largest extra {name} bound (both axes) with 2 m/s wind: {lo_:.4g}", flush=True)
