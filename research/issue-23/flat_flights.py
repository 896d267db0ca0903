"""Brute-force check of the flat-tilt robust design at 25 deg / 2 m/s on the rigid body.

The design (research/issue-23/flat_design.py, CONFIG below) is computed once and cached as npz. Each
flight: FlatTiltPlant (continuous inner loop, the design's yaw gains) governed by the design's
O set (PolynomialReferenceGovernor, exact kappa) on a random circle, ramped circle or
lemniscate, from a random start offset, in a wind within the bound: constant at a vertex or
inside, steps between vertices at random times (down to one sample apart), sines, random steps
inside. Checked at 20 points per sample interval on the dense output:
  Euler |theta|, |phi| <= 25 deg; commanded rotor thrusts in [0, T_max];
and at the samples the region the bounds were derived for (|p|,|q| <= omega, |psi| <= psi_bar,
|r| <= r_bar, |v| <= speeds) and membership of the state in O (steps outside the set).

Run: PYTHONPATH=src python research/issue-23/flat_flights.py N_FLIGHTS DURATION SEED [workers]
"""
from __future__ import annotations

import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from flat_design import flat_design, summary  # noqa: E402
from flat_tilt import FlatTiltPlant  # noqa: E402
from refgov.core.governors.polynomial import PolynomialReferenceGovernor  # noqa: E402
from refgov.core.lifting import MonomialBasis  # noqa: E402
from refgov.quadrotor.control import reference_feedforward, reference_state_gains  # noqa: E402
from refgov.quadrotor.mismatch import InnerLoopGains  # noqa: E402
from refgov.quadrotor.parameters import QuadrotorParameters  # noqa: E402
from refgov.quadrotor.trajectories import Circle, Lemniscate, RampedCircle  # noqa: E402

CONFIG = dict(omega_deg=75.0, k_psi=64.0, k_r=16.0, speed_max=3.0, wind=(2.0, 2.0))
CONFIG.update(json.loads(os.environ.get("FLAT23_CONFIG", "{}")))   # e.g. '{"omega_deg": 90}'
CONFIG["wind"] = tuple(CONFIG["wind"])
_tag = "" if not os.environ.get("FLAT23_CONFIG") else "_" + "_".join(
    f"{k}{v}" for k, v in sorted(CONFIG.items()) if k != "wind") + f"_w{CONFIG['wind'][0]:g}"
CACHE = Path(os.environ.get("REFGOV_CACHE_DIR", "/tmp")) / f"flat23_design{_tag}.npz"


def load_design(params):
    if CACHE.exists():
        d = np.load(CACHE, allow_pickle=False)
        return d["H"], d["h"], d["exps"], json.loads(str(d["info"]))
    gains = InnerLoopGains(k_psi=CONFIG["k_psi"], k_r=CONFIG["k_r"])
    r = flat_design(params, wind=CONFIG["wind"], omega_deg=CONFIG["omega_deg"], inner_rate_hz=None,
                    gains=gains, speed_max=CONFIG["speed_max"], verbose=False)
    assert r.exists, summary(r)
    poly = r.info["set_z"].polyhedron
    exps = r.info["set_z"].basis.exponents
    info = {k: (np.asarray(v).tolist() if isinstance(v, (tuple, list, np.ndarray)) else v)
            for k, v in summary(r).items() if not isinstance(v, dict)}
    info["mu"] = r.info["mu"]
    CACHE.parent.mkdir(parents=True, exist_ok=True)
    np.savez(CACHE, H=poly.H, h=poly.h, exps=exps, info=json.dumps(info, default=float))
    return poly.H, poly.h, exps, info


class Wind:
    """w(t) for the plant (it calls .velocity(t))."""

    def __init__(self, kind, bound, rng, duration):
        self.kind, self.b = kind, np.asarray(bound, float)
        b = self.b
        if kind == "const-vertex":
            self.c = b * rng.choice([-1.0, 1.0], 2)
        elif kind == "const-inside":
            self.c = b * rng.uniform(-1, 1, 2)
        elif kind in ("steps-vertex", "steps-inside"):
            n = int(duration / 0.05) + 2
            dts = rng.exponential(rng.choice([0.01, 0.1, 0.5, 2.0]), n)
            self.t = np.concatenate([[0.0], np.cumsum(np.maximum(dts, 0.01))])
            self.vals = (b * rng.choice([-1.0, 1.0], (len(self.t), 2)) if kind == "steps-vertex"
                         else b * rng.uniform(-1, 1, (len(self.t), 2)))
        elif kind == "sine":
            self.amp = b * rng.uniform(0.5, 1.0, 2)
            self.f = rng.uniform(0.05, 5.0, 2)
            self.ph = rng.uniform(0, 2 * math.pi, 2)
        self.max_seen = np.zeros(2)

    def velocity(self, t):
        if self.kind.startswith("const"):
            w = self.c
        elif self.kind.startswith("steps"):
            w = self.vals[min(np.searchsorted(self.t, t, side="right") - 1, len(self.vals) - 1)]
        else:
            w = self.amp * np.sin(2 * math.pi * self.f * t + self.ph)
        w = np.clip(w, -self.b, self.b)
        return w


def random_flight(rng, duration):
    kind = rng.choice(["circle", "circle", "ramp", "lemniscate"])
    R = rng.uniform(0.8, 2.5)
    if kind == "circle":
        traj = Circle(radius=R, rate=rng.choice([-1, 1]) * rng.uniform(0.5, 2.2), phase=rng.uniform(0, 6.3))
    elif kind == "ramp":
        traj = RampedCircle(radius=R, rate_start=0.2, rate_end=rng.uniform(1.2, 2.5), ramp_duration=duration)
    else:
        traj = Lemniscate(scale=R, rate=rng.uniform(0.3, 1.2))
    wkind = rng.choice(["const-vertex", "const-inside", "steps-vertex", "steps-inside", "sine"])
    return kind, traj, wkind


def fly(params, gov, info, traj, wind, duration, offset, v0=(0.0, 0.0), points=20):
    Ts = params.Ts
    N = int(round(duration / Ts))
    plant = FlatTiltPlant(params, k_psi=CONFIG["k_psi"], k_r=CONFIG["k_r"], wind=wind)
    t = np.arange(N) * Ts
    fl = traj.flat(t)
    ff = reference_feedforward(params, fl) / params.k1
    Gs = reference_state_gains(params) / params.k1
    pos0 = fl.pos[0]
    s0 = np.zeros(8)
    s0[0:2] = pos0 + offset
    s0[2], s0[5] = v0
    s = plant.reset(s0)
    v_prev = np.zeros(2)
    lim = params.theta_max
    taus = np.linspace(0.0, Ts, points + 1)
    worst = dict(angle_margin=np.inf, thrust_lo=np.inf, thrust_hi=np.inf, rate=0.0, psi=0.0, r=0.0, v=0.0)
    viol = outside = inadmissible = 0
    err = []
    kap = []
    om = math.radians(CONFIG["omega_deg"])
    for k in range(N):
        x = s[[2, 3, 4, 5, 6, 7]]
        v_nom = Gs @ s + ff[k]
        v, kappa, adm = gov.step_trusted(x, v_prev, v_nom)
        inadmissible += (not adm)
        X = plant.native_state
        worst["rate"] = max(worst["rate"], abs(X[9]) / om, abs(X[10]) / om)
        worst["psi"] = max(worst["psi"], abs(X[8]) / info["psi_bar"])
        worst["r"] = max(worst["r"], abs(X[11]) / info["r_bar"])
        worst["v"] = max(worst["v"], abs(X[3]) / info["speeds"][0], abs(X[4]) / info["speeds"][1])
        s_next = plant.advance(v, Ts)
        Se, T = plant.last_interval.dense(taus)
        ang = lim - np.max(np.abs(Se[:, [3, 6]]))
        worst["angle_margin"] = min(worst["angle_margin"], ang)
        worst["thrust_lo"] = min(worst["thrust_lo"], float(T.min()))
        worst["thrust_hi"] = min(worst["thrust_hi"], params.T_max - float(T.max()))
        viol += int(ang < -1e-9 or T.min() < -1e-9 or T.max() > params.T_max + 1e-9)
        err.append(math.hypot(s[0] - fl.pos[k, 0], s[1] - fl.pos[k, 1]))
        kap.append(kappa)
        v_prev, s = v, s_next
    return dict(violations=viol, inadmissible=inadmissible, rms=float(np.sqrt(np.mean(np.square(err)))),
                active=float(np.mean(np.asarray(kap) < 1 - 1e-9)),
                **{k: float(v) for k, v in worst.items()})


def main(n, duration, seed):
    params = QuadrotorParameters()
    H, h, exps, info = load_design(params)
    gov = PolynomialReferenceGovernor(H, h, MonomialBasis(np.asarray(exps, int)), reference_index=(3, 7),
                                      decay=params.decay_factor)
    rng = np.random.default_rng(seed)
    tot = dict(violations=0, inadmissible=0)
    worst = dict(angle_margin=np.inf, thrust_lo=np.inf, thrust_hi=np.inf, rate=0.0, psi=0.0, r=0.0, v=0.0)
    t0 = time.perf_counter()
    rms = []
    for i in range(n):
        kind, traj, wkind = random_flight(rng, duration)
        wind = Wind(wkind, CONFIG["wind"], rng, duration)
        off = rng.uniform(-1, 1, 2)
        res = fly(params, gov, info, traj, wind, duration, off)
        for k in tot:
            tot[k] += res[k]
        for k in ("angle_margin", "thrust_lo", "thrust_hi"):
            worst[k] = min(worst[k], res[k])
        for k in ("rate", "psi", "r", "v"):
            worst[k] = max(worst[k], res[k])
        rms.append(res["rms"])
        print(f"flight {i} seed {seed} {kind:10s} {wkind:13s} viol {res['violations']} inadm {res['inadmissible']}"
              f" ang_margin {math.degrees(res['angle_margin']):.3f} deg T_lo {res['thrust_lo']:.3f} "
              f"T_hi {res['thrust_hi']:.3f} region(rate {res['rate']:.2f} psi {res['psi']:.2f} r {res['r']:.2f} "
              f"v {res['v']:.2f}) rms {res['rms']:.3f} active {res['active']:.2f}", flush=True)
    print("TOTAL", json.dumps(dict(seed=seed, flights=n, duration=duration, **tot,
                                   worst_angle_margin_deg=math.degrees(worst["angle_margin"]),
                                   worst_thrust_lo_N=worst["thrust_lo"], worst_thrust_hi_N=worst["thrust_hi"],
                                   region_use={k: worst[k] for k in ("rate", "psi", "r", "v")},
                                   median_rms_m=float(np.median(rms)), seconds=time.perf_counter() - t0)), flush=True)


if __name__ == "__main__":
    main(int(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3]))
