"""Campaign benchmarks: each goal of issue 13 beside today's path, as ratios measured in one run.

1. One governed 20 s paper-c flight on the design plant: ``simulate`` (today) against the compiled
   loop (``refgov.flight.compiled.fly_design``); the start-up (the paper's initialisation, SLSQP,
   Python in both) reported apart, beside the full-row multi-start it replaced (every row given
   to SLSQP, every start solved: ``refgov.core.governors._start`` for the screening and the
   certificate). Goal <= 10 ms.
2. The same flight on the nonlinear plant: ``simulate`` with ``solve_ivp`` (today: the continuous
   inner loop, and the 1 kHz sampled one the compiled loop flies) against the compiled RK4 loop.
   Goal <= 50 ms. RotorPy's single flight is measured beside them.
3. Campaigns of governed 20 s flights (random cases, the default file) on 2 workers: design plant
   (goal: 10,000 in <= 3 min) and nonlinear plant (goal: 2,000 in <= 5 min), each beside the
   same campaign with ``implementation = "reference"`` (today's loops) on fewer flights.
4. Throughput against workers: the compiled design campaign on 1 and 2 workers (efficiency).

Times are medians (min-max) of repeats in this process, with one BLAS thread (what the Dask
workers run with: distributed's nanny sets ``OPENBLAS_NUM_THREADS=1``; on a busy 2-core machine the
BLAS threads of NumPy's larger products otherwise spin against the flight). The machine is shared,
so the ratios, measured minutes apart, are the meaningful numbers. ``--quick`` runs a tenth of the
campaigns.

    python benchmarks/campaign.py [--quick] [--skip-rotorpy]
"""

from __future__ import annotations

import os

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")  # before NumPy is imported (see the module docstring)

import argparse  # noqa: E402
import statistics  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from typing import Any  # noqa: E402

#: Goals of issue 13.
GOAL_DESIGN_FLIGHT_S = 0.010
GOAL_NONLINEAR_FLIGHT_S = 0.050
GOAL_DESIGN_CAMPAIGN = (10_000, 180.0)
GOAL_NONLINEAR_CAMPAIGN = (2_000, 300.0)


def _stats(samples: list[float]) -> str:
    return (f"{statistics.median(samples) * 1e3:8.1f} ms (min {min(samples) * 1e3:.1f}, "
            f"max {max(samples) * 1e3:.1f}, n={len(samples)})")


def single_flights(repeats: int, rotorpy: bool) -> dict[str, Any]:
    """Section 1-2: one governed 20 s paper-c flight on each path."""
    import numpy as np

    from refgov.flight import compiled as fast
    from refgov.flight.plants import make_plant
    from refgov.quadrotor.design import design_envelope
    from refgov.quadrotor.governor import EnvelopeGovernor
    from refgov.flight.policies import envelope_governor
    from refgov.quadrotor.parameters import QuadrotorParameters
    from refgov.quadrotor.scenarios import get_scenario
    from refgov.flight.simulation import simulate

    params = QuadrotorParameters()
    design = design_envelope(params, "full", cache=True)
    governor = EnvelopeGovernor(design)
    c_governor = envelope_governor(design, backend="c")  # the float64 C export, built by cc
    sc = get_scenario("paper-c")
    traj, s0 = sc.trajectory(), sc.initial_state(params)
    for g in (governor, c_governor):  # compile or load the loops
        fast.fly_design(params, traj, s0, 20.0, g)
        fast.fly_nonlinear(params, traj, s0, 1.0, g)

    def timed(fly: Any) -> tuple[list[float], list[float]]:
        walls, starts = [], []
        for _ in range(repeats):
            governor.governor.reset_cache()
            c_governor.governor.reset_cache()
            t0 = time.perf_counter()
            governor.reset(0.0, s0, np.zeros(2))  # warm the policy; the flight's own reset is timed
            starts.append(time.perf_counter() - t0)
            result = fly()
            walls.append(result.wall_seconds)
        return walls, starts

    print("\n== campaign 1. a governed 20 s paper-c flight on the design plant")
    py, _ = timed(lambda: simulate(params, traj, s0, 20.0, governor))
    co, _ = timed(lambda: fast.fly_design(params, traj, s0, 20.0, governor))
    cc, _ = timed(lambda: fast.fly_design(params, traj, s0, 20.0, c_governor))
    v_nom0 = simulate(params, traj, s0, 0.01, None).v_nom[0]

    def start_ups(policy: Any) -> list[float]:
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            policy.reset(0.0, s0, v_nom0)
            times.append(time.perf_counter() - t0)
        return times

    starts = start_ups(governor)
    full = EnvelopeGovernor(design)
    full.governor._start_rows = None  # the generic path: every row, every start
    full_starts = start_ups(full)
    np.testing.assert_allclose(full.reset(0.0, s0, v_nom0), governor.reset(0.0, s0, v_nom0),
                               rtol=0.0, atol=1e-9)
    start = statistics.median(starts)
    print(f"simulate (today)        {_stats(py)}")
    print(f"compiled loop           {_stats(co)}   ratio {statistics.median(py) / statistics.median(co):.1f}x")
    print(f"compiled loop, C step   {_stats(cc)}   ratio {statistics.median(py) / statistics.median(cc):.1f}x")
    print(f"  of which the start-up (SLSQP, Python in both): {_stats(starts)}; the full-row "
          f"multi-start {_stats(full_starts)}, ratio {statistics.median(full_starts) / start:.1f}x")
    print(f"  the compiled steps 1..1999: {(statistics.median(co) - start) * 1e3:.1f} ms (numba "
          f"kernel), {(statistics.median(cc) - start) * 1e3:.1f} ms (C export)")
    best = min(statistics.median(co), statistics.median(cc))
    print(f"goal <= {GOAL_DESIGN_FLIGHT_S * 1e3:.0f} ms: {'met' if best <= GOAL_DESIGN_FLIGHT_S else 'not met'}")
    out: dict[str, Any] = {"design_python_s": py, "design_compiled_s": co, "design_compiled_c_s": cc,
                           "start_s": start, "full_start_s": statistics.median(full_starts)}

    print("\n== campaign 2. the same flight on the nonlinear plant")
    continuous, _ = timed(lambda: simulate(params, traj, s0, 20.0, governor,
                                           plant=make_plant("nonlinear", params)))
    sampled, _ = timed(lambda: simulate(params, traj, s0, 20.0, governor,
                                        plant=make_plant("nonlinear", params, inner_rate_hz=1000)))
    rk4, _ = timed(lambda: fast.fly_nonlinear(params, traj, s0, 20.0, governor))
    rk4c, _ = timed(lambda: fast.fly_nonlinear(params, traj, s0, 20.0, c_governor))
    print(f"solve_ivp, continuous inner loop (today)  {_stats(continuous)}")
    print(f"solve_ivp, 1 kHz inner loop (reference)   {_stats(sampled)}")
    print(f"compiled RK4, 1 kHz inner loop            {_stats(rk4)}   ratio "
          f"{statistics.median(continuous) / statistics.median(rk4):.0f}x / "
          f"{statistics.median(sampled) / statistics.median(rk4):.0f}x")
    print(f"compiled RK4, C step                      {_stats(rk4c)}   ratio "
          f"{statistics.median(continuous) / statistics.median(rk4c):.0f}x / "
          f"{statistics.median(sampled) / statistics.median(rk4c):.0f}x")
    best = min(statistics.median(rk4), statistics.median(rk4c))
    print(f"goal <= {GOAL_NONLINEAR_FLIGHT_S * 1e3:.0f} ms: {'met' if best <= GOAL_NONLINEAR_FLIGHT_S else 'not met'}")
    out.update(nonlinear_continuous_s=continuous, nonlinear_sampled_s=sampled, nonlinear_rk4_s=rk4,
               nonlinear_rk4_c_s=rk4c)
    if rotorpy:
        from refgov.base.extras import available

        if available("rotorpy"):
            governor.governor.reset_cache()
            r = simulate(params, traj, s0, 20.0, governor, plant=make_plant("rotorpy", params))
            print(f"RotorPy (its own loop, 1 ms steps)        {r.wall_seconds * 1e3:8.1f} ms (n=1) = "
                  f"{r.wall_seconds / statistics.median(rk4):.0f}x the compiled nonlinear flight")
            out["rotorpy_s"] = r.wall_seconds
    return out


def _campaign(plant: str, count: int, implementation: str, workers: int) -> dict[str, Any]:
    from refgov.jobs.campaign import CampaignSpec, run_campaign

    spec = CampaignSpec.from_mapping({"count": count, "seed": 2026, "duration_s": 20.0,
                                      "plants": [plant], "implementation": implementation})
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        outcome = run_campaign(spec, out, workers=workers, progress=False, figures=False)
        wall = time.perf_counter() - t0
    s = outcome.summary
    assert s["completed_flights"] == count and not s["failed_flights"], s["errors"]
    return {"flights": count, "flight_seconds": s["flight_seconds"], "wall_seconds": wall,
            "per_flight_s": s["flight_seconds"] / count, "refused": s["refused_starts"]["count"],
            "violations": s["by_plant"][plant]["with_violations"]}


def campaigns(scale: float) -> dict[str, Any]:
    """Section 3-4: campaigns of governed 20 s flights, compiled beside today's loops; scaling."""
    out: dict[str, Any] = {}
    for number, plant, (goal_n, goal_s), reference_n in (
        ("3a", "design", GOAL_DESIGN_CAMPAIGN, 200),
        ("3b", "nonlinear", GOAL_NONLINEAR_CAMPAIGN, 40),
    ):
        n = max(20, int(goal_n * scale))
        print(f"\n== campaign {number}. {n} governed 20 s flights on the {plant} plant, 2 workers")
        compiled = _campaign(plant, n, "compiled", 2)
        with_c = _campaign(plant, n, "compiled-c", 2)
        reference = _campaign(plant, max(10, int(reference_n * max(scale, 0.1))), "reference", 2)
        projected = compiled["per_flight_s"] * goal_n
        print(f"compiled: {compiled['flights']} flights in {compiled['flight_seconds']:.1f} s of "
              f"flying ({compiled['wall_seconds']:.1f} s with the cluster's start and the files), "
              f"{compiled['flights'] / compiled['flight_seconds']:.1f} flights/s; "
              f"{compiled['refused']} refused starts, {compiled['violations']} flights with violations")
        print(f"compiled-c: {with_c['flights']} flights in {with_c['flight_seconds']:.1f} s of flying "
              f"({with_c['wall_seconds']:.1f} s), {with_c['flights'] / with_c['flight_seconds']:.1f} "
              f"flights/s ({compiled['flight_seconds'] / with_c['flight_seconds']:.2f}x compiled); "
              f"{with_c['violations']} flights with violations")
        projected = min(projected, with_c["per_flight_s"] * goal_n)
        print(f"today's loops ({'simulate' if plant == 'design' else 'simulate + solve_ivp, 1 kHz'}): "
              f"{reference['flights']} flights in {reference['flight_seconds']:.1f} s, "
              f"{reference['flights'] / reference['flight_seconds']:.2f} flights/s; ratio "
              f"{reference['per_flight_s'] / compiled['per_flight_s']:.1f}x per flight")
        print(f"{goal_n} flights: {projected:.0f} s of flying at this rate "
              f"({'measured' if n == goal_n else 'projected'}); goal <= {goal_s:.0f} s: "
              f"{'met' if projected <= goal_s else 'not met'}")
        out[plant] = {"compiled": compiled, "compiled-c": with_c, "reference": reference,
                      "projected_s": projected}

    n = max(20, int(2000 * scale))
    print(f"\n== campaign 4. throughput against workers: {n} compiled design flights")
    one = _campaign("design", n, "compiled", 1)
    two = _campaign("design", n, "compiled", 2)
    f1, f2 = n / one["flight_seconds"], n / two["flight_seconds"]
    print(f"1 worker: {f1:.1f} flights/s; 2 workers: {f2:.1f} flights/s; speed-up {f2 / f1:.2f}x, "
          f"efficiency {f2 / f1 / 2:.0%} ({os.cpu_count()} CPUs, shared)")
    out["scaling"] = {"one": f1, "two": f2, "efficiency": f2 / f1 / 2}
    return out


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a tenth of the campaigns, 3 repeats")
    parser.add_argument("--skip-rotorpy", action="store_true", help="no RotorPy flight")
    args = parser.parse_args(argv)
    results = single_flights(3 if args.quick else 7, rotorpy=not args.skip_rotorpy)
    results.update(campaigns(0.1 if args.quick else 1.0))
    return results


if __name__ == "__main__":
    main()
