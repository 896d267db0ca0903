"""Run the governor from the exported sets.npz alone, as an embedded target would.

Designs the sets (or loads them from the cache), writes sets.npz, then replays a governed paper-b
flight using nothing but NumPy and the file: the paper's bisection on kappa, the lifted state
built from the file's exponents. The references it picks agree with refgov's own governor.

Run: python examples/embedded_governor.py [OUT_DIR]
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

import refgov

params = refgov.QuadrotorParameters()
design = refgov.design_envelope(params)
out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp())
out.mkdir(parents=True, exist_ok=True)
path = design.save(out / "sets.npz")

# --- what runs on the target: the file and NumPy -------------------------------------------
data = np.load(path, allow_pickle=False)
H, h, E = data["Z_H"], data["Z_h"], data["Z_exponents"]
beta = float(data["decay"])


def lift(z: np.ndarray) -> np.ndarray:
    return np.prod(z[None, :] ** E, axis=1)


def admissible(x: np.ndarray, v: np.ndarray) -> bool:
    z = np.insert(x, [3, 6], v)  # [v_x, theta, q, v_lon, v_y, phi, p, v_lat]
    return bool(np.all(H @ lift(z) <= h + 1e-9))


def step(x: np.ndarray, v_prev: np.ndarray, v_nom: np.ndarray, iterations: int = 30) -> np.ndarray:
    base = beta * v_prev
    if admissible(x, v_nom):
        return v_nom
    lo, hi = 0.0, 1.0
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if admissible(x, base + mid * (v_nom - base)) else (lo, mid)
    return base + lo * (v_nom - base)


# --- compare with refgov's governor on the states of a governed flight -----------------------
run = refgov.run_scenario("paper-b", params, design=design, with_ungoverned=False).result
gaps = []
for k in range(1, 150):
    v = step(run.s[k, 2:8], run.v[k - 1], run.v_nom[k])
    gaps.append(np.max(np.abs(v - run.v[k])))
print(f"sets.npz at {path}: {H.shape[0]} rows over {H.shape[1]} lifted coordinates")
print(f"largest difference from refgov's exact kappa over 149 steps: {max(gaps):.2e} m/s")
assert max(gaps) < 1e-6
