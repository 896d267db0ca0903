"""Robust design for the flat-tilt inner loop (research/issue-23/flat_tilt.py).

Same design model, same gains, same sets code (refgov.core.sets), with these rows:

* R (linear): the tilt polygon  (cos g, sin g).(t_x, t_y) <= tan(25 deg) cos(delta/2) for every
  heading g on a grid of [-psi_bar, psi_bar] (+ the quarter turns), delta the grid spacing: it
  keeps |theta| <= 25 deg and |phi| <= 25 deg for EVERY yaw |psi| <= psi_bar (section 2 of the
  report); the rate polygon |t'|_2 <= omega (so |(p, q)|_2 <= omega); the design torque rows.
* O (lifted): per rotor and side, the thrust polynomial of Eq. (34) in the flat coordinates plus
  the tilt compensation m g (z1^2 + z5^2)/2 Minv[i,0], and the 4 vertices of the multiplicative
  torque uncertainty (alpha, beta); the additive eta; the angle and rate rows; at the
  intersample instants.

Disturbance: velocity channels d_x w + vx_res (flat_bounds), angle channels 0, rate channels the
1 kHz hold (zoh, see zoh_bound) and, for RotorPy, the motor lag (lag_bound).
"""
from __future__ import annotations

import dataclasses
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import refgov.quadrotor.robust as rb  # noqa: E402
from flat_tilt import FlatBounds, flat_bounds  # noqa: E402
from refgov.base.errors import DisturbanceTooLargeError  # noqa: E402
from refgov.core.lifting import monomial_basis, monomial_bounds  # noqa: E402
from refgov.quadrotor.closed_loop import design_system  # noqa: E402
from refgov.quadrotor.mismatch import InnerLoopGains  # noqa: E402
from refgov.quadrotor.parameters import QuadrotorParameters  # noqa: E402
from refgov.quadrotor.thrust import mixing_matrix, rotor_thrust_polynomials, torque_constraint_rows  # noqa: E402
from refgov.quadrotor.control import wrench_polynomial  # noqa: E402
from refgov.core.sets import (QuadraticConstraint, Zonotope, quadratic_constraints,  # noqa: E402
                         region_box_constraints, robust_lifted_admissible_set,
                         robust_maximal_admissible_set)


def polygon_rows(i, j, sign_j, radius, psi_bar, n_full=16, n_arc=4):
    """Rows c.(z_i, sign_j z_j) <= b, inner polygon keeping |Rz(-g) (x, y)|_inf <= radius for
    all |g| <= psi_bar (or the disc when psi_bar >= pi/4 or radius-as-disc)."""
    if psi_bar >= math.pi / 4:
        angles = np.arange(n_full) * 2 * math.pi / n_full
        delta = 2 * math.pi / n_full
    else:
        base = np.linspace(-psi_bar, psi_bar, n_arc + 1)
        delta = 2 * psi_bar / n_arc
        angles = np.concatenate([base + k * math.pi / 2 for k in range(4)])
    H = np.zeros((angles.size, 8))
    H[:, i] = np.cos(angles)
    H[:, j] = sign_j * np.sin(angles)
    return H, np.full(angles.size, radius * math.cos(delta / 2))


def disc_rows(i, j, radius, n=16):
    angles = np.arange(n) * 2 * math.pi / n
    H = np.zeros((n, 8))
    H[:, i], H[:, j] = np.cos(angles), np.sin(angles)
    return H, np.full(n, radius * math.cos(math.pi / n))


def speed_rows(speed_max):
    """|v_x|, |v_y| <= speed_max (None: no rows). A design choice that bounds the region's speeds,
    so the velocity-affine mismatch terms (drag rotated by the yaw) are bounded where the
    governed flight is, not at the drag-limited top speed."""
    if speed_max is None:
        return np.zeros((0, 8)), np.zeros(0)
    H = np.zeros((4, 8))
    H[0, 0], H[1, 0], H[2, 4], H[3, 4] = 1.0, -1.0, 1.0, -1.0
    return H, np.full(4, float(speed_max))


def linear_rows(params, omega, psi_bar, speed_max=None):
    a = math.tan(params.theta_max)
    Ha, ha = polygon_rows(1, 5, -1.0, a, psi_bar)          # (t_x, t_y) = (z1, -z5)
    Hr, hr = disc_rows(2, 6, omega)                         # |(t_x', -t_y')|_2 <= omega
    Ht, ht = torque_constraint_rows(params)
    Hv, hv = speed_rows(speed_max)
    return np.vstack([Ha, Hr, Ht, Hv]), np.concatenate([ha, hr, ht, hv])


def zoh_bound(params, deriv, omega, r_bar, yaw_acc, h_inner):
    """|t''(t) - u(z(t))| over one inner period (the FL is exact at the inner samples):
    <= h_inner (sup|u'| + sup|t'''| with the rotor thrusts held). Norm bounds, report sec. 4."""
    W = wrench_polynomial(params).coefficients
    rates = deriv.rates
    # u_lon = W[2] . z / J_yy (linear monomials 1..8 -> z0..z7)
    du = [float(np.abs(W[row, 1:9] / J) @ rates) for row, J in ((2, params.J_yy), (1, params.J_xx))]
    tdd = max(rates[2], rates[6])          # |t''| (rate coordinates' derivative bound)
    td = math.hypot(deriv.values[2], deriv.values[6])
    t_abs = math.hypot(math.tan(params.theta_max), math.tan(params.phi_max) / math.cos(params.theta_max))
    nmin = math.cos(params.theta_max) * math.cos(params.phi_max)
    w = omega
    Om = math.hypot(w, r_bar)
    # |(p', q')| <= (n_z |t''| + |f|) |G^-1|; |G^-1|_2 <= 1/n_min^2 (crude, see report)
    A1 = (math.sqrt(2) * tdd + 2 * w * td + Om * w * (1 + t_abs)) / nmin ** 2
    W1 = math.hypot(A1, yaw_acc)
    J = max(params.J_xx, params.J_yy, params.J_zz) / min(params.J_xx, params.J_yy)
    A2 = 2 * J * Om * W1                   # held torque: J w'' = -(w' x J w + w x J w')
    n1 = w
    n2 = Om * w + A1
    n3 = Om * Om * w + 2 * Om * A1 + W1 * w + A2
    tddd = (n3 * (1 + t_abs) + 3 * n1 * math.sqrt(2) * tdd + 3 * n2 * td) / nmin
    return h_inner * (max(du) + tddd), dict(du=du, tddd=tddd, A1=A1)


@dataclasses.dataclass
class FlatDesignResult:
    exists: bool
    info: dict


def flat_design(params: QuadrotorParameters, wind=(2.0, 2.0), omega_deg=120.0, intersample=2,
                inner_rate_hz=1000.0, lag=None, gains=None, lifting="full", verbose=True,
                yaw="body", speed_max=None):
    """lag: None, or (tau_m, rotor thrust rate bound function) -> extra rate/thrust terms."""
    t_start = time.perf_counter()
    gains = gains or InnerLoopGains()
    omega = math.radians(omega_deg)
    Ts, M = params.Ts, intersample
    h = Ts / M
    A_z = design_system(params)
    E = np.eye(8)
    spec = rb.DisturbanceSpec(wind_max=wind, rate_max_deg_s=omega_deg, intersample_points=M)
    # psi bound first (depends on angles and rates only): a dry run of the bounds
    fb = flat_bounds(params, omega, wind, (1.0, 1.0), gains, yaw=yaw)
    psi_bar = fb.region.psi
    H1, h1 = linear_rows(params, omega, psi_bar, speed_max)
    nominal = robust_maximal_admissible_set(A_z, H1, h1, E, Zonotope(np.zeros(8), np.zeros((8, 0))))
    extremes = rb.tube_extremes(params, nominal.polyhedron)
    wind_b = rb._wind_bounds(params, wind)
    deriv = rb.derivative_bounds(params, spec, wind_b, extremes, h)
    speeds = (1.1 * deriv.values[0] + 0.1, 1.1 * deriv.values[4] + 0.1)
    zoh = 0.0
    lag_rate = 0.0
    lag_eta = 0.0
    for it in range(12):
        fb = flat_bounds(params, omega, wind, speeds, gains, yaw=yaw)
        lon = np.array([params.d_x * wind[0] + fb.vx, 0.0, zoh + lag_rate])
        lat = np.array([params.d_y * wind[1] + fb.vy, 0.0, zoh + lag_rate])
        bounds = rb.DisturbanceBounds(lon, lat, 0.0, 0.0)
        deriv = rb.derivative_bounds(params, spec, bounds, extremes, h)
        new_zoh = 0.0
        if inner_rate_hz:
            new_zoh, zinfo = zoh_bound(params, deriv, omega, fb.region.r, fb.yaw_accel, 1.0 / inner_rate_hz)
        new_lag_rate, new_lag_eta = (0.0, 0.0) if lag is None else lag(params, deriv)
        implied = (float(deriv.values[0]), float(deriv.values[4]))
        ok = (implied[0] <= speeds[0] and implied[1] <= speeds[1] and new_zoh <= zoh * (1 + 1e-9)
              and new_lag_rate <= lag_rate * (1 + 1e-9) + 0 and new_lag_eta <= lag_eta * (1 + 1e-9))
        if ok:
            break
        speeds = (max(implied[0], speeds[0]), max(implied[1], speeds[1]))
        zoh = max(zoh, 1.05 * new_zoh)
        lag_rate, lag_eta = max(lag_rate, 1.05 * new_lag_rate), max(lag_eta, 1.05 * new_lag_eta)
    else:
        return FlatDesignResult(False, dict(reason="no fixed point", speeds=speeds, zoh=zoh))
    out = dict(psi_bar=psi_bar, r_bar=fb.region.r, speeds=speeds, vx=fb.vx, vy=fb.vy, lon=lon.tolist(),
               lat=lat.tolist(), zoh=zoh, lag_rate=lag_rate, lag_eta=lag_eta,
               eta_up=fb.eta_up.tolist(), eta_down=fb.eta_down.tolist(), collective=fb.collective,
               yaw_acc=fb.yaw_accel, additive=fb.additive.tolist(), iterations=it + 1)
    if verbose:
        print({k: (np.round(v, 4).tolist() if isinstance(v, (list, tuple, np.ndarray)) else round(v, 4) if isinstance(v, float) else v) for k, v in out.items()}, flush=True)
    W = rb._reach(params, bounds, Ts)
    try:
        set_z1 = robust_maximal_admissible_set(A_z, H1, h1, E, W)
    except DisturbanceTooLargeError as exc:
        out.update(stage="R", scale=exc.largest_scale, msg=str(exc)[:300])
        return FlatDesignResult(False, out)
    region = set_z1.polyhedron
    lo, hi = region.coordinate_bounds()
    extremes = rb.tube_extremes(params, region)
    deriv = rb.derivative_bounds(params, spec, bounds, extremes, h)
    mu_angle = max(deriv.curvature[1], deriv.curvature[5]) * h * h / 8.0
    # rate rows: smooth part's curvature (no d' assumed) + the rough part d_q h / 2 (zoh, lag)
    mu_rate = max(deriv.curvature[2], deriv.curvature[6]) * h * h / 8.0 + (zoh + lag_rate) * h / 2.0
    coeffs, exps = rotor_thrust_polynomials(params)
    Minv = np.linalg.inv(mixing_matrix(params))
    Wp = wrench_polynomial(params).coefficients
    u_lon = Wp[2] / params.J_yy      # over the 11 monomials
    u_lat = Wp[1] / params.J_xx
    # add the squares z1^2, z5^2
    sq = np.zeros((2, 8), dtype=int)
    sq[0, 1], sq[1, 5] = 2, 2
    exps2 = np.vstack([exps, sq])
    rows_poly = []
    for i in range(4):
        base = np.concatenate([coeffs[i], [Minv[i, 0] * params.m * params.g / 2.0] * 2])
        for a_v in fb.alpha[i]:
            for b_v in fb.beta[i]:
                extra = np.concatenate([a_v * u_lon + b_v * u_lat, [0.0, 0.0]])
                rows_poly.append((i, base + extra))
    # thrust margins between instants: rough (velocity terms) + smooth curvature + squares
    r_, c_, v_ = deriv.rates, deriv.curvature, deriv.values
    smooth = [1, 2, 5, 6]

    def thrust_margin(poly):
        lin = np.zeros(8)
        for k, e in enumerate(exps2):
            if e.sum() == 1:
                lin[int(np.flatnonzero(e)[0])] += poly[k]
        al, be = poly[9], poly[10]
        s1, s5 = poly[11], poly[12]
        rough = (abs(lin[0]) * r_[0] + abs(lin[4]) * r_[4] + abs(al) * (r_[1] * v_[0] + v_[1] * r_[0])
                 + abs(be) * (r_[5] * v_[4] + v_[5] * r_[4])
                 + (abs(lin[2]) + abs(lin[6])) * (zoh + lag_rate))
        curv = (sum(abs(lin[j]) * c_[j] for j in smooth)
                + 2 * abs(s1) * (r_[1] ** 2 + v_[1] * c_[1]) + 2 * abs(s5) * (r_[5] ** 2 + v_[5] * c_[5]))
        return curv * h * h / 8.0 + rough * h / 2.0

    T_lo, T_hi = 0.0, params.T_max
    a_lim = math.tan(params.theta_max)
    basis = monomial_basis(8, 2)
    constraints = []
    instants = [j * h for j in range(M)] + [Ts]
    Ha, ha = polygon_rows(1, 5, -1.0, a_lim, psi_bar)
    Hr, hr = disc_rows(2, 6, omega)
    for j, tau in enumerate(instants):
        Mt = None if j == 0 else rb.intra_sample_map(params, tau)
        F = rb._reach(params, bounds, tau)
        for i, poly in rows_poly:
            mu = thrust_margin(poly)
            constraints += quadratic_constraints(poly, exps2, -np.inf, T_hi, output_map=Mt, extra=F,
                                                 margin=fb.eta_up[i] + lag_eta + mu)
            constraints += quadratic_constraints(poly, exps2, T_lo, np.inf, output_map=Mt, extra=F,
                                                 margin=fb.eta_down[i] + lag_eta + mu)
        if j == M:
            continue
        for H, hh, mu in ((Ha, ha, mu_angle * math.sqrt(2)), (Hr, hr, mu_rate * math.sqrt(2))):
            for row, b in zip(H, hh):
                constraints.append(QuadraticConstraint(-b, row, np.zeros((8, 8)), output_map=Mt, extra=F,
                                                       margin=mu))
    try:
        set_z = robust_lifted_admissible_set(A_z, basis, constraints, E, W, region,
                                             region_rows=region_box_constraints(region, basis))
    except DisturbanceTooLargeError as exc:
        out.update(stage="O", scale=exc.largest_scale, msg=str(exc)[:300],
                   seconds=time.perf_counter() - t_start)
        return FlatDesignResult(False, out)
    out.update(stage="done", t_star=(set_z1.t_star, set_z.t_star),
               rows=(set_z1.polyhedron.n_rows, set_z.polyhedron.n_rows),
               worst_Z1=set_z1.worst_margin, worst_Z=set_z.worst_margin,
               mu=dict(angle=mu_angle, rate=mu_rate), seconds=time.perf_counter() - t_start,
               set_z1=set_z1, set_z=set_z, basis=basis, box=monomial_bounds(basis, lo, hi))
    return FlatDesignResult(True, out)


def summary(res):
    return {k: v for k, v in res.info.items() if k not in ("set_z1", "set_z", "basis", "box")}


if __name__ == "__main__":
    params = QuadrotorParameters()
    args = sys.argv[1:] or ["120"]
    for a in args:
        r = flat_design(params, omega_deg=float(a))
        print(a, r.exists, summary(r), flush=True)
