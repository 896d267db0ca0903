"""Which rows hold the governed reference back on the R = 1.8 m circle (the price's limit).

Flies the compiled rigid body (tilt loop at 1 kHz) on the circle at the given rate from rest in
still air, governed by the config's robust design, and over the final 5 s, at the samples where
kappa < 1, names the tightest row of the robust O_inf,Z1 by its provenance (the region row it
moves: tilt polygon, rate disc, true tilt, torque or speed rows, and by how many steps), and says
whether the tightest row of O_inf,Z is a linear or a degree-2 (thrust) row.

Run: ``PYTHONPATH=src python research/issue-23/price_binding.py examples/sampled-loop-gentle.toml 1.35``
"""
import numpy as np
from refgov.quadrotor import robust_tilt as rt
from refgov.quadrotor.config import read_config
from refgov.quadrotor.design import design_envelope
from refgov.flight import compiled as fast
from refgov.flight.policies import make_policy
from refgov.quadrotor.trajectories import Circle
import sys
c = read_config(sys.argv[1]); rate = float(sys.argv[2])
p, spec = c.params, c.disturbance
cap = []
real = rt.robust_maximal_admissible_set
def capture(A, H, h, E, W, **kw):
    out = real(A, H, h, E, W, **kw); cap.append((H, h, out)); return out
rt.robust_maximal_admissible_set = capture
d = design_envelope(p, disturbance=spec, cache=False)  # computed here: the capture sees O_inf,Z1's rows
H1, _, res = cap[-1]
n_tilt, n_torque = rt._true_tilt_rows(p)[0].shape[0], rt.torque_constraint_rows(p)[0].shape[0]
n_poly = H1.shape[0] - rt.DISC_SIDES - n_tilt - n_torque - 4
names = (["tilt polygon"] * n_poly + ["rate disc"] * rt.DISC_SIDES + ["true tilt"] * n_tilt
         + ["torque"] * n_torque + ["speed"] * 4)
assert len(names) == H1.shape[0], (len(names), H1.shape)
prov = res.provenance
P = res.polyhedron
traj = Circle(1.8, rate); s0 = np.zeros(8); s0[0] = 1.8
r = fast.fly_nonlinear(p, traj, s0, 30.0, make_policy("rg", d, p, trajectory=traj), inner_loop="tilt", inner_rate_hz=1000.0)
from refgov.quadrotor.model import design_state
k = np.asarray(r.kappa); G = np.asarray(r.design_states); V = np.asarray(r.v)
Z = np.array([design_state(G[j], V[j]) for j in range(G.shape[0])])
fin = np.arange(k.size) >= k.size - 500  # the final 5 s
print("kappa<1 samples:", int(np.sum(k < 1 - 1e-9)), "of", k.size, "min kappa", float(k.min()))
sel = np.flatnonzero((k < 1 - 1e-9) & fin)
print("final-window samples with kappa < 1:", sel.size)
from collections import Counter
cnt = Counter(); cnt_any = Counter()
slack_all = (P.h[None, :] - Z[sel] @ P.H.T)
for j, row in zip(sel, slack_all):
    i = int(np.argmin(row)); kk, ci = prov[i]
    cnt[(names[ci], int(kk) if kk < 3 else ">=3")] += 1
    if row[i] < 1e-3: cnt_any[names[ci]] += 1
print("tightest Z1 row at kappa<1 samples:", cnt.most_common(8))
print("those within 1e-3 of the boundary:", cnt_any.most_common(5), "min slack", float(slack_all.min()) if sel.size else None)
E = np.asarray(d.Z.exponents); HZ, hZ = np.asarray(d.Z.H), np.asarray(d.Z.h)
deg2 = np.abs(HZ[:, E.sum(axis=1) == 2]).max(axis=1) > 1e-12
kinds = Counter()
for j in sel:
    L = np.prod(Z[j][None, :] ** E, axis=1)
    sl = hZ - HZ @ L
    i = int(np.argmin(sl / np.linalg.norm(HZ, axis=1)))
    kinds["thrust (degree 2)" if deg2[i] else "linear"] += 1
print("tightest O_inf,Z row at those samples:", kinds.most_common())
