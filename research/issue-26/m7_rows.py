"""Rows of the minimal float32 export a step evaluates at kappa = 0 (threshold <= F x radius),
per group, on the replayed paper-c states: the export as built, and without its weightings."""
import os
from pathlib import Path
import numpy as np
os.environ["REFGOV_CACHE_DIR"] = "/tmp/m7cache"
from refgov.export import c as c_module, generate_c
from refgov.quadrotor.design import design_envelope
from refgov.quadrotor.parameters import QuadrotorParameters
design = design_envelope(QuadrotorParameters(), "minimal", cache=Path("/tmp/m7cache"))
inputs = np.load("/tmp/m7cache/inputs.npy")
def rows_evaluated(ex):
    f = ex.fields; E = f.exponents; n = E.shape[1]; refs = list(f.reference_index)
    state = [i for i in range(n) if i not in refs]
    F = ex.settings["radius_factor"]; total = np.zeros(len(ex.groups))
    for rec in inputs:
        z0 = np.empty(n); z0[state] = rec[:6]; z0[refs] = f.decay * rec[6:8]
        Z = np.prod(z0[None, :] ** E, axis=1)
        for k, g in enumerate(ex.groups):
            Zp = Z[list(g.columns)]
            r = np.linalg.norm(np.array(g.weighting) @ Zp if g.weighting is not None else Zp)
            total[k] += np.sum(ex.thresholds[g.start:g.stop] <= F * r)
    return total / len(inputs)
weighted = rows_evaluated(generate_c(design, "float32"))
c_module.WEIGHTING_MIN_ROWS_PER_COLUMN = 10**9
plain = rows_evaluated(generate_c(design, "float32"))
for k in range(6):
    print(f"group {k}: {plain[k]:6.1f} rows -> {weighted[k]:6.1f}")
print(f"all groups: {plain.sum():6.1f} rows -> {weighted.sum():6.1f} per step (kappa = 0)")
