"""What a per-block bound could save on groups 0-3 (float64 model, no rounding): blocks of B
consecutive rows (the stored order, sorted by t); a block is skipped at kappa = 0 when its bound
of max_i (H_i Z - h_i) < -reach-free margin 0. Bounds: cone (c.Z + rho ||Z_P||) and interval
(sum_j max(Hmax_j Z_j, Hmin_j Z_j)). Cost in multiplies per step against the row scan."""
import os, sys
from pathlib import Path
import numpy as np
os.environ["REFGOV_CACHE_DIR"] = "/tmp/m7cache"
from refgov.export import generate_c
from refgov.quadrotor.design import design_envelope
from refgov.quadrotor.parameters import QuadrotorParameters

design = design_envelope(QuadrotorParameters(), "minimal", cache=Path("/tmp/m7cache"))
ex = generate_c(design, "float32")
inputs = np.load("/tmp/m7cache/inputs.npy")[::4]
f = ex.fields; E = f.exponents; n = E.shape[1]; refs = list(f.reference_index)
state = [i for i in range(n) if i not in refs]
H = ex.H
def lift(z): return np.prod(z[None, :] ** E, axis=1)
Z0s = []
for rec in inputs:
    z0 = np.empty(n); z0[state] = rec[:6]; z0[refs] = f.decay * rec[6:8]; Z0s.append(lift(z0))
Z0s = np.array(Z0s)
for B in (4, 8, 16):
    for k in range(4):
        g = ex.groups[k]; cols = list(g.columns); w = len(cols)
        Hg = H[g.start:g.stop][:, cols]; hg = ex.h_check[g.start:g.stop]; tg = ex.thresholds[g.start:g.stop]
        base = cone = box = 0.0
        for Z in Z0s[:, cols]:
            r0 = np.linalg.norm(Z)
            m = int(np.sum(tg <= r0)); base += m * w
            for b0 in range(0, m, B):
                rows = slice(b0, min(b0 + B, m)); Hb = Hg[rows]; hmin = hg[rows].min()
                c = Hb.mean(axis=0); rho = np.linalg.norm(Hb - c, axis=1).max()
                cone += w + (0 if c @ Z + rho * r0 < hmin else Hb.shape[0] * w)
                ub = np.maximum(Hb.max(0) * Z, Hb.min(0) * Z).sum()
                box += 2 * w + (0 if ub < hmin else Hb.shape[0] * w)
        N = len(Z0s)
        print(f"B={B:2d} group {k}: row scan {base/N:6.0f} mults, cone {cone/N:6.0f}, interval {box/N:6.0f}")

print("-- with the crossing search: a skipped block must also have slack > reach(kappa)")
from refgov.core.governors._quadratic import first_crossing
Hs = ex.H.astype(np.float32).astype(float)
for B in (8, 16):
    for k in range(4):
        g = ex.groups[k]; cols = list(g.columns); w = len(cols)
        lin = [g.columns[q] for q in g.linear]; quad = [g.columns[q] for q in g.quadratic]
        Hg = H[g.start:g.stop][:, cols]; hg = ex.h_search[g.start:g.stop]; tg = ex.thresholds[g.start:g.stop]
        base = at1 = atk = 0.0
        for rec, Z0 in zip(inputs, Z0s):
            z0 = np.empty(n); z0[state] = rec[:6]; vb = f.decay * rec[6:8]; d = rec[8:10] - vb
            z0[refs] = vb; zp = z0.copy(); zp[refs] = vb + d; zm = z0.copy(); zm[refs] = vb - d
            Zp, Zm = lift(zp), lift(zm); B1 = (Zp - Zm) / 2; B2 = (Zp + Zm) / 2 - Z0
            a = np.minimum(Hs @ Z0 - ex.h_search, 0.0)
            kap = first_crossing(a, Hs @ B1, Hs @ B2)
            r1 = np.linalg.norm(B1[lin]) if lin else 0.0; r2 = np.linalg.norm(B2[quad]) if quad else 0.0
            Z = Z0[cols]; r0 = np.linalg.norm(Z)
            m = int(np.sum(tg <= r0)); base += m * w
            for b0 in range(0, m, B):
                rows = slice(b0, min(b0 + B, m)); Hb = Hg[rows]; hmin = hg[rows].min()
                ub = np.maximum(Hb.max(0) * Z, Hb.min(0) * Z).sum()
                full = Hb.shape[0] * w
                at1 += 2 * w + (0 if ub - hmin + (r1 + r2) < 0 else full)
                atk += 2 * w + (0 if ub - hmin + kap * (r1 + kap * r2) < 0 else full)
        N = len(Z0s)
        print(f"B={B:2d} group {k}: row scan {base/N:6.0f} mults, interval reach(1) {at1/N:6.0f}, reach(kappa) {atk/N:6.0f}")
