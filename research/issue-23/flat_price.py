"""The price of the flat-tilt 25 deg / 2 m/s design: the largest rate tracked on R = 1.8 m.
A flight of 20 s on Circle(1.8, w) from the reference at rest; over the last 5 s: tracked if
the mean radius is within 5 % of R, the mean angular rate within 5 % of w and the rms error
within 5 % of R. Still air, and a steady 2 m/s wind (along +x and along the diagonal).
Run: PYTHONPATH=src python research/issue-23/flat_price.py w1,w2,...  [wind_x,wind_y]"""
import math, sys
from pathlib import Path
sys.path.insert(0, str(Path(__file__).resolve().parent))
import numpy as np
from flat_flights import CONFIG, load_design
from flat_tilt import FlatTiltPlant
from refgov.core.governors.polynomial import PolynomialReferenceGovernor
from refgov.core.lifting import MonomialBasis
from refgov.quadrotor.control import reference_feedforward, reference_state_gains
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.trajectories import Circle


class Const:
    def __init__(self, w): self.w = np.asarray(w, float)
    def velocity(self, t): return self.w


class NoGovernor:
    def step_trusted(self, x, v_prev, v_nom):
        return v_nom, 1.0, True


def track(params, gov, w, wind, duration=20.0, R=1.8):
    Ts = params.Ts
    N = int(round(duration / Ts))
    traj = Circle(radius=R, rate=w)
    fl = traj.flat(np.arange(N) * Ts)
    ff = reference_feedforward(params, fl) / params.k1
    Gs = reference_state_gains(params) / params.k1
    plant = FlatTiltPlant(params, k_psi=CONFIG["k_psi"], k_r=CONFIG["k_r"], wind=Const(wind))
    s0 = np.zeros(8); s0[:2] = fl.pos[0]
    s = plant.reset(s0)
    v = np.zeros(2)
    P, E, K = [], [], []
    for k in range(N):
        v, kappa, adm = gov.step_trusted(s[[2, 3, 4, 5, 6, 7]], v, Gs @ s + ff[k])
        P.append(s[:2].copy()); E.append(np.hypot(*(s[:2] - fl.pos[k]))); K.append(kappa)
        s = plant.advance(v, Ts)
    P = np.array(P); last = slice(N - int(5.0 / Ts), N)
    rad = np.hypot(P[last, 0], P[last, 1])
    ang = np.unwrap(np.arctan2(P[last, 1], P[last, 0]))
    rate = (ang[-1] - ang[0]) / (5.0 - Ts)
    rms = float(np.sqrt(np.mean(np.square(np.array(E)[last]))))
    ok = abs(rad.mean() - R) <= 0.05 * R and abs(rate - w) <= 0.05 * abs(w) and rms <= 0.05 * R
    return ok, rad.mean(), rate, rms, float(np.mean(np.array(K) < 1 - 1e-9)), float(np.max(np.abs(np.array(P))))


if __name__ == "__main__":
    params = QuadrotorParameters()
    H, h, exps, info = load_design(params)
    gov = PolynomialReferenceGovernor(H, h, MonomialBasis(np.asarray(exps, int)), reference_index=(3, 7),
                                      decay=params.decay_factor)
    wind = tuple(float(x) for x in sys.argv[2].split(",")) if len(sys.argv) > 2 else (0.0, 0.0)
    for w in (float(x) for x in sys.argv[1].split(",")):
        ok, rad, rate, rms, act, _ = track(params, gov, w, wind)
        ok0, rad0, rate0, rms0, _, _ = track(params, NoGovernor(), w, wind)
        # the library's criterion in wind: rate within 5 % of the ungoverned flight's (both fly off centre), rms within 5 % of R above the
        # ungoverned flight's in the same wind (the controller has no integral action)
        ok_rel = abs(rate - rate0) <= 0.05 * abs(w) and rms <= rms0 + 0.05 * 1.8
        print(f"w {w:.2f} wind {wind}: tracked(abs)={ok} tracked(vs ungoverned)={ok_rel} mean radius {rad:.3f} "
              f"rate {rate:.3f} rms(last 5 s) {rms:.3f} [ungoverned: radius {rad0:.3f} rate {rate0:.3f} rms {rms0:.3f}]"
              f" governor active {act:.2f}", flush=True)
