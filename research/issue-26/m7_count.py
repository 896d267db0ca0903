"""Count the minimal float32 export's refgov_step on the Cortex-M7 (QEMU plugin), as tests/export do.

Usage: python research/issue-26/m7_count.py OUTDIR   (inputs cached in OUTDIR/inputs.npy)
"""
import sys
from pathlib import Path

import numpy as np

from refgov.export import generate_c
from refgov.export.verify import build_cortex_m7, build_plugin, run_cortex_m7, build_host_replay, run_host_replay
from refgov.quadrotor.design import design_envelope
from refgov.quadrotor.parameters import QuadrotorParameters

out = Path(sys.argv[1]); out.mkdir(parents=True, exist_ok=True)
cache = Path("/tmp/m7cache"); cache.mkdir(exist_ok=True)
import os; os.environ["REFGOV_CACHE_DIR"] = str(cache)
design = design_envelope(QuadrotorParameters(), "minimal", cache=cache)
export = generate_c(design, "float32")
(out / "refgov_governor.c").write_text(export.source)
inp = Path("/tmp/m7cache/inputs.npy")
if inp.exists():
    inputs = np.load(inp)
else:
    from refgov.jobs.runs import run_scenario
    run = run_scenario("paper-c", design.params, design=design, with_ungoverned=False, backend="c-float32").result
    inputs = np.column_stack([run.s[1:, 2:8], run.v[:-1], run.v_nom[1:]])
    np.save(inp, inputs)
plugin = build_plugin(out / "plugin")
build = build_cortex_m7(export, out / "m7")
target, counts = run_cortex_m7(build, export, inputs, out / "m7", plugin=plugin)
np.save(out / "target.npy", target); np.save(out / "counts.npy", counts)
ref = Path("/tmp/m7cache/target_base.npy")
if not ref.exists():
    np.save(ref, target)
print("same outputs as base:", np.load(ref).tobytes() == target.tobytes())
print("median", np.median(counts), "worst", counts.max(), "mean", counts.mean())
print("code", build.code_bytes, "stack", build.stack_bytes, "tables", export.manifest["table_bytes"])
