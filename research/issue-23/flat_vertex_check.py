"""The sets themselves under the FULL disturbance bound: the design model driven by vertex
disturbances (the guarantee's worst case, which the rigid body never reaches).

z' = F z + E d on [v_x, t_x, t_x', v_lon, v_y, -t_y, -t_y', v_lat] (v held within a sample),
positions x' = v_x, y' = v_y, d on the velocity channels in [-lon_0, lon_0] x [-lat_0, lat_0]
(the design's wind + mismatch bounds; its angle and rate channels are 0). d is piecewise
constant on 1 ms pieces, at a vertex: random (held for a random number of pieces) or greedy
(the vertex that most increases the currently tightest row of O one piece ahead). Governor:
the design's O, exact kappa, on a random circle / lemniscate with a random start offset.
Checked: membership of every sample state in O ("outside"), and on every 1 ms point the
design's own rows: tilt polygon, rate disc, and each rotor's design thrust (+ tilt compensation,
the worst vertex of the multiplicative torque terms) within [eta_down, T_max - eta_up].
Run: PYTHONPATH=src python research/issue-23/flat_vertex_check.py N DURATION SEED"""
import json, math, sys, time
from pathlib import Path
sys.path.insert(0, str(Path(__file__).resolve().parent))
import numpy as np
import scipy.linalg
import refgov.quadrotor.robust as rb
from flat_flights import CONFIG, load_design, random_flight
from flat_design import polygon_rows, disc_rows
from flat_tilt import flat_bounds
from refgov.core.governors.polynomial import PolynomialReferenceGovernor
from refgov.core.lifting import MonomialBasis
from refgov.quadrotor.control import reference_feedforward, reference_state_gains, wrench_polynomial
from refgov.quadrotor.mismatch import InnerLoopGains
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import mixing_matrix, rotor_thrust_polynomials


def main(n, duration, seed):
    p = QuadrotorParameters()
    H, h, exps, info = load_design(p)
    basis = MonomialBasis(np.asarray(exps, int))
    Hn = H / np.linalg.norm(H, axis=1, keepdims=True); hn = h / np.linalg.norm(H, axis=1)
    gov = PolynomialReferenceGovernor(H, h, basis, reference_index=(3, 7), decay=p.decay_factor)
    fb = flat_bounds(p, math.radians(CONFIG["omega_deg"]), CONFIG["wind"], info["speeds"],
                     InnerLoopGains(k_psi=CONFIG["k_psi"], k_r=CONFIG["k_r"]))
    dbar = np.array([info["lon"][0], info["lat"][0]])
    F = rb._design_flow(p)
    E = np.zeros((8, 2)); E[0, 0] = 1.0; E[4, 1] = 1.0
    delta = 1e-3
    Mbig = np.zeros((10, 10)); Mbig[:8, :8] = F; Mbig[:8, 8:] = E
    Ex = scipy.linalg.expm(Mbig * delta); Ad, Bd = Ex[:8, :8], Ex[:8, 8:]
    Ha, ha = polygon_rows(1, 5, -1.0, math.tan(p.theta_max), info["psi_bar"])
    Hr, hr = disc_rows(2, 6, math.radians(CONFIG["omega_deg"]))
    coeffs, texps = rotor_thrust_polynomials(p)
    Minv = np.linalg.inv(mixing_matrix(p))
    Wp = wrench_polynomial(p).coefficients
    u_lon, u_lat = Wp[2] / p.J_yy, Wp[1] / p.J_xx
    eta_up, eta_dn = np.asarray(info["eta_up"]), np.asarray(info["eta_down"])

    def thrust(z):
        mono = np.prod(z[None, :] ** texps, axis=1)
        T = coeffs @ mono + Minv[:, 0] * p.m * p.g * (z[1] ** 2 + z[5] ** 2) / 2
        ul, ua = u_lon @ mono, u_lat @ mono
        hi = T + np.maximum(fb.alpha[:, 0] * ul, fb.alpha[:, 1] * ul) + np.maximum(fb.beta[:, 0] * ua, fb.beta[:, 1] * ua)
        lo = T + np.minimum(fb.alpha[:, 0] * ul, fb.alpha[:, 1] * ul) + np.minimum(fb.beta[:, 0] * ua, fb.beta[:, 1] * ua)
        return lo, hi

    Gs = reference_state_gains(p) / p.k1
    rng = np.random.default_rng(seed)
    verts = np.array([[sx, sy] for sx in (-1, 1) for sy in (-1, 1)]) * dbar
    tot = dict(outside=0, row_viol=0, inadmissible=0)
    worst = dict(O=-np.inf, angle=-np.inf, rate=-np.inf, T_hi=-np.inf, T_lo=-np.inf)
    t0 = time.perf_counter()
    for i in range(n):
        kind, traj, _ = random_flight(rng, duration)
        mode = rng.choice(["random", "greedy"])
        N = int(round(duration / p.Ts))
        fl = traj.flat(np.arange(N) * p.Ts)
        ff = reference_feedforward(p, fl) / p.k1
        z = np.zeros(8); pos = fl.pos[0] + rng.uniform(-1, 1, 2)
        v = np.zeros(2); d = verts[rng.integers(4)]; hold = 0
        fo = 0
        for k in range(N):
            s = np.array([pos[0], pos[1], z[0], z[1], z[2], z[4], z[5], z[6]])
            zb = z.copy(); zb[[3, 7]] *= p.decay_factor   # the fallback pair (x_k, beta v_(k-1))
            Z = basis.lift(zb)
            gO = float(np.max(Hn @ Z - hn))
            worst["O"] = max(worst["O"], gO)
            if gO > 1e-9:
                tot["outside"] += 1; fo += 1
            v, kappa, adm = gov.step_trusted(s[[2, 3, 4, 5, 6, 7]], v, Gs @ s + ff[k])
            tot["inadmissible"] += (not adm)
            z[3], z[7] = v
            for j in range(10):
                if mode == "random":
                    if hold <= 0:
                        d = verts[rng.integers(4)]; hold = rng.geometric(rng.choice([0.05, 0.3, 1.0]))
                    hold -= 1
                else:
                    # greedy: the vertex whose next piece most increases the tightest row of O
                    best, val = None, -np.inf
                    for dv in verts:
                        zn = Ad @ z + Bd @ dv
                        zb = zn.copy(); zb[[3, 7]] *= p.decay_factor
                        g = float(np.max(Hn @ basis.lift(zb) - hn))
                        if g > val:
                            best, val = dv, g
                    d = best
                zn = Ad @ z + Bd @ d
                pos = pos + delta * 0.5 * (z[[0, 4]] + zn[[0, 4]])   # trapezoid (positions only feed v_nom)
                z = zn
                a = float(np.max(Ha @ z - ha)); r_ = float(np.max(Hr @ z - hr))
                lo, hi = thrust(z)
                th = float(np.max(hi + eta_up - p.T_max)); tl = float(np.max(eta_dn - lo))
                worst["angle"] = max(worst["angle"], a); worst["rate"] = max(worst["rate"], r_)
                worst["T_hi"] = max(worst["T_hi"], th); worst["T_lo"] = max(worst["T_lo"], tl)
                tot["row_viol"] += int(max(a, r_, th, tl) > 1e-9)
        print(f"run {i} {kind:10s} {mode:6s} outside {fo}", flush=True)
    print("TOTAL", json.dumps(dict(seed=seed, runs=n, duration=duration, **tot,
                                   worst_excess={k: float(v) for k, v in worst.items()},
                                   seconds=time.perf_counter() - t0)), flush=True)


if __name__ == "__main__":
    main(int(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3]))
