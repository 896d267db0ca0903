"""Baseline timings of the maximal-output-admissible-set algorithms.

``naive_moas_seconds_per_iteration`` times the textbook reference method (one
``scipy.optimize.linprog`` per candidate row per step) on a truncated horizon, so that a
benchmark can extrapolate the full run without waiting minutes for it.

Run as a script on an ``.npz`` file holding ``A``, ``H``, ``h`` (without one: the quadrotor's
lifted O_inf,Z problem, built as ``refgov.quadrotor.design`` builds it)::

    python benchmarks/moas_baseline.py [PROBLEM.npz] [--naive-iterations 10]
    python benchmarks/moas_baseline.py [PROBLEM.npz] --full-reference   # the real thing, slow
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from numpy.typing import ArrayLike

from refgov.base.errors import IterationLimitError
from refgov.core.sets.moas import maximal_admissible_set

__all__ = ["naive_moas_seconds_per_iteration", "naive_moas_step_seconds"]


def naive_moas_step_seconds(
    A: ArrayLike, H: ArrayLike, h: ArrayLike, iterations: int
) -> list[float]:
    """Wall time of each of the first ``iterations`` steps of the reference method.

    Parameters
    ----------
    A, H, h : array_like
        The system ``x+ = A x`` and its constraints ``H x <= h``.
    iterations : int
        Steps to run (fewer if the set is determined earlier).

    Returns
    -------
    list of float
        Seconds spent in step ``t = 0, 1, ...`` (the cost of a step grows with the rows kept).
    """
    stamps: list[float] = []

    def progress(t: int, rows_total: int, rows_active: int) -> None:
        stamps.append(time.perf_counter())

    start = time.perf_counter()
    try:
        maximal_admissible_set(
            A, H, h, method="reference", max_iterations=iterations, remove_redundant=False,
            progress=progress,
        )
    except IterationLimitError:
        pass
    # The first stamp also holds the checks before the loop (negligible next to the LPs).
    return list(np.diff([start, *stamps]))


def naive_moas_seconds_per_iteration(
    A: ArrayLike, H: ArrayLike, h: ArrayLike, iterations: int
) -> float:
    """Mean wall time of one step of the reference method over the first ``iterations`` steps.

    Parameters
    ----------
    A, H, h : array_like
        The system ``x+ = A x`` and its constraints ``H x <= h``.
    iterations : int
        Steps to run (fewer if the set is determined earlier).

    Returns
    -------
    float
        Seconds per step. The LPs grow with the rows kept, so later steps cost more than this
        mean: ``t_star + 1`` times this number is a *lower* estimate of the full reference run.
    """
    steps = naive_moas_step_seconds(A, H, h, iterations)
    return float(np.mean(steps)) if steps else 0.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("problem", nargs="?", default=None,
                        help=".npz with arrays A, H, h (default: the quadrotor's lifted problem)")
    parser.add_argument("--naive-iterations", type=int, default=10)
    parser.add_argument("--repeats", type=int, default=5, help="timed runs of the fast method")
    parser.add_argument("--full-reference", action="store_true",
                        help="also run the reference method to the end (minutes)")
    args = parser.parse_args()
    if args.problem is None:
        from run import lifted_problem

        from refgov.quadrotor.parameters import QuadrotorParameters

        problem = lifted_problem(QuadrotorParameters())[1]
        A, H, h = problem["A"], problem["H"], problem["h"]
    else:
        data = np.load(args.problem)
        A, H, h = data["A"], data["H"], data["h"]
    print(f"problem: n = {A.shape[0]}, {H.shape[0]} constraint rows")

    # One warm-up run (imports, HiGHS start-up), then median, min and max over --repeats runs.
    maximal_admissible_set(A, H, h, method="fast")
    runs = [maximal_admissible_set(A, H, h, method="fast") for _ in range(args.repeats)]
    fast = runs[0]
    seconds = [r.seconds for r in runs]
    fast_median = float(np.median(seconds))
    print(f"fast:      {fast_median:8.3f} s median (min {min(seconds):.3f}, max {max(seconds):.3f},"
          f" n={len(seconds)})  t* = {fast.t_star}  rows kept = {fast.rows_total}"
          f"  non-redundant = {fast.rows}  LPs = {fast.lp_count}"
          f"  certificates = {fast.certificates}")

    steps = naive_moas_step_seconds(A, H, h, args.naive_iterations)
    per_step = float(np.mean(steps))
    estimate = per_step * (fast.t_star + 1)
    print(f"reference: {per_step:8.3f} s/step over {len(steps)} steps "
          f"(first {steps[0]:.3f} s, last {steps[-1]:.3f} s)")
    print(f"reference, extrapolated (lower estimate, {fast.t_star + 1} steps): {estimate:8.1f} s"
          f"  ratio >= {estimate / fast_median:6.0f}x")

    if args.full_reference:
        ref = maximal_admissible_set(A, H, h, method="reference")
        same = ref.polyhedron.same_representation(fast.polyhedron)
        print(f"reference: {ref.seconds:8.3f} s  t* = {ref.t_star}  rows kept = {ref.rows_total}"
              f"  non-redundant = {ref.rows}  LPs = {ref.lp_count}  same set: {same}")
        print(f"measured ratio: {ref.seconds / fast_median:6.0f}x (to the median fast run)")


if __name__ == "__main__":
    main()
