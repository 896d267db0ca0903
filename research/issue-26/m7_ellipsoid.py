"""Rows evaluated at kappa = 0 per group with a weighted norm ||L Z_P|| instead of ||Z_P||
(H_i Z <= ||L^-T H_i|| ||L Z||; a row is skipped when h_i / ||L^-T H_i|| > ||L Z||):
L = chol(sum_i H_i H_i^T / h_i^2)^T (the polar's shape) or diag(box magnitudes^-1)."""
import os
from pathlib import Path
import numpy as np
os.environ["REFGOV_CACHE_DIR"] = "/tmp/m7cache"
from refgov.export import generate_c, rounding
from refgov.quadrotor.design import design_envelope
from refgov.quadrotor.parameters import QuadrotorParameters
design = design_envelope(QuadrotorParameters(), "minimal", cache=Path("/tmp/m7cache"))
ex = generate_c(design, "float32")
inputs = np.load("/tmp/m7cache/inputs.npy")[::4]
f = ex.fields; E = f.exponents; n = E.shape[1]; refs = list(f.reference_index)
state = [i for i in range(n) if i not in refs]
M = np.array([float(m) for m in rounding.monomial_magnitudes(E, ex.box_lower, ex.box_upper)])
def lift(z): return np.prod(z[None, :] ** E, axis=1)
Z0s = []
for rec in inputs:
    z0 = np.empty(n); z0[state] = rec[:6]; z0[refs] = f.decay * rec[6:8]; Z0s.append(lift(z0))
Z0s = np.array(Z0s)
for k in range(8):
    g = ex.groups[k]; cols = list(g.columns)
    Hg = ex.H[g.start:g.stop][:, cols]; hg = ex.h[g.start:g.stop]; Zg = Z0s[:, cols]
    def count(L):
        Linv = np.linalg.inv(L)
        t = hg / np.linalg.norm(Hg @ Linv, axis=1)
        return np.mean([(t <= np.linalg.norm(L @ Z)).sum() for Z in Zg])
    Q = (Hg / hg[:, None]).T @ (Hg / hg[:, None])
    try:
        Lq = np.linalg.cholesky(Q).T
    except np.linalg.LinAlgError:
        Lq = np.eye(len(cols))
    Ld = np.diag(1 / M[cols])
    print(f"group {k} rows {g.rows} width {len(cols)}: identity {count(np.eye(len(cols))):.1f}, "
          f"polar shape {count(Lq):.1f}, box diag {count(Ld):.1f}")
