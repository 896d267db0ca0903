"""Brute force: the 25 deg / 2 m/s guarantee of the tilt design on the rigid body, and its price.

Run: ``python benchmarks/tilt_guarantee.py [--flights 2000] [--duration 20] [--seed 23]
[--workers 2] [--price] [--wind 2] [--inner-rate-hz HZ] [--plant compiled|rotorpy|nonlinear]
[--tau-m S [--lag-design]] [--angle-deg D] [--rate-deg-s R] [--gain-scale A | --velocity-gains
K1,K2,K3] [--speed-max-mps V]``.

``--gain-scale A`` designs for, and flies, the velocity loop of Eq. (18) with its poles times
``A`` (``k3 A``, ``k2 A^2``, ``k1 A^3``); ``--velocity-gains`` sets ``k1, k2, k3`` themselves
(``examples/sampled-loop-gentle.toml`` is ``--velocity-gains 307.2,202.24,36.4 --speed-max-mps
3.5``). ``--speed-max-mps`` the speed rows (default 3). The price's rates are 0.1 rad/s apart,
0.05 from 1.2.

``--inner-rate-hz`` designs for, and flies, the tilt loop sampled at that rate (commands held
between its samples); ``--wind`` the bound ``wind_max = [W, W]`` (default 2), which the winds
below then reach. ``--plant rotorpy`` flies RotorPy's multirotor (its motor lag and its 1 kHz
controller) and ``--plant nonlinear`` the ``solve_ivp`` rigid body, with ``--tau-m`` as the motor
time constant (both outside what the design covers when they lag: measured, not guaranteed),
unless ``--lag-design`` designs for the vehicle with that ``tau_m`` (the lagged tilt design,
:mod:`refgov.quadrotor.motor_lag`), which the solve_ivp rigid body then flies inside its
guarantee (RotorPy, which lags its rotor speeds, flies it outside: measured).

The design: ``[disturbance] wind_max = [2, 2], model_mismatch = "nonlinear", inner_loop = "tilt",
rate_max_deg_s = 75, speed_max_mps = 3`` at the default 25 deg. Each flight: a random case of the
campaign's generator (circles, ramped circles, lemniscates, waypoint paths; starts up to 0.5 m
off), flown by the compiled rigid body with the tilt loop (continuous, RK4 at 0.5 ms) in one of
six winds within the bound, in turn: constant at a vertex ``(+-2, +-2)``, constant inside, steps
at the vertices (``steps:2``, ``vertices=True``), steps inside, a sine of amplitude 2 (``sine:2,P``,
which turns: ``2 [sin, cos]``) and a sine inside. Judged at the samples and at 10 points
between them (pitch/roll within 25 deg, commanded thrusts within ``[0, T_max]``), and at every
sample whether the state was in the set (``inadmissible``).

Prints the counts, the worst margins (angle, deg; thrust, N), the median rms tracking error,
the region's use (yaw, yaw rate and speed against the bounds the design assumed) and the
throughput. ``--price`` also measures the largest rate tracked on R = 1.8 m from rest in still
air by this design and by the nominal design (the physical boundary is 1.49 rad/s).
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import time

import numpy as np

from refgov.base.interrupts import process_pool
from refgov.quadrotor.disturbance import DisturbanceSpec
from refgov.quadrotor.parameters import QuadrotorParameters

SPEC = DisturbanceSpec(wind_max=(2.0, 2.0), model_mismatch="nonlinear", inner_loop="tilt",
                       rate_max_deg_s=75.0, speed_max_mps=3.0)
PLANT = "compiled"
TAU_M = None
LAG_DESIGN = False
WINDS = ("constant-vertex", "constant-inside", "steps-vertex", "steps-inside", "sine-2", "sine-inside")


def _wind(kind: str, rng: np.random.Generator, seed: int, duration: float, Ts: float):  # noqa: ANN202
    from refgov.flight.wind import make_wind

    W = SPEC.wind_max[0]
    if kind == "constant-vertex":
        wx, wy = W * rng.choice([-1.0, 1.0], 2)
        return make_wind(f"constant:{wx:g},{wy:g}", duration=duration)
    if kind == "constant-inside":
        wx, wy = rng.uniform(-W, W, 2)
        return make_wind(f"constant:{float(wx)!r},{float(wy)!r}", duration=duration)
    if kind == "steps-vertex":
        return make_wind(f"steps:{W:g}", seed=seed, duration=duration, sample_time=Ts, vertices=True)
    if kind == "steps-inside":
        return make_wind(f"steps:{float(rng.uniform(0.1, 1.0) * W)!r}", seed=seed, duration=duration, sample_time=Ts)
    period = rng.uniform(0.2, 10.0)
    amp = W if kind == "sine-2" else rng.uniform(0.1, 1.0) * W
    return make_wind(f"sine:{float(amp)!r},{float(period)!r}", duration=duration)


@functools.lru_cache(maxsize=1)
def _design():  # noqa: ANN202 - EnvelopeDesign, once per worker (from $REFGOV_CACHE_DIR)
    from refgov.quadrotor.design import design_envelope

    return design_envelope(_design_params(), disturbance=SPEC, cache=None)


ANGLE_DEG = None
GAIN_SCALE = 1.0
VELOCITY_GAINS: tuple[float, float, float] | None = None


def _design_params() -> QuadrotorParameters:
    """The vehicle the design is for: with ``--lag-design``, the flown one (its ``tau_m``); with
    ``--angle-deg``, its pitch and roll limits."""
    limits = {} if ANGLE_DEG is None else {"theta_max": math.radians(ANGLE_DEG), "phi_max": math.radians(ANGLE_DEG)}
    a = GAIN_SCALE  # the velocity loop's poles (Eq. 18) times a: k3 a, k2 a^2, k1 a^3
    paper = QuadrotorParameters()
    gains = {} if a == 1.0 else {"k1": paper.k1 * a**3, "k2": paper.k2 * a**2, "k3": paper.k3 * a}
    if VELOCITY_GAINS is not None:
        gains = dict(zip(("k1", "k2", "k3"), VELOCITY_GAINS))
    return QuadrotorParameters(tau_m=TAU_M, **limits, **gains) if LAG_DESIGN else QuadrotorParameters(**limits, **gains)


def fly_one(case, index: int, seed: int, duration: float) -> dict:  # noqa: ANN001 - a campaign Case
    """One random flight (module docstring); a row of plain numbers."""
    from refgov.base.errors import ConfigError, InfeasibleStartError
    from refgov.flight import compiled as fast
    from refgov.flight.policies import make_policy

    design = _design()
    params = design.params
    rng = np.random.default_rng([seed, index])
    kind = WINDS[index % len(WINDS)]
    wind = _wind(kind, rng, seed * 100003 + index, duration, params.Ts)
    trajectory = case.build_trajectory()
    s0 = case.initial_state(trajectory)
    policy = make_policy("rg", design, params, trajectory=trajectory)
    start = time.perf_counter()
    try:
        if PLANT == "compiled":
            r = fast.fly_nonlinear(params, trajectory, s0, duration, policy, wind=wind, inner_loop="tilt",
                                   inner_rate_hz=SPEC.inner_rate_hz)
        else:  # RotorPy (its 1 kHz controller and motor lag), or the solve_ivp rigid body with tau_m
            from refgov.flight.plants import make_plant, plant_options
            from refgov.flight.simulation import simulate

            name = "rotorpy" if PLANT == "rotorpy" else "nonlinear"
            vehicle = params if TAU_M is None else params.replace(tau_m=TAU_M)
            plant = make_plant(name, vehicle, wind=wind, **plant_options(name, SPEC))
            r = simulate(params, trajectory, s0, duration, policy, plant=plant)
    except InfeasibleStartError:
        return {"index": index, "wind": kind, "refused": 1}
    seconds = time.perf_counter() - start
    m = r.summary_metrics()
    try:
        _, dense = r.intersample(10)
        dense_T = r.intersample_thrusts(10)
    except ConfigError:  # RotorPy: no dense output (its inner steps are judged by summary_metrics)
        dense, dense_T = r.s[:1], r.thrusts[:1]
    angles = max(float(np.max(np.abs(r.s[:, [3, 6]]))), float(np.max(np.abs(dense[..., [3, 6]]))))
    T = np.concatenate([r.thrusts.ravel(), dense_T.ravel()])
    X = r.native_states
    if X.shape[1] != 12:  # RotorPy's own state [x, v, quaternion (x, y, z, w), w, rotor speeds]
        from refgov.flight.plants.rotorpy_plant import _native12

        X = np.array([_native12({"x": row[0:3], "v": row[3:6], "q": row[6:10], "w": row[10:13]})
                      for row in X])
    info = design.robust.margins
    return {
        "index": index, "wind": kind, "trajectory": case.trajectory_kind, "refused": 0,
        "violations": int(m["violations"]), "max_intersample_violation": float(m["max_intersample_violation"]),
        "inadmissible": int(policy.inadmissible_steps),
        "angle_margin_deg": math.degrees(params.theta_max - angles),
        "thrust_margin_N": float(min(np.min(T), np.min(params.T_max - T))),
        "rms_m": float(m["rms_tracking_error_m"]),
        "psi_use": float(np.max(np.abs(X[:, 8])) / info["psi_bar_rad"]),
        "r_use": float(np.max(np.abs(X[:, 11])) / info["r_bar_rad_s"]),
        "speed_use": float(np.max(np.abs(X[:, 3:5])) / SPEC.speed_max_mps),
        "seconds": seconds,
    }


def price(workers: int) -> list[dict]:
    """Largest rate tracked on R = 1.8 m in still air: this design on the rigid body, the nominal
    design on the design plant (refgov.jobs.robustness's test of "tracked")."""
    from refgov.jobs.robustness import Case, _tracked

    params = _design_params().replace(tau_m=None)  # the same limits, no motors
    robust_vehicle = _design_params()  # with --lag-design: the lagged vehicle and its design
    cases = [Case("tilt robust", "nonlinear", robust_vehicle, SPEC), Case("nominal", "design", params, None)]
    # 0.1 rad/s apart, 0.05 from 1.2 (the 10 % goal against the nominal 1.5 is 1.35)
    rates = tuple(np.round(np.concatenate([np.arange(0.7, 1.15, 0.1), np.arange(1.2, 1.51, 0.05)]), 2))
    out = []
    for case in cases:
        design = case.design(None)
        with process_pool(workers) as pool:
            rows = list(pool.map(_tracked, *zip(*[(case, design, 1.8, float(w)) for w in rates])))
        tracked = [row["rate_rad_s"] for row in rows if row["tracked"]]
        out.append({"design": case.label, "plant": case.plant,
                    "largest_tracked_rate_rad_s": max(tracked) if tracked else None,
                    "violations": int(sum(row["violations"] for row in rows))})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--flights", type=int, default=2000)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--seed", type=int, default=23)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--price", action="store_true")
    ap.add_argument("--wind", type=float, default=2.0)
    ap.add_argument("--inner-rate-hz", type=float, default=None)
    ap.add_argument("--plant", choices=("compiled", "rotorpy", "nonlinear"), default="compiled")
    ap.add_argument("--tau-m", type=float, default=None)
    ap.add_argument("--lag-design", action="store_true")
    ap.add_argument("--angle-deg", type=float, default=None, help="pitch and roll limits (default 25)")
    ap.add_argument("--rate-deg-s", type=float, default=None, help="the design's rate limit (default 75)")
    ap.add_argument("--gain-scale", type=float, default=1.0,
                    help="the velocity loop's poles times this (k3 a, k2 a^2, k1 a^3; default 1: the paper's)")
    ap.add_argument("--velocity-gains", default=None, metavar="K1,K2,K3",
                    help="the velocity loop's gains of Eq. (18) themselves (instead of --gain-scale)")
    ap.add_argument("--speed-max-mps", type=float, default=None, help="the speed rows (default 3)")
    ap.add_argument("--mismatch", choices=("nonlinear", "rotorpy"), default="nonlinear",
                    help="rotorpy: the design for RotorPy's lagged rotor speeds (with --lag-design)")
    args = ap.parse_args()
    if args.lag_design and (args.tau_m is None or args.plant == "compiled"):
        ap.error("--lag-design needs --tau-m and --plant nonlinear (the rigid body with first-order "
                 "motors, inside the guarantee) or rotorpy (its rotor-speed lag: measured, outside it)")
    if not args.gain_scale > 0.0:
        ap.error("--gain-scale must be positive")
    global SPEC, PLANT, TAU_M, LAG_DESIGN, ANGLE_DEG, GAIN_SCALE, VELOCITY_GAINS  # the workers (forked) inherit them
    PLANT, TAU_M, LAG_DESIGN, ANGLE_DEG = args.plant, args.tau_m, args.lag_design, args.angle_deg
    GAIN_SCALE = args.gain_scale
    if args.velocity_gains is not None:
        if args.gain_scale != 1.0:
            ap.error("--velocity-gains and --gain-scale exclude each other")
        try:
            VELOCITY_GAINS = tuple(float(k) for k in args.velocity_gains.split(","))
        except ValueError:
            VELOCITY_GAINS = ()
        if len(VELOCITY_GAINS) != 3 or not all(math.isfinite(k) and k > 0.0 for k in VELOCITY_GAINS):
            ap.error("--velocity-gains takes three positive numbers, K1,K2,K3")
    SPEC = DisturbanceSpec(**{**SPEC.to_dict(), "wind_max": [args.wind, args.wind],
                              **({} if args.inner_rate_hz is None else {"inner_rate_hz": args.inner_rate_hz}),
                              **({} if args.rate_deg_s is None else {"rate_max_deg_s": args.rate_deg_s}),
                              **({} if args.speed_max_mps is None else {"speed_max_mps": args.speed_max_mps}),
                              "model_mismatch": args.mismatch})
    from refgov.quadrotor.design import design_envelope

    if args.flights == 0:  # the price alone
        print(json.dumps(price(args.workers), indent=1))
        return
    t0 = time.perf_counter()
    design = design_envelope(_design_params(), disturbance=SPEC, cache=None)
    print(f"design: {time.perf_counter() - t0:.1f} s (cache: $REFGOV_CACHE_DIR), rows "
          f"{design.Z1.rows} / {design.Z.rows}, worst margin {design.robust.worst_margin_Z:.3f}", flush=True)
    from refgov.jobs.campaign.spec import CampaignSpec

    cases = CampaignSpec.from_mapping({"count": args.flights, "seed": args.seed,
                                       "duration_s": args.duration}).cases()
    t0 = time.perf_counter()
    n = args.flights
    with process_pool(args.workers) as pool:
        rows = list(pool.map(fly_one, cases, range(n), [args.seed] * n, [args.duration] * n,
                             chunksize=8))
    wall = time.perf_counter() - t0
    flown = [r for r in rows if not r["refused"]]
    summary = {
        "flights": len(rows), "refused_starts": len(rows) - len(flown), "duration_s": args.duration,
        "violating_samples": sum(r["violations"] for r in flown),
        "flights_violating_between_samples": sum(r["max_intersample_violation"] > 0 for r in flown),
        "inadmissible_steps": sum(r["inadmissible"] for r in flown),
        "worst_angle_margin_deg": min(r["angle_margin_deg"] for r in flown),
        "worst_thrust_margin_N": min(r["thrust_margin_N"] for r in flown),
        "median_rms_tracking_error_m": float(np.median([r["rms_m"] for r in flown])),
        "region_use": {k: max(r[k] for r in flown) for k in ("psi_use", "r_use", "speed_use")},
        "by_wind": {k: sum(1 for r in flown if r["wind"] == k) for k in WINDS},
        "wall_s": wall, "flights_per_s": len(rows) / wall,
    }
    print(json.dumps(summary, indent=1), flush=True)
    if args.price:
        print(json.dumps(price(args.workers), indent=1))


if __name__ == "__main__":
    main()
