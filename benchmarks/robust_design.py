"""Benchmark: the robust designs beside the nominal one, and the tube's region rows.

Run: ``python benchmarks/robust_design.py`` (``make bench`` runs it as section 8). Prints, for
the wind design (``wind_max = [2, 2]``, 25 deg) and the rigid-body design (wind 1 m/s plus the
mismatch, 15 deg, 90 deg/s) and the tilt-loop design (2 m/s plus the mismatch, 25 deg, 75 deg/s,
speeds within 3 m/s): seconds of the whole design (bounds, tube LPs, both sets) and rows,
beside the nominal design of the same vehicle measured in the same run. The baseline of the tube
is the same wind design with the region's box rows tightened like every other constraint (the
plain use of the lifted tube) instead of entering untightened: rows, seconds and worst margin.
"""

from __future__ import annotations

import dataclasses
import math
import time
from unittest import mock

from refgov.base.threads import one_blas_thread
from refgov.quadrotor import robust as robust_mod
from refgov.quadrotor.design import compute_envelope_design
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.robust import DisturbanceSpec, compute_robust_design


def timed(fn):  # noqa: ANN001, ANN201
    start = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - start


def main() -> None:
    print("\n== 8. robust designs (benchmarks/robust_design.py)")
    base = QuadrotorParameters()
    cases = [
        ("wind [2, 2], 25 deg", base, DisturbanceSpec(wind_max=(2.0, 2.0))),
        ("wind [1, 1] + mismatch, 15 deg, 90 deg/s",
         dataclasses.replace(base, theta_max=math.radians(15.0), phi_max=math.radians(15.0)),
         DisturbanceSpec(wind_max=(1.0, 1.0), model_mismatch="nonlinear", rate_max_deg_s=90.0)),
        ("tilt loop, wind [2, 2] + mismatch, 25 deg", base,
         DisturbanceSpec(wind_max=(2.0, 2.0), model_mismatch="nonlinear", inner_loop="tilt",
                         rate_max_deg_s=75.0, speed_max_mps=3.0)),
        ("the same, the loop sampled at 1 kHz", base,
         DisturbanceSpec(wind_max=(2.0, 2.0), model_mismatch="nonlinear", inner_loop="tilt",
                         rate_max_deg_s=75.0, speed_max_mps=3.0, inner_rate_hz=1000.0)),
    ]
    print(f"{'design':42s} {'seconds':>8s} {'Z1 rows':>8s} {'Z rows':>7s} {'nominal s':>10s} "
          f"{'nominal Z rows':>15s} {'ratio':>6s}")
    for name, params, spec in cases:
        with one_blas_thread():  # as refgov.quadrotor.design.design_envelope computes them
            (z1, z, _, _, info), secs = timed(lambda: compute_robust_design(params, spec))
            nominal, nsecs = timed(lambda: compute_envelope_design(params, "full"))
        print(f"{name:42s} {secs:8.2f} {z1.polyhedron.n_rows:8d} {z.polyhedron.n_rows:7d} "
              f"{nsecs:10.2f} {nominal.Z.rows:15d} {secs / nsecs:5.1f}x")
    # The tube's baseline: box rows as tightened constraints.
    params, spec = cases[0][1], cases[0][2]
    real = robust_mod.robust_lifted_admissible_set

    def tightened(A, basis, constraints, E, W, region, *, region_rows=(), **kw):  # noqa: ANN001, ANN202
        return real(A, basis, list(constraints) + list(region_rows), E, W, region, **kw)

    with mock.patch.object(robust_mod, "robust_lifted_admissible_set", tightened):
        (_, zb, _, _, ib), bsecs = timed(lambda: compute_robust_design(params, spec))
    (_, zr, _, _, ir), rsecs = timed(lambda: compute_robust_design(params, spec))
    print(f"tube, wind [2, 2]: region rows untightened {zr.polyhedron.n_rows} rows, {rsecs:.2f} s, "
          f"worst margin {ir.worst_margin_Z:.3f}; tightened (baseline) {zb.polyhedron.n_rows} rows, "
          f"{bsecs:.2f} s, worst margin {ib.worst_margin_Z:.3f}: {bsecs / rsecs:.1f}x the time, "
          f"{zb.polyhedron.n_rows / zr.polyhedron.n_rows:.1f}x the rows")


if __name__ == "__main__":
    main()
