"""refgov's benchmark suite: every figure beside a naive baseline measured in the same run.

Run with ``make bench`` (or ``python benchmarks/run.py [--quick]``). It prints:

0. **The speed table** (``benchmarks/speed_table.py``, in its own process): the in-loop governor
   step against the C export's on the same states, p99 and worst, the worst step with each
   start-up against the sample period, campaign throughput, the Cortex-M7 step and the cold
   start against the warm one.
1. **Offline**: O_inf,Z for the paper's 44-dim lifting from scratch (no cache), median/min/max
   over repeats, against the textbook reference method (one ``scipy.optimize.linprog`` per
   candidate row per iteration, no retirement, no warm start) run once to the end (about 1.5
   minutes here). ``--quick`` times it on a truncated horizon instead and extrapolates per
   iteration, which gives a lower bound (later iterations hold more rows and cost more).
2. **Online**: one governor step (lift, membership, exact kappa) and the bisection step, each
   backend, on states replayed from governed paper-c, paper-b and ramp flights, against a plain
   bisection that rebuilds the lifted state with ``basis.lift`` and tests ``H Z <= h`` at each of
   its 20 trials (``benchmarks/governor_step.py``).
3. **Simulation**: a governed 20 s paper-c flight (2,000 samples) against real time and against
   a naive loop (``solve_ivp`` per sample, plain bisection governor).
4. **Memory**: peak resident memory (VmHWM) of ``refgov design --no-cache``, a subprocess per
   lifting, beside the same imports computing nothing.
5. **Scaling**: t*, rows and seconds for the minimal and the full lifting, discrete and
   continuous reference decay, and a degree-3 example of the generic core.
6. **The C export** (``benchmarks/c_export.py``): table and code bytes, stack, QEMU Cortex-M7
   instruction counts per step (median, worst) over a replayed paper-c flight, callgrind's
   host count, and the host step of the C export against the numba kernel, as a ratio.
7. **Campaigns** (``benchmarks/campaign.py``, in its own process: one BLAS thread, as on the Dask
   workers): the compiled design and nonlinear flights beside ``simulate``, RotorPy's single
   flight, campaigns of 10,000 design and 2,000 nonlinear flights beside today's loops, and the
   throughput on 1 and 2 workers.
8. **Robust designs** (``benchmarks/robust_design.py``): the wind and the rigid-body designs
   beside the nominal design of the same vehicle, and the tube with its region rows untightened
   beside the plain tube.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from c_export import main as c_export_section  # noqa: E402
from governor_step import NaiveBisection, governor_step_timings  # noqa: E402
from moas_baseline import naive_moas_step_seconds  # noqa: E402

from refgov.core.lifting import lifted_dynamics, monomial_basis, polynomial_constraint_rows  # noqa: E402
from refgov.quadrotor.design import compute_envelope_design  # noqa: E402
from refgov.quadrotor.closed_loop import augmented_generator  # noqa: E402
from refgov.quadrotor.parameters import QuadrotorParameters  # noqa: E402
from refgov.jobs.runs import run_scenario  # noqa: E402
from refgov.core.sets.moas import maximal_admissible_set  # noqa: E402


def stats(samples: list[float]) -> tuple[float, float, float]:
    """Median, min, max."""
    return statistics.median(samples), min(samples), max(samples)


def fmt_s(samples: list[float], unit: str = "s", scale: float = 1.0) -> str:
    med, lo, hi = stats([x * scale for x in samples])
    return f"{med:10.4g} {unit} (min {lo:.4g}, max {hi:.4g}, n={len(samples)})"


def repeat(fn: Callable[[], object], n: int) -> list[float]:
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def lifted_problem(params: QuadrotorParameters):  # noqa: ANN201
    """The lifted system and its rows exactly as the design builds them (for the baselines)."""
    captured: dict[str, np.ndarray] = {}
    import refgov.quadrotor.design as design_module

    real = design_module.maximal_admissible_set

    def capture(A, H, h, **kw):  # noqa: ANN001, ANN202
        captured.update(A=np.asarray(A), H=np.asarray(H), h=np.asarray(h))
        return real(A, H, h, **kw)

    design_module.maximal_admissible_set = capture
    try:
        design = compute_envelope_design(params, "full")
    finally:
        design_module.maximal_admissible_set = real
    return design, captured


def offline(params: QuadrotorParameters, repeats: int, naive_iterations: int,
            full_naive: bool) -> dict:
    print("\n== 1. offline: O_inf,Z, full 44-dim lifting, from scratch")
    design, problem = lifted_problem(params)
    A, H, h = problem["A"], problem["H"], problem["h"]
    fast = repeat(lambda: maximal_admissible_set(A, H, h), repeats)
    result = maximal_admissible_set(A, H, h)
    whole = repeat(lambda: compute_envelope_design(params, "full"), max(1, repeats // 2))
    print(f"fast O_inf,Z               {fmt_s(fast)}   t*={result.t_star} rows={result.rows} "
          f"(iteration rows {result.rows_total}, {result.lp_count} LPs)")
    print(f"whole design (Z1 + Z)      {fmt_s(whole)}")
    out = {"fast_s": stats(fast), "design_s": stats(whole), "t_star": result.t_star,
           "rows": result.rows, "design": design}
    if full_naive:
        t0 = time.perf_counter()
        naive = maximal_admissible_set(A, H, h, method="reference")
        naive_s = time.perf_counter() - t0
        same = naive.polyhedron.same_representation(result.polyhedron)
        ratio = naive_s / statistics.median(fast)
        print(f"naive (reference method), whole run: {naive_s:.1f} s, t*={naive.t_star}, "
              f"rows={naive.rows}, same rows as fast: {same}")
        print(f"ratio naive / fast (median): {ratio:.0f}x "
              f"(range {naive_s / max(fast):.0f}x-{naive_s / min(fast):.0f}x over the fast runs)")
        out.update(naive_s=naive_s, ratio=ratio)
    else:
        steps = naive_moas_step_seconds(A, H, h, naive_iterations)
        per_iter = float(np.mean(steps))
        naive_est = per_iter * (result.t_star + 1)
        print(f"naive, first {len(steps)} iterations: {sum(steps):.2f} s, {per_iter:.3f} "
              f"s/iteration (last {steps[-1]:.3f} s)")
        print(f"naive extrapolated to t*+1 = {result.t_star + 1} iterations: >= {naive_est:.1f} s "
              f"(a lower bound: later iterations hold more rows and cost more)")
        print(f"ratio naive / fast         >= {naive_est / statistics.median(fast):.0f}x")
        out.update(naive_estimate_s=naive_est)
    return out


def online(params: QuadrotorParameters, design, repeats: int) -> dict:  # noqa: ANN001
    print("\n== 2. online: one governor step on states replayed from governed runs")
    runs = [run_scenario(name, params, design=design, with_ungoverned=False).result
            for name in ("paper-c", "paper-b", "ramp")]
    timings = governor_step_timings(design, runs)
    for _ in range(repeats - 1):  # repeat; keep each variant's least disturbed median
        for key, row in governor_step_timings(design, runs).items():
            if row["median"] < timings[key]["median"]:
                timings[key] = row
    baseline = timings["naive-bisection"]["median"]
    print(f"set: {design.Z.rows} rows over {design.Z.dim} coordinates; paper-c, paper-b, ramp")
    print(f"{'variant':28s} {'median us':>10s} {'min':>8s} {'max':>9s} {'x naive':>8s}")
    for key, row in timings.items():
        print(f"{key:28s} {row['median'] * 1e6:10.2f} {row['min'] * 1e6:8.2f} "
              f"{row['max'] * 1e6:9.1f} {baseline / row['median']:8.1f}")
    return timings


def naive_simulation(params: QuadrotorParameters, design, duration: float) -> float:  # noqa: ANN001
    """A textbook loop: solve_ivp per sample, plain bisection governor, r1/r2 per sample."""
    from scipy.integrate import solve_ivp

    from refgov.quadrotor.control import nominal_reference
    from refgov.quadrotor.scenarios import get_scenario

    spec = get_scenario("paper-c")
    traj = spec.trajectory()
    s = spec.initial_state(params)
    F = augmented_generator(params)
    plain = NaiveBisection(design)
    v = np.zeros(2)
    t0 = time.perf_counter()
    for k in range(int(round(duration / params.Ts))):
        t = k * params.Ts
        v_nom = np.asarray(nominal_reference(params, s, traj.flat(t)), dtype=float).reshape(2)
        kappa = plain.step(s[2:8], v, v_nom)
        base = params.decay_factor * v
        v = base + kappa * (v_nom - base)
        sol = solve_ivp(lambda _t, y: F[:8, :8] @ y + F[:8, 8:] @ v, (t, t + params.Ts), s,
                        rtol=1e-9, atol=1e-12)
        s = sol.y[:, -1]
    return time.perf_counter() - t0


def simulation(params: QuadrotorParameters, design, repeats: int) -> dict:  # noqa: ANN001
    print("\n== 3. simulation: governed paper-c, 20 s, 2,000 samples (set already designed)")
    walls = []
    for _ in range(repeats):
        run = run_scenario("paper-c", params, design=design, with_ungoverned=False)
        walls.append(run.result.wall_seconds)
    naive = naive_simulation(params, design, 20.0)
    print(f"refgov flight loop  {fmt_s(walls)}  = {20.0 / statistics.median(walls):.0f}x real time")
    print(f"naive loop          {naive:10.4g} s          ratio naive / refgov "
          f"{naive / statistics.median(walls):.0f}x")
    return {"wall_s": stats(walls), "naive_s": naive}


def memory() -> dict:
    print("\n== 4. memory: peak resident memory of `refgov design --no-cache`")
    out = {}
    for lifting in ("minimal", "full"):
        with tempfile.TemporaryDirectory() as tmp:
            env = dict(os.environ, REFGOV_CACHE_DIR=tmp)
            # VmHWM is this process's own high-water mark (getrusage's ru_maxrss would carry the
            # parent's peak across fork and exec on Linux).
            code = (
                "import sys; from refgov.cli import main; "
                f"rc = main(['design', '--no-cache', '--json', '--lifting', '{lifting}']); "
                "hwm = [l for l in open('/proc/self/status') if l.startswith('VmHWM')][0]; "
                "sys.stderr.write(hwm.split()[1])"
            )
            proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                  env=env, check=True)
        rss_mb = int(proc.stderr.strip().splitlines()[-1]) / 1024.0
        summary = json.loads(proc.stdout)
        rows = summary["Z"]["rows_total"]
        out[lifting] = {"peak_rss_mb": rss_mb, "rows_total": rows}
        print(f"{lifting:8s} peak RSS {rss_mb:7.1f} MB  (iteration rows {rows}, "
              f"dim {summary['Z']['dim']})")
    baseline_code = "import refgov.cli, refgov.quadrotor.design; hwm = [l for l in open('/proc/self/status') if l.startswith('VmHWM')][0]; print(hwm.split()[1])"
    idle = int(subprocess.run([sys.executable, "-c", baseline_code], capture_output=True,
                              text=True, check=True).stdout.strip()) / 1024.0
    print(f"(the same imports without computing anything: {idle:.1f} MB; the rows of the "
          f"full design take {out['full']['rows_total'] * 44 * 8 / 2**20:.2f} MB)")
    return out


def degree_three_example() -> tuple[int, int, int, float]:
    """A 3-state system, a cubic constraint, lifted at degree 3 (19 coordinates)."""
    A = np.array([[0.95, 0.10, 0.0], [0.0, 0.90, 0.05], [0.0, 0.0, 0.85]])
    basis = monomial_basis(3, 3)
    Phi = lifted_dynamics(A, basis)
    # |x0 x1 x2 + 0.5 x0^3| <= 0.05, plus a box on every lifted coordinate.
    exps = np.array([[1, 1, 1], [3, 0, 0]])
    coeffs = np.array([[1.0, 0.5]])
    H_p, h_p = polynomial_constraint_rows(coeffs, exps, -0.05, 0.05, basis)
    box = np.ones(basis.size)
    H = np.vstack([H_p, np.eye(basis.size), -np.eye(basis.size)])
    h = np.concatenate([h_p, box, box])
    r = maximal_admissible_set(Phi, H, h)
    return basis.size, r.t_star, r.rows, r.seconds


def scaling(params: QuadrotorParameters) -> list[dict]:
    print("\n== 5. scaling: t*, rows and seconds of both sets")
    print(f"{'lifting':8s} {'decay':10s} {'Z1 t*':>6s} {'Z1 rows':>8s} {'Z dim':>6s} {'Z t*':>6s} "
          f"{'Z rows':>7s} {'iter rows':>9s} {'seconds':>8s}")
    rows = []
    for decay in ("discrete", "continuous"):
        for lifting in ("minimal", "full"):
            p = params.replace(reference_decay=decay)
            t0 = time.perf_counter()
            d = compute_envelope_design(p, lifting)
            secs = time.perf_counter() - t0
            rows.append({"lifting": lifting, "decay": decay, "Z1": d.Z1.summary(), "Z": d.Z.summary(),
                         "seconds": secs})
            print(f"{lifting:8s} {decay:10s} {d.Z1.t_star:6d} {d.Z1.rows:8d} {d.Z.dim:6d} "
                  f"{d.Z.t_star:6d} {d.Z.rows:7d} {d.Z.rows_total:9d} {secs:8.2f}")
    n, t_star, nrows, secs = degree_three_example()
    print(f"degree-3 generic example: dim {n}, t* {t_star}, rows {nrows}, {secs:.2f} s")
    print("paper (Sec. IV): Z1 t* 84, 252 rows; Z t* 142, 390 rows")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description="refgov benchmarks")
    parser.add_argument("--quick", action="store_true",
                        help="fewer repeats; the naive MOAS on a truncated horizon, extrapolated")
    args = parser.parse_args()
    repeats = 2 if args.quick else 5
    print(f"refgov benchmarks on {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, Python {platform.python_version()}")
    speed_table(args.quick)
    params = QuadrotorParameters()
    off = offline(params, repeats=3 if args.quick else 9, naive_iterations=10,
                  full_naive=not args.quick)
    design = off.pop("design")
    online(params, design, repeats=2 if args.quick else 3)
    simulation(params, design, repeats=repeats)
    memory()
    scaling(params)
    c_export_section()
    campaigns(args.quick)
    robust_designs()


def speed_table(quick: bool) -> None:
    """Section 0: ``benchmarks/speed_table.py`` in a subprocess (one BLAS thread, as on workers)."""
    script = Path(__file__).resolve().parent / "speed_table.py"
    subprocess.run([sys.executable, str(script)] + (["--quick"] if quick else []), check=True)


def robust_designs() -> None:
    """Section 8: ``benchmarks/robust_design.py`` (the robust designs beside the nominal one)."""
    script = Path(__file__).resolve().parent / "robust_design.py"
    subprocess.run([sys.executable, str(script)], check=True)


def campaigns(quick: bool) -> None:
    """Section 7: ``benchmarks/campaign.py`` in a subprocess (its own BLAS thread setting)."""
    print("\n== 7. campaigns: compiled flight loops and randomised campaigns (benchmarks/campaign.py)")
    script = Path(__file__).resolve().parent / "campaign.py"
    subprocess.run([sys.executable, str(script)] + (["--quick"] if quick else []), check=True)


if __name__ == "__main__":
    main()
