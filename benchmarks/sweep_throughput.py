"""Throughput of the envelope sweep: flights per second on 1 and 2 workers of a LocalCluster.

Each run flies the same grid into a fresh output folder (nothing resumed), governed and
ungoverned (2 flights per point), and reports the flight phase alone (designs, from the cache,
and flights; no cluster start-up, no figures) and the whole run. The sets must be designable or
cached (``refgov design`` once beforehand).

    python benchmarks/sweep_throughput.py [--points N] [--duration S] [--chunk K]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=24, help="points per run (2 flights each)")
    parser.add_argument("--duration", type=float, default=20.0, help="flight length, s")
    parser.add_argument("--chunk", type=int, default=1, help="points per task")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()

    from refgov.quadrotor.design import design_envelope
    from refgov.quadrotor.parameters import QuadrotorParameters
    from refgov.jobs.sweep import SweepSpec, run_sweep

    params = QuadrotorParameters()
    t0 = time.perf_counter()
    design_envelope(params, "full")  # make sure the cache holds the sets
    print(f"sets ready in {time.perf_counter() - t0:.1f} s (cache)")
    n_rates = max(1, args.points // 3)
    rates = tuple(round(0.5 + 2.0 * i / max(1, n_rates - 1), 6) for i in range(n_rates))
    spec = SweepSpec(radius=(1.0, 1.8, 2.5), rate=rates, duration_s=args.duration)
    n_points = len(spec.points(params))
    print(f"{n_points} points x 2 flights of {args.duration:g} s, chunk {args.chunk}, "
          f"{os.cpu_count()} CPUs")
    results = {}
    for n in args.workers:
        with tempfile.TemporaryDirectory() as out:
            start = time.perf_counter()
            outcome = run_sweep(spec, params, out, workers=n, progress=False, figures=False,
                                chunk_size=args.chunk)
            wall = time.perf_counter() - start
        s = outcome.summary
        assert s["completed_points"] == n_points and s["governed"]["violations_max"] == 0
        results[n] = s["flights_per_second"]
        print(f"workers={n}: {s['flights_this_run']} flights in {s['flight_seconds']:.2f} s "
              f"-> {s['flights_per_second']:.2f} flights/s (whole run incl. cluster start "
              f"{wall:.2f} s -> {s['flights_this_run'] / wall:.2f} flights/s)")
    if 1 in results:
        for n, fps in results.items():
            if n != 1:
                print(f"scaling 1 -> {n} workers: x{fps / results[1]:.2f} "
                      f"(efficiency {fps / results[1] / n:.0%})")


if __name__ == "__main__":
    main()
