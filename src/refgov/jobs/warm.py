"""Compile refgov's numba kernels into numba's on-disk cache once, at set-up (``make`` runs it).

``python -m refgov.jobs.warm`` builds the default design (from the design cache when it is
there), and runs each compiled piece a command needs once, on a short flight: the governor's
step (its exact-only variant and the full one), the compiled design, nonlinear and tilt-loop
flights (campaigns) and their judging, the design and nonlinear loops stepping the C export
(when a C compiler is there), the command governor's search, the sorted-cache step the
tests compare the governor's step with, and the BLAS-free product of a design from scratch. A
later command then loads the machine code instead of compiling it (on a fresh cache, the first
``refgov simulate paper-c`` steps in NumPy while a child compiles the governor's step,
:mod:`refgov.core.governors._background_compile`; compiled flights compile their loops for
several seconds). Without numba
(no ``refgov[fast]``) there is nothing to compile and it says so.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

from refgov.base.extras import available


def warm() -> float:
    """Compile (or load) every kernel once; returns the seconds it took.

    Returns
    -------
    float
        Wall seconds of the warm-up (about 0.1 s when the cache is already warm, and the
        design's own time on a fresh design cache).
    """
    start = time.perf_counter()
    from refgov.core.governors.command import CommandGovernor
    from refgov.base.errors import ConfigError
    from refgov.core import reproducible
    from refgov.export.build import host_compiler
    from refgov.flight.policies import envelope_governor
    from refgov.flight import compiled
    from refgov.flight.metrics import intersample_fractions
    from refgov.quadrotor.design import design_envelope
    from refgov.quadrotor.governor import EnvelopeGovernor
    from refgov.quadrotor.parameters import QuadrotorParameters
    from refgov.quadrotor.scenarios import get_scenario

    params = QuadrotorParameters()
    design = design_envelope(params)
    scenario = get_scenario("paper-c")
    trajectory, s0 = scenario.trajectory(), scenario.initial_state(params)
    policy = EnvelopeGovernor(design)  # the governor's step (its exact-only variant)
    EnvelopeGovernor(design, kappa_method="bisection")  # the full step (--kappa bisection)
    for fly in (compiled.fly_design, compiled.fly_nonlinear):  # the loops and their judging
        fly(params, trajectory, s0, 0.05, policy).max_intersample_violation()
    # the design flight's judging at other fractions, and the tilt inner loop's flight
    compiled.fly_design(params, trajectory, s0, 0.05).record.intersample_excess(
        intersample_fractions(1))
    compiled.fly_nonlinear(params, trajectory, s0, 0.05, policy, inner_loop="tilt")
    # the same loops stepping the float64 C export (a ctypes pointer is another argument type:
    # the campaigns' "compiled-c", the demo's default where a C compiler exists)
    try:
        host_compiler()
    except ConfigError:
        pass
    else:
        c_policy = envelope_governor(design, backend="c")
        for fly in (compiled.fly_design, compiled.fly_nonlinear):
            fly(params, trajectory, s0, 0.05, c_policy)
    command = CommandGovernor.from_set(design.Z)
    command.step(np.zeros(6), np.zeros(2), np.array([3.0, -3.0]))  # the command governor's search
    # the sorted-slack-cache step, the grouped step's cross-check (the tests call it)
    from refgov.core.governors._cached_kernel import governor_step

    arrays, cache, settings, stats = policy.governor.kernel_arguments()
    governor_step(*arrays[:11], np.zeros(6), np.zeros(2), np.zeros(2), *cache, *settings,
                  np.empty(2), stats)
    # the BLAS-free product a design computed from scratch switches to (refgov.core.reproducible)
    kernel = reproducible._compiled_kernel(reproducible._COMPILED_AFTER_FLOPS)
    if kernel is not None:
        kernel(np.ones((2, 2)), np.ones((2, 2)))
    return time.perf_counter() - start


def main() -> int:
    """``python -m refgov.jobs.warm``: one line on what was done."""
    if not available("numba"):
        print("refgov: numba is not installed (refgov[fast]): nothing to compile")
        return 0
    from refgov.core.governors._background_compile import FOREGROUND_VARIABLE

    # the governor's step compiles here, not in a background child the set-up would not wait for
    os.environ[FOREGROUND_VARIABLE] = "1"
    seconds = warm()
    print(f"refgov: numba kernels compiled and cached ({seconds:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
