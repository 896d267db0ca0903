"""The docs/embedded.md table's numbers (what benchmarks/c_export.py measures), for every lifting
and precision: tables, code, stack, Cortex-M7 instructions per step (median, worst) over a
paper-c flight governed by the float32 export itself, host callgrind instructions per step.

Usage: python research/issue-26/m7_table.py OUTDIR
"""
import os, sys
from pathlib import Path
import numpy as np
cache = Path("/tmp/m7cache"); cache.mkdir(exist_ok=True)
os.environ["REFGOV_CACHE_DIR"] = str(cache)
from refgov.export import generate_c
from refgov.export.verify import (build_cortex_m7, build_host_replay, build_plugin, callgrind_instructions,
                                  run_cortex_m7)
from refgov.jobs.runs import run_scenario
from refgov.quadrotor.design import design_envelope
from refgov.quadrotor.parameters import QuadrotorParameters

out = Path(sys.argv[1]); out.mkdir(parents=True, exist_ok=True)
plugin = build_plugin(out / "plugin")
for lifting in ("minimal", "full"):
    design = design_envelope(QuadrotorParameters(), lifting, cache=cache)
    path = cache / f"inputs-{lifting}.npy"
    if not path.exists():
        run = run_scenario("paper-c", design.params, design=design, with_ungoverned=False,
                           backend="c-float32").result
        np.save(path, np.column_stack([run.s[1:, 2:8], run.v[:-1], run.v_nom[1:]]))
    inputs = np.load(path)
    for precision in ("float32", "float64"):
        export = generate_c(design, precision)
        folder = out / f"{lifting}-{precision}"
        build = build_cortex_m7(export, folder / "m7")
        target, counts = run_cortex_m7(build, export, inputs, folder / "m7", plugin=plugin)
        np.save(folder / "target.npy", target)
        host = callgrind_instructions(build_host_replay(export, folder / "host"), export, inputs, folder / "host")
        print(f"| {lifting} | {precision} | {export.manifest['rows']} | {export.manifest['table_bytes']:,} B | "
              f"{build.code_bytes:,} B | {build.stack_bytes:,} B | {int(np.median(counts)):,} | "
              f"{int(counts.max()):,} | {host / len(inputs):,.0f} |", flush=True)
