"""One governor step in microseconds: exact and bisection, each backend, beside a naive bisection.

States are replayed from governed runs (``result.s[k, 2:8]`` is x, ``result.v[k-1]`` is v_prev,
``result.v_nom[k]`` is v_nom), so the slack cache sees realistic consecutive steps. Every variant
is timed in the same process on the same states; run with ``python benchmarks/governor_step.py``.

:func:`policy_step_timings` then sets every policy's step beside the others (rg, cg, linear-rg,
clamp, none), each measured in its own flights of the same scenarios in the same run (a policy's
states depend on its own answers, so these are not replays).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from refgov.core.governors.polynomial import numba_available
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


def policy_step_timings(
    params: Any, design: Any, scenarios: Sequence[str] = ("paper-c", "paper-b", "ramp"),
    policies: Sequence[str] = ("rg", "cg", "linear-rg", "clamp", "none"),
) -> dict[str, dict[str, float]]:
    """Per-step seconds of every policy in its own flights (design plant), in this process.

    Returns
    -------
    dict
        ``policy -> {"median", "p99", "max", "n", "active"}``: step times over every sample but
        the first of each flight, and the share of samples at which the policy changed the
        reference (kappa < 1).
    """
    from refgov.quadrotor.linear_design import linear_envelope_design
    from refgov.flight.policies import make_policy
    from refgov.quadrotor.scenarios import get_scenario
    from refgov.flight.simulation import simulate

    linear = linear_envelope_design(params, design=design)
    timings: dict[str, dict[str, float]] = {}
    for name in policies:
        samples: list[float] = []
        active: list[float] = []
        for scenario in scenarios:
            spec = get_scenario(scenario)
            trajectory = spec.trajectory()
            policy = make_policy(name, design, params, trajectory=trajectory, linear_design=linear)
            result = simulate(params, trajectory, spec.initial_state(params), spec.duration, policy)
            samples += list(result.step_seconds[1:])
            active += list(result.kappa[1:] < 1.0)
        row = _summary(samples)
        row["p99"] = float(np.percentile(samples, 99.0))
        row["active"] = float(np.mean(active))
        timings[name] = row
    return timings


def main() -> None:
    from refgov.quadrotor.design import design_envelope
    from refgov.quadrotor.parameters import QuadrotorParameters
    from refgov.jobs.runs import run_scenario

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
    policies = policy_step_timings(params, design)
    reference = policies["rg"]["median"]
    print("every policy in its own paper-c, paper-b and ramp flights (design plant):")
    print(f"{'policy':12s} {'median us':>10s} {'p99 us':>9s} {'max us':>9s} {'x rg':>7s} {'active':>7s}")
    for key, row in policies.items():
        print(
            f"{key:12s} {row['median'] * 1e6:10.2f} {row['p99'] * 1e6:9.1f} {row['max'] * 1e6:9.0f}"
            f" {row['median'] / reference:7.2f} {row['active']:7.2f}"
        )


if __name__ == "__main__":
    main()
