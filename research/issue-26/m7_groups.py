"""Per group of the minimal float32 export, on the replayed paper-c states: rows evaluated at
kappa = 0 (t_i <= ||Z_P||), how often a row of the group binds kappa, and the smallest slack."""
import os
from pathlib import Path
import numpy as np
os.environ["REFGOV_CACHE_DIR"] = "/tmp/m7cache"
from refgov.export import generate_c
from refgov.quadrotor.design import design_envelope
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.core.governors._quadratic import first_crossing

design = design_envelope(QuadrotorParameters(), "minimal", cache=Path("/tmp/m7cache"))
ex = generate_c(design, "float32")
inputs = np.load("/tmp/m7cache/inputs.npy")
f = ex.fields; E = f.exponents; n = E.shape[1]; refs = list(f.reference_index)
state = [i for i in range(n) if i not in refs]
H = ex.H.astype(np.float32).astype(float)
def lift(z): return np.prod(z[None, :] ** E, axis=1)
ev = np.zeros(len(ex.groups)); bind = np.zeros(len(ex.groups)); minslack = np.full(len(ex.groups), np.inf)
for rec in inputs:
    x, vp, vn = rec[:6], rec[6:8], rec[8:10]
    vb = f.decay * vp; d = vn - vb
    z0 = np.empty(n); z0[state] = x; z0[refs] = vb
    Z0 = lift(z0)
    zp = z0.copy(); zp[refs] = vb + d; zm = z0.copy(); zm[refs] = vb - d
    Zp, Zm = lift(zp), lift(zm); B1 = (Zp - Zm) / 2; B2 = (Zp + Zm) / 2 - Z0
    a = np.minimum(H @ Z0 - ex.h_search, 0.0); b = H @ B1; c = H @ B2
    roots = np.array([first_crossing(a[i:i+1], b[i:i+1], c[i:i+1]) for i in range(len(a))])
    kmin = roots.min()
    for k, g in enumerate(ex.groups):
        r0 = np.linalg.norm(Z0[list(g.columns)])
        ev[k] += np.sum(ex.thresholds[g.start:g.stop] <= r0)
        if kmin < 1 and roots[g.start:g.stop].min() == kmin:
            bind[k] += 1
        minslack[k] = min(minslack[k], (ex.h_check - H @ Z0)[g.start:g.stop].min())
N = len(inputs)
for k, g in enumerate(ex.groups):
    print(f"group {k:2d} rows {g.rows:4d} width {len(g.columns):2d} moving {bool(g.linear or g.quadratic)!s:5} "
          f"evaluated/step {ev[k]/N:7.1f} binds {bind[k]/N:6.3f} min slack {minslack[k]:.3g}")
