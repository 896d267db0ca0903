"""Repro of a library LP issue: tube_extremes over the robust R of the flat design at 105 deg/s
fails with HiGHS model status kNotset in maximise_each (one warm-started model); every LP solves
on a fresh model. Run: PYTHONPATH=src python research/issue-23/lp_warmstart_repro.py"""
import sys, numpy as np
sys.path.insert(0, "research")
import refgov.quadrotor.robust as rb
import flat_design as fd
from refgov.core.sets import lp
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.mismatch import InnerLoopGains
orig = rb.tube_extremes
def spy(params, poly, *a, **k):
    try:
        return orig(params, poly, *a, **k)
    except Exception as e:
        np.savez("/tmp/r23/lp_fail.npz", H=poly.H, h=poly.h)
        print("FAILED", e, "rows", poly.H.shape, "h min", poly.h.min(), "row norms", np.linalg.norm(poly.H, axis=1).min(), np.linalg.norm(poly.H, axis=1).max())
        # fresh model per objective
        F = rb._design_flow(params); Mt = rb.intra_sample_map(params, 0.0)
        bad = 0
        taus = np.linspace(0.0, params.Ts, 11)
        for tau in taus:
            Mt = rb.intra_sample_map(params, float(tau))
            for order in (Mt, F @ Mt, F @ F @ Mt):
                for c in np.vstack([order, -order]):
                    try:
                        lp.maximise(c, poly.H, poly.h)
                    except Exception as e2:
                        bad += 1
        print("fresh-model failures:", bad)
        raise
rb.tube_extremes = spy
fd.rb.tube_extremes = spy
p = QuadrotorParameters()
fd.flat_design(p, omega_deg=105, inner_rate_hz=None, gains=InnerLoopGains(k_psi=64, k_r=16), speed_max=3.0, verbose=False)
