"""One governor step in microseconds: exact and bisection, each backend, beside a naive bisection.

States are replayed from governed runs (``result.s[k, 2:8]`` is x, ``result.v[k-1]`` is v_prev,
``result.v_nom[k]`` is v_nom), so the slack cache sees realistic consecutive steps. Every variant
is timed in the same process on the same states; run with ``python benchmarks/governor_step.py``.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from refgov.governors.polynomial import numba_available
from refgov.quadrotor.design import REFERENCE_INDEX


class NaiveBisection:
    """The baseline: 20 bisection trials, each lifting with ``basis.lift`` and testing ``H Z <= h``."""

    def __init__(self, design: Any, iterations: int = 20) -> None:
        self.H, self.h, self.basis = design.Z.H, design.Z.h, design.Z.basis
        self.decay = design.params.decay_factor
        self.iterations = iterations

    def _inside(self, x: np.ndarray, v: np.ndarray) -> bool:
        z = np.empty(8)
        z[[0, 1, 2, 4, 5, 6]] = x
        z[list(REFERENCE_INDEX)] = v
        return bool(np.all(self.H @ self.basis.lift(z) <= self.h + 1e-9))

    def step(self, x: np.ndarray, v_prev: np.ndarray, v_nom: np.ndarray) -> float:
        v_base = self.decay * v_prev
        low, high = 0.0, 1.0
        for _ in range(self.iterations):
            middle = 0.5 * (low + high)
            if self._inside(x, v_base + middle * (v_nom - v_base)):
                low = middle
            else:
                high = middle
        return low


def _cases(
    runs: Sequence[Any],
) -> list[list[tuple[np.ndarray, np.ndarray, np.ndarray]]]:
    return [
        [
            (r.s[k, 2:8].copy(), r.v[k - 1].copy(), r.v_nom[k].copy())
            for k in range(1, r.s.shape[0])
        ]
        for r in runs
    ]


def _time_steps(step: Any, cases: list[tuple[np.ndarray, ...]]) -> list[float]:
    clock = time.perf_counter
    out = []
    for case in cases:
        start = clock()
        step(*case)
        out.append(clock() - start)
    return out


def _summary(samples: list[float]) -> dict[str, float]:
    return {
        "median": statistics.median(samples),
        "min": min(samples),
        "max": max(samples),
        "n": float(len(samples)),
    }


def governor_step_timings(
    design: Any, runs: Sequence[Any], naive_stride: int = 10
) -> dict[str, dict[str, float]]:
    """Per-step seconds (median/min/max) of every governor variant on replayed runs.

    Parameters
    ----------
    design : refgov.quadrotor.design.EnvelopeDesign
    runs : sequence of SimulationResult
        Governed runs whose states are replayed, in order (consecutive steps).
    naive_stride : int
        The naive bisection is timed on every ``naive_stride``-th state only (it is slow and has
        no state across steps).

    Returns
    -------
    dict
        Keys ``"<method>/<backend>"`` for ``step_trusted`` (the simulation's lean path),
        ``"<method>/<backend>/checked"`` for the public ``step``, and ``"naive-bisection"``.
    """
    replay = _cases(runs)
    backends = ["numpy"] + (["numba"] if numba_available() else [])
    timings: dict[str, dict[str, float]] = {}
    for method in ("exact", "bisection"):
        for backend in backends:
            governor = design.reference_governor(method, backend)
            governor.step_trusted(*replay[0][0])  # compile / warm up
            lean, checked = [], []
            for cases in replay:
                governor.reset_cache()
                lean += _time_steps(governor.step_trusted, cases)
                governor.reset_cache()
                checked += _time_steps(governor.step, cases)
            timings[f"{method}/{backend}"] = _summary(lean)
            timings[f"{method}/{backend}/checked"] = _summary(checked)
    naive = NaiveBisection(design)
    timings["naive-bisection"] = _summary(
        [t for cases in replay for t in _time_steps(naive.step, cases[::naive_stride])]
    )
    return timings


def main() -> None:
    from refgov.quadrotor.design import design_envelope
    from refgov.quadrotor.parameters import QuadrotorParameters
    from refgov.runs import run_scenario

    params = QuadrotorParameters()
    design = design_envelope(params)
    runs = [
        run_scenario(name, params, design=design, with_ungoverned=False).result
        for name in ("paper-c", "paper-b", "ramp")
    ]
    timings = governor_step_timings(design, runs)
    baseline = timings["naive-bisection"]["median"]
    print(
        f"governor step on the paper's set ({design.Z.H.shape[0]} rows, {design.Z.H.shape[1]} coordinates),"
    )
    print("states replayed from governed paper-c, paper-b and ramp runs")
    print(f"{'variant':28s} {'median us':>10s} {'min':>8s} {'max':>9s} {'x naive':>8s}")
    for key, row in timings.items():
        print(
            f"{key:28s} {row['median'] * 1e6:10.2f} {row['min'] * 1e6:8.2f} {row['max'] * 1e6:9.1f}"
            f" {baseline / row['median']:8.1f}"
        )
    flights = []
    for _ in range(7):
        flights.append(
            run_scenario(
                "paper-c", params, design=design, with_ungoverned=False
            ).result.wall_seconds
        )
    print(
        f"governed 20 s paper-c flight: median {statistics.median(flights):.3f} s (min {min(flights):.3f}, max {max(flights):.3f})"
    )


if __name__ == "__main__":
    main()
