"""The C export: table sizes, host step against the numba kernel, Cortex-M7 instruction counts.

For each lifting and precision: the manifest's table bytes and, when the Cortex-M7 tools are
installed, the governor's code size, its stack bound and the QEMU instruction counts of every
``refgov_step`` over a replayed paper-c flight (governed by the float32 export itself), median
and worst. On the host, one run times the C step (ctypes, float64) and the numba kernel on the
same states and prints their ratio, and callgrind counts the host instructions per step.

Run: ``python benchmarks/c_export.py`` (``make bench`` runs it as section 6).
"""

from __future__ import annotations

import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from refgov.export import generate_c
from refgov.export.build import CGovernor, build_library
from refgov.export.verify import (
    build_cortex_m7,
    build_host_replay,
    build_plugin,
    callgrind_instructions,
    missing_cross_tools,
    run_cortex_m7,
)
from refgov.quadrotor.design import design_envelope
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.jobs.runs import run_scenario


def flight_inputs(design, backend: str) -> np.ndarray:  # noqa: ANN001
    """``[x, v_prev, v_nom]`` of every step of a governed paper-c flight."""
    run = run_scenario("paper-c", design.params, design=design, with_ungoverned=False,
                       backend=backend).result
    return np.column_stack([run.s[1:, 2:8], run.v[:-1], run.v_nom[1:]])


def host_ratio(design, inputs: np.ndarray, repeats: int = 5) -> dict:  # noqa: ANN001
    """Median per-step time of the C export (float64, ctypes) and of the numba kernel, one run."""
    export = generate_c(design, "float64")
    c = CGovernor(export, build_library(export))
    numba = design.reference_governor(backend="numba")
    states = [(row[:6].copy(), row[6:8].copy(), row[8:].copy()) for row in inputs]

    def timed(step) -> float:  # noqa: ANN001
        clock = time.perf_counter
        samples = []
        for _ in range(repeats):
            start = clock()
            for x, v_prev, v_nom in states:
                step(x, v_prev, v_nom)
            samples.append((clock() - start) / len(states))
        return statistics.median(samples)

    timed(c.step_trusted)
    timed(numba.step_trusted)  # warm both up, then measure alternately in the same run
    c_time, numba_time = timed(c.step_trusted), timed(numba.step_trusted)
    return {"c_us": c_time * 1e6, "numba_us": numba_time * 1e6, "ratio": numba_time / c_time}


def main() -> dict:
    params = QuadrotorParameters()
    designs = {lifting: design_envelope(params, lifting) for lifting in ("minimal", "full")}
    inputs = {lifting: flight_inputs(designs[lifting], "c-float32") for lifting in designs}
    print("\n== 6. the C export (refgov export c): tables, host step, Cortex-M7 instructions")
    missing = missing_cross_tools()
    work = Path(tempfile.mkdtemp(prefix="refgov-bench-c-"))
    plugin = None if missing else build_plugin(work / "plugin")
    has_valgrind = shutil.which("valgrind") is not None
    results: dict = {}
    print(f"{'lifting':8} {'precision':9} {'rows':>5} {'tables':>9} {'code':>8} {'stack':>6} "
          f"{'M7 median':>10} {'M7 worst':>9} {'host Ir/step':>12}")
    for lifting in ("minimal", "full"):
        for precision in ("float32", "float64"):
            export = generate_c(designs[lifting], precision)
            row = {"rows": export.manifest["rows"], "table_bytes": export.manifest["table_bytes"]}
            folder = work / f"{lifting}-{precision}"
            if plugin is not None:
                build = build_cortex_m7(export, folder / "m7")
                _, counts = run_cortex_m7(build, export, inputs[lifting], folder / "m7", plugin)
                assert counts is not None
                row.update(code_bytes=build.code_bytes, stack_bytes=build.stack_bytes,
                           m7_median=int(np.median(counts)), m7_worst=int(counts.max()))
            if has_valgrind:
                program = build_host_replay(export, folder / "host")
                total = callgrind_instructions(program, export, inputs[lifting], folder / "host")
                row["host_ir_per_step"] = total / len(inputs[lifting])
            results[lifting, precision] = row

            def cell(key: str, width: int, row: dict = row) -> str:
                value = row.get(key)
                return f"{'-' if value is None else f'{value:,.0f}':>{width}}"

            print(f"{lifting:8} {precision:9} {row['rows']:5d} {row['table_bytes']:9,d} "
                  f"{cell('code_bytes', 8)} {cell('stack_bytes', 6)} {cell('m7_median', 10)} "
                  f"{cell('m7_worst', 9)} {cell('host_ir_per_step', 12)}")
    if missing:
        print(f"(Cortex-M7 columns need {', '.join(missing)}: make test installs them)")
    print("bytes: tables and code in flash; stack = refgov_step's RAM (no .data, no .bss); "
          "M7 = QEMU mps2-an500 instructions per step over a replayed paper-c flight")
    ratio = host_ratio(designs["full"], inputs["full"])
    print(f"host step, full lifting, float64: C {ratio['c_us']:.2f} us (ctypes call included), "
          f"numba kernel {ratio['numba_us']:.2f} us: numba / C = {ratio['ratio']:.2f}x")
    results["host_ratio"] = ratio
    shutil.rmtree(work, ignore_errors=True)
    return results


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
