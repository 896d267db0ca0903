"""Rows evaluated at kappa = 0 per group with the reference point 0 (now) against the group's
Chebyshev centre c (t'_i = h_i - H_i c, radius ||Z_P - c||), on the replayed paper-c states."""
import os
from pathlib import Path
import numpy as np
from scipy.optimize import linprog
os.environ["REFGOV_CACHE_DIR"] = "/tmp/m7cache"
from refgov.export import generate_c
from refgov.quadrotor.design import design_envelope
from refgov.quadrotor.parameters import QuadrotorParameters
design = design_envelope(QuadrotorParameters(), "minimal", cache=Path("/tmp/m7cache"))
ex = generate_c(design, "float32")
inputs = np.load("/tmp/m7cache/inputs.npy")[::4]
f = ex.fields; E = f.exponents; n = E.shape[1]; refs = list(f.reference_index)
state = [i for i in range(n) if i not in refs]
def lift(z): return np.prod(z[None, :] ** E, axis=1)
Z0s = []
for rec in inputs:
    z0 = np.empty(n); z0[state] = rec[:6]; z0[refs] = f.decay * rec[6:8]; Z0s.append(lift(z0))
Z0s = np.array(Z0s)
for k in range(6):
    g = ex.groups[k]; cols = list(g.columns)
    Hg = ex.H[g.start:g.stop][:, cols]; hg = ex.h[g.start:g.stop]
    w = len(cols)
    res = linprog(np.r_[np.zeros(w), -1.0], A_ub=np.c_[Hg, np.ones(len(hg))], b_ub=hg,
                  bounds=[(None, None)] * w + [(0, None)], method="highs")
    c = res.x[:w]
    t0, t1 = hg, hg - Hg @ c
    Zg = Z0s[:, cols]
    e0 = np.mean([(t0 <= np.linalg.norm(Z)).sum() for Z in Zg])
    e1 = np.mean([(t1 <= np.linalg.norm(Z - c)).sum() for Z in Zg])
    print(f"group {k} cols {cols} names {[str(E[j]) for j in cols][:3]}.. rows {g.rows}: ref 0 {e0:.1f} rows, centre {e1:.1f} rows (inradius {res.x[-1]:.3g}, min h {hg.min():.3g})")
