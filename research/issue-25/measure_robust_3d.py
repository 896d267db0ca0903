"""Issue 25: the robust 3-D design under horizontal wind, measured in one run.

Run from the repository root:

    PYTHONPATH=src MPLBACKEND=Agg python research/issue-25/measure_robust_3d.py [WIND ...]

Prints (docs/design-3d.md section 7 quotes the output):

1. the robust 3-D sets for each wind bound (default 1 and 2 m/s per axis): wall time, t*, rows,
   the margins between samples, the worst margin left, or the largest scale if none exists;
2. governed helix, climb and dive on the 3-D design plant, with the robust design and with the
   nominal 3-D design, under constant wind at the four vertices of the bound, wind steps between
   the vertices (three seeds) and a turning sine at the bound: violating samples, the largest
   excess between samples (20 points a sample), samples outside the set, the altitude error.
"""

from __future__ import annotations

import sys
import time

from refgov.base.errors import DisturbanceTooLargeError
from refgov.flight.wind import make_wind
from refgov.jobs.runs import run_scenario
from refgov.quadrotor.design_3d_sets import design_envelope_3d
from refgov.quadrotor.disturbance import DisturbanceSpec
from refgov.quadrotor.parameters import QuadrotorParameters

PARAMS = QuadrotorParameters()
SCENARIOS = ("helix", "climb", "dive")


def winds(w: float, duration: float) -> list[tuple[str, object]]:
    """The flown winds at the bound ``w`` (label, spec or Wind)."""
    out: list[tuple[str, object]] = [(f"constant {sx:+g},{sy:+g}", f"constant:{sx * w:g},{sy * w:g}")
                                     for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1))]
    for seed in range(3):
        out.append((f"vertex steps s{seed}", make_wind(f"steps:{w:g}", seed=seed, duration=duration,
                                                       sample_time=PARAMS.Ts, vertices=True)))
    out.append(("sine (turning)", f"sine:{w:g},4"))
    return out


def main(bounds: list[float]) -> None:
    nominal = design_envelope_3d(PARAMS, cache=False)
    print(f"nominal 3-D: Z1 t* {nominal.Z1.t_star} rows {nominal.Z1.rows}; Z t* {nominal.Z.t_star} "
          f"rows {nominal.Z.rows} dim {nominal.Z.dim}; {nominal.Z1.seconds + nominal.Z.seconds:.1f} s")
    for w in bounds:
        spec = DisturbanceSpec(wind_max=(w, w))
        start = time.perf_counter()
        try:
            design = design_envelope_3d(PARAMS, cache=False, disturbance=spec)
        except DisturbanceTooLargeError as exc:
            print(f"wind {w:g} m/s: none ({time.perf_counter() - start:.1f} s), largest scale "
                  f"{exc.largest_scale:.3f}: {exc}")
            continue
        r = design.robust
        print(f"\nrobust 3-D, wind {w:g} m/s: {time.perf_counter() - start:.1f} s; Z1 t* {design.Z1.t_star} "
              f"rows {design.Z1.rows} ({design.Z1.seconds:.1f} s); Z t* {design.Z.t_star} rows "
              f"{design.Z.rows} dim {design.Z.dim} ({design.Z.seconds:.1f} s); worst margin Z1 "
              f"{r.worst_margin_Z1:.3f}, Z {r.worst_margin_Z:.3f}; margins {r.margins}")
        print(f"{'scenario':8} {'wind':22} {'design':8} {'viol':>5} {'between':>10} {'outside':>7} "
              f"{'max alt err':>11} {'rms alt err':>11} {'max wind':>8}")
        totals = {"robust": [0, 0.0, 0], "nominal": [0, 0.0, 0]}
        for name in SCENARIOS:
            from refgov.quadrotor.scenarios import get_scenario

            for label, flown in winds(w, get_scenario(name).duration):
                for kind, used in (("robust", design), ("nominal", nominal)):
                    s = run_scenario(name, PARAMS, design=used, wind=flown, with_ungoverned=False).summary
                    t = totals[kind]
                    t[0] += s["violations"]
                    t[1] = max(t[1], s["max_intersample_violation"])
                    t[2] += s["inadmissible_steps"]
                    print(f"{name:8} {label:22} {kind:8} {s['violations']:5d} "
                          f"{s['max_intersample_violation']:10.3g} {s['inadmissible_steps']:7d} "
                          f"{s['max_altitude_error_m']:11.4f} {s['rms_altitude_error_m']:11.4f} "
                          f"{s['max_wind_mps']:8.3f}")
        for kind, (v, b, o) in totals.items():
            print(f"total {kind}: {v} violating samples, worst between samples {b:.3g}, {o} outside the set")


if __name__ == "__main__":
    main([float(a) for a in sys.argv[1:]] or [1.0, 2.0])
