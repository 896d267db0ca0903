"""The speed table: the governor's step, its worst case, campaigns, the M7 step and the cold start.

Every row is measured in this run (the machine is shared: ratios within one run are the numbers
to read), each beside what it is compared with:

1. the in-loop step of governed paper-c (``run_scenario(...).result.step_seconds``, samples
   1..1999 of 3 flights): median, p99 and worst, against the float64 C export's ``refgov_step``
   through ctypes (:class:`refgov.export.build.CGovernor`) on the same states, and the rows the
   step evaluated (counts);
   and each state's least disturbed time of 5 calls (the worst of those is the step's own worst
   case; a single call's worst includes the machine preempting it);
2. the first step (the start-up) and the worst step of paper-b and paper-c flights, with the
   paper's minimisation (default) and with ``initialisation="segment"`` (10 ms sample period);
3. campaigns of governed 20 s flights on 2 workers, the default implementation: design plant
   and nonlinear plant, flights per second of flying (from the first task submitted to the last
   row journaled; the workers have loaded their compiled loops before) and of wall time (the
   cluster's start, the warm-up and the files included), and the same design flights on 1
   worker (the 1 -> 2 scaling);
4. the Cortex-M7 step (QEMU's instruction-counting plugin, as ``tests/export`` counts), minimal
   lifting, float32: median and worst instructions per step over a replayed paper-c flight;
5. the first ``refgov simulate paper-c`` on a fresh numba cache against the same command warm.

Run: ``python benchmarks/speed_table.py [--quick]`` (``make bench`` prints it first); ``--quick``
flies a tenth of the campaigns.
"""

from __future__ import annotations

import os

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")  # as on the campaign workers (benchmarks/campaign.py)

import argparse  # noqa: E402
import shutil  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

def step_rows(design: Any, flights: int = 3) -> dict[str, Any]:
    """Rows 1-3: the in-loop step and the C export's on the same states."""
    from refgov.export import generate_c
    from refgov.export.build import CGovernor, build_library
    from refgov.jobs.runs import run_scenario

    runs = [run_scenario("paper-c", design.params, design=design, with_ungoverned=False).result
            for _ in range(flights)]
    in_loop = np.concatenate([r.step_seconds[1:] for r in runs])
    states = [(r.s[k, 2:8].copy(), r.v[k - 1].copy(), r.v_nom[k].copy())
              for r in runs[:1] for k in range(1, r.samples)]
    export = generate_c(design, "float64")
    c = CGovernor(export, build_library(export))
    governor = design.reference_governor("exact", "numba")
    clock = time.perf_counter
    c_times, rows, same = [], [], 0
    for repeat in range(flights + 1):  # the first pass warms up
        for x, v_prev, v_nom in states:
            start = clock()
            answer = c.step_trusted(x, v_prev, v_nom)
            elapsed = clock() - start
            if repeat:
                c_times.append(elapsed)
            if repeat == 1:
                mine = governor.step_trusted(x, v_prev, v_nom)
                rows.append(int(governor._kernel_stats[0]))
                same += mine[1:] == answer[1:] and np.array_equal(mine[0], answer[0])
    # each state's least disturbed time of 5 calls (a preempted call is not the step's cost),
    # every call from the scratch the previous state left (the step remembers its last rows):
    # the worst of these is the step's own worst case; the same for the kernel call alone
    ints, reals, work = governor._grouped
    v, stats = np.empty(2), governor._kernel_stats
    kernel = governor._kernel
    governor.reset_cache()
    least, raw = [], []
    for x, v_prev, v_nom in states:
        before = work.copy()
        best_step = best_kernel = np.inf
        for _ in range(5):
            work[:] = before
            start = clock()
            governor.step_trusted(x, v_prev, v_nom)
            best_step = min(best_step, clock() - start)
            work[:] = before
            start = clock()
            kernel(ints, reals, work, x, v_prev, v_nom, v, stats)
            best_kernel = min(best_kernel, clock() - start)
        least.append(best_step)
        raw.append(best_kernel)
    return {"median": float(np.median(in_loop)), "p99": float(np.percentile(in_loop, 99.0)),
            "least_worst": float(max(least)), "least_median": float(np.median(least)),
            "kernel_median": float(np.median(raw)),
            "worst": float(in_loop.max()), "c_median": float(np.median(c_times)),
            "c_p99": float(np.percentile(c_times, 99.0)), "rows_median": float(np.median(rows)),
            "rows_max": int(max(rows)), "same": same, "states": len(states)}


def start_rows(design: Any) -> dict[str, float]:
    """Row 4: the worst step, the start-up included, of paper-b and paper-c, both start-ups."""
    from refgov.flight.simulation import simulate
    from refgov.quadrotor.governor import EnvelopeGovernor
    from refgov.quadrotor.scenarios import get_scenario

    out = {}
    for method in ("minimise", "segment"):
        for name in ("paper-b", "paper-c"):
            spec = get_scenario(name)
            starts, worst = [], []
            for _ in range(3):  # a new policy each time: the flight's own first call
                policy = EnvelopeGovernor(design, initialisation=method)
                result = simulate(design.params, spec.trajectory(),
                                  spec.initial_state(design.params), spec.duration, policy)
                starts.append(float(result.step_seconds[0]))
                worst.append(float(result.step_seconds.max()))
            out[f"{method}/{name}/start"] = float(np.median(starts))
            out[f"{method}/{name}/worst"] = float(np.median(worst))
    return out


def campaign_rows(scale: float) -> dict[str, float]:
    """Rows 5-6: flights per second of the default implementation on 2 workers."""
    from campaign import _campaign

    out = {"load_before": os.getloadavg()[0]}  # the machine is shared: say how busy it was
    for plant, count in (("design", 1000), ("nonlinear", 300)):
        n = max(20, int(count * scale))
        result = _campaign(plant, n, "compiled", 2)
        out[plant] = n / result["flight_seconds"]
        out[f"{plant}_wall"] = n / result["wall_seconds"]
        out[f"{plant}_n"] = n
    n = out["design_n"]  # the same flights on one worker, in the same run: the 1 -> 2 scaling
    out["design_one"] = n / _campaign("design", n, "compiled", 1)["flight_seconds"]
    out["design_one_n"] = n
    out["load_after"] = os.getloadavg()[0]
    return out


def m7_rows(design_minimal: Any) -> dict[str, int] | None:
    """Row 7: QEMU Cortex-M7 instructions per step, minimal lifting, float32 (None: no tools)."""
    from c_export import flight_inputs

    from refgov.export import generate_c
    from refgov.export.verify import build_cortex_m7, build_plugin, missing_cross_tools, run_cortex_m7

    if missing_cross_tools():
        return None
    work = Path(tempfile.mkdtemp(prefix="refgov-speed-m7-"))
    try:
        export = generate_c(design_minimal, "float32")
        build = build_cortex_m7(export, work / "m7")
        inputs = flight_inputs(design_minimal, "c-float32")
        _, counts = run_cortex_m7(build, export, inputs, work / "m7", build_plugin(work / "plugin"))
        assert counts is not None
        return {"median": int(np.median(counts)), "worst": int(counts.max())}
    finally:
        shutil.rmtree(work, ignore_errors=True)


def cold_start_rows() -> dict[str, dict[str, float]]:
    """Row 8: ``refgov simulate paper-c`` (and ``--plant nonlinear``) on a fresh numba cache, then
    the same command warm (benchmarks/cold_start.py: the faster of two warm runs)."""
    from cold_start import measure

    return {label: {"cold": r["fresh"], "warm": r["warm"]} for label, r in measure().items()}


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a tenth of the campaigns")
    args = parser.parse_args(argv)
    from refgov.quadrotor.design import design_envelope
    from refgov.quadrotor.parameters import QuadrotorParameters

    params = QuadrotorParameters()
    design = design_envelope(params)
    step = step_rows(design)
    start = start_rows(design)
    campaigns = campaign_rows(0.1 if args.quick else 1.0)
    m7 = m7_rows(design_envelope(params, "minimal"))
    cold = cold_start_rows()

    us = 1e6
    print("\n== 0. the speed table (every row measured in this run)")
    print(f"{'figure':62s} {'measured':>26s} {'goal':>16s}")

    def row(figure: str, value: str, goal: str) -> None:
        print(f"{figure:62s} {value:>26s} {goal:>16s}")

    ratio = step["median"] / step["c_median"]
    row("in-loop step, governed paper-c, median", f"{step['median'] * us:.1f} us = {ratio:.2f}x C",
        "<= 1.25x C")
    row("float64 C export refgov_step (ctypes), same states, median",
        f"{step['c_median'] * us:.1f} us", "(yardstick)")
    row("in-loop p99", f"{step['p99'] * us:.1f} us = {step['p99'] / step['median']:.1f}x median",
        "<= 3x median")
    row("in-loop worst (samples 1..1999 of 3 flights, preemption included)",
        f"{step['worst'] * us:.0f} us = {step['worst'] / step['median']:.0f}x median", "")
    row("worst state's step, least of 5 calls (the step's own worst)",
        f"{step['least_worst'] * us:.1f} us = {step['least_worst'] / step['least_median']:.1f}x "
        "its median", "")
    row("policy wrapper: step_trusted / the kernel call alone (least of 5, medians)",
        f"{step['least_median'] * us:.2f} / {step['kernel_median'] * us:.2f} us", "")
    row("rows evaluated per step, median / worst (count)",
        f"{step['rows_median']:.0f} / {step['rows_max']}", "")
    row("C answers equal to the Python step's, bit for bit (count)",
        f"{step['same']} of {step['states']}", "all")
    for method in ("minimise", "segment"):
        for name in ("paper-b", "paper-c"):
            first, worst = start[f"{method}/{name}/start"], start[f"{method}/{name}/worst"]
            row(f"{name}, start-up {method!r}: first step / worst step (median of 3)",
                f"{first * 1e3:.2f} / {worst * 1e3:.2f} ms", "<= 2 ms")
    for plant, goal in (("design", 150), ("nonlinear", 60)):
        row(f"campaign, {campaigns[f'{plant}_n']:,} governed 20 s {plant} flights, 2 workers",
            f"{campaigns[plant]:.0f} flights/s ({campaigns[f'{plant}_wall']:.0f} wall)",
            f">= {goal} flights/s")
    row(f"  1 -> 2 workers ({campaigns['design_one_n']} design flights on 1)",
        f"{campaigns['design_one']:.0f} -> {campaigns['design']:.0f} flights/s = "
        f"{campaigns['design'] / campaigns['design_one']:.2f}x", "2x")
    if m7 is None:
        row("Cortex-M7, minimal float32, instructions per step", "(no cross tools)", "")
    else:
        row("Cortex-M7, minimal float32, instructions per step, median / worst",
            f"{m7['median']:,} / {m7['worst']:,}", "<= 30,000 / 40,000")
    for label, times in cold.items():
        row(f"first `refgov {label}`, fresh numba cache / warm",
            f"{times['cold']:.1f} s / {times['warm']:.1f} s = {times['cold'] / times['warm']:.1f}x",
            "<= 2x warm")
    print("(campaign flights/s: per second of flying, as benchmarks/campaign.py; wall: with the "
          "cluster's start, the workers' warm-up and the files; load average "
          f"{campaigns['load_before']:.1f} before the campaigns, {campaigns['load_after']:.1f} after)")
    return {"step": step, "start": start, "campaigns": campaigns, "m7": m7, "cold": cold}


if __name__ == "__main__":
    main()
