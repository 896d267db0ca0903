"""RotorPy's 25 deg / 1 m/s design (``model_mismatch = "rotorpy"``): a search over the design's knobs.

Run: ``PYTHONPATH=src python research/issue-23/rotorpy_search.py STAGE [--shard i/n]`` with STAGE
one of the sweeps of :func:`stages` (coarse, damping, floor, speed, slow, trade, speed2, refine,
refine2), or ``one`` with ``--a A`` / ``--p P --wn WN --zeta Z`` / ``--gains K1,K2,K3`` and
``--rate --speed --floor --spread --lifting --yaw``.

Found: with speed rows at 3 m/s the rate disc binds first and, wherever it passes, O_inf,Z's lower
thrust row lacks 0.2-0.6 N; at 45 deg/s with speed rows at 1.5 m/s and the poles at 0.892 of the
paper's the design exists (``examples/rotorpy-guarantee-25.toml``).

Each configuration designs ``design_envelope(params, disturbance=DisturbanceSpec(wind_max=(1, 1),
model_mismatch="rotorpy", rate_max_deg_s=R, speed_max_mps=V), lifting=..., cache=None)`` for the
vehicle with ``tau_m`` = 5 ms at 25 deg (as ``benchmarks/tilt_guarantee.py --plant rotorpy
--tau-m 0.005 --lag-design --mismatch rotorpy`` does), and logs one line to
``research/issue-23/logs/rotorpy_search.txt``: the knobs, then either the design (t*, rows,
worst margin, seconds) or the largest scale of the disturbance set that fits and the stage that
binds (the exception's message).

The velocity loop of Eq. (18), ``s^3 + k3 s^2 + k2 s + k1``, is placed by its poles: a real
pole ``-p`` and a complex pair of natural frequency ``wn`` and damping ``zeta``,
``(s + p)(s^2 + 2 zeta wn s + wn^2)``: ``k3 = p + 2 zeta wn``, ``k2 = wn^2 + 2 zeta wn p``,
``k1 = p wn^2``. The paper's 24 / 196 / 467 is about ``p`` 4.0, ``wn`` 10.81, ``zeta`` 0.925.
The floor and the lag rows' spread (``refgov.quadrotor.robust_tilt.SPEED_LAG_FLOOR``,
``SPEED_LAG_SPREAD``: module constants, design choices that keep the sets sound) are set on the
module for the run.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import time
from pathlib import Path

import numpy as np

LOG = Path(__file__).resolve().parent / "logs" / "rotorpy_search.txt"


def gains(p: float, wn: float, zeta: float) -> tuple[float, float, float]:
    """``k1, k2, k3`` of ``(s + p)(s^2 + 2 zeta wn s + wn^2)``."""
    return p * wn * wn, wn * wn + 2.0 * zeta * wn * p, p + 2.0 * zeta * wn


def poles(k1: float, k2: float, k3: float) -> tuple[float, float, float]:
    """``p, wn, zeta`` of ``s^3 + k3 s^2 + k2 s + k1`` (one real pole and a complex pair)."""
    roots = np.roots([1.0, k3, k2, k1])
    real = roots[np.argmin(np.abs(roots.imag))].real
    pair = roots[np.argmax(roots.imag)]
    wn = abs(pair)
    return -real, wn, -pair.real / wn


PAPER = poles(467.0, 196.0, 24.0)


def _thrust_terms(fb, params) -> dict:  # noqa: ANN001 - TiltBounds
    """The lower thrust rows' mismatch band ``eta_down`` (:func:`refgov.quadrotor.tilt_mismatch.tilt_bounds`)
    by its terms, N per rotor (the largest rotor's): the collective's residual, the rate-quadratic
    and gyroscopic torques, the yaw torque."""
    from refgov.quadrotor.thrust import mixing_matrix
    from refgov.quadrotor.tilt_mismatch import yaw_torque_bound

    Minv = np.linalg.inv(mixing_matrix(params))
    tau3 = yaw_torque_bound(params, fb.yaw_accel, fb.region.rate)
    return {"eta_down": float(np.max(fb.eta_down)),
            "collective": float(np.max(np.abs(Minv[:, 0]) * params.m * max(-fb.collective[0], fb.collective[1]))),
            "additive": float(np.max(fb.additive)), "yaw": float(np.max(np.abs(Minv[:, 3]) * tau3)),
            "yaw_accel": float(fb.yaw_accel), "psi": float(fb.region.psi), "az": float(fb.region.az),
            "vx": float(fb.region.vx)}


def design_one(p: float, wn: float, zeta: float, rate: float, speed: float = 3.0, floor: float = 0.4,
               spread: float = 0.02, lifting: str = "minimal", angle: float = 25.0, wind: float = 1.0,
               yaw: tuple[float, float] | None = None, k: tuple[float, float, float] | None = None) -> dict:
    """One design; ``yaw = (k_psi, k_r)`` sets the tilt loop's yaw gains *for the design only*
    (``robust_tilt.TILT_YAW_GAINS``; the plants fly :data:`refgov.quadrotor.tilt_loop.TILT_YAW_GAINS`):
    what a yaw-gain knob would give, not a design to fly. ``k = (k1, k2, k3)``: the gains as given
    (``p, wn, zeta`` then only label them)."""
    from refgov.base.errors import DisturbanceTooLargeError, RefgovError
    from refgov.quadrotor import robust_tilt
    from refgov.quadrotor.tilt_loop import TILT_YAW_GAINS
    from refgov.quadrotor.design import design_envelope
    from refgov.quadrotor.disturbance import DisturbanceSpec
    from refgov.quadrotor.parameters import QuadrotorParameters

    k1, k2, k3 = gains(p, wn, zeta) if k is None else k
    robust_tilt.SPEED_LAG_FLOOR, robust_tilt.SPEED_LAG_SPREAD = floor, spread
    robust_tilt.TILT_YAW_GAINS = TILT_YAW_GAINS if yaw is None else tuple(yaw)
    seen = []
    bounds = robust_tilt.tilt_bounds

    def recorded(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202 - the fixed point's last bounds
        out = bounds(*args, **kwargs)
        seen.append((out, args[0]))
        return out

    robust_tilt.tilt_bounds = recorded
    row = {"p": p, "wn": wn, "zeta": zeta, "k1": k1, "k2": k2, "k3": k3, "rate": rate, "speed": speed,
           "floor": floor, "spread": spread, "lifting": lifting, "angle": angle, "wind": wind,
           "yaw": robust_tilt.TILT_YAW_GAINS}
    t0 = time.perf_counter()
    try:
        params = QuadrotorParameters(tau_m=0.005, theta_max=math.radians(angle), phi_max=math.radians(angle),
                                     k1=k1, k2=k2, k3=k3)
        spec = DisturbanceSpec(wind_max=(wind, wind), model_mismatch="rotorpy", rate_max_deg_s=rate,
                               speed_max_mps=speed)
        said: list[str] = []
        row["said"] = said
        d = design_envelope(params, disturbance=spec, lifting=lifting, cache=None, progress=said.append)
        row.update(exists=True, t_star=int(d.Z.t_star), rows_Z1=int(d.Z1.rows), rows_Z=int(d.Z.rows),
                   margin=float(d.robust.worst_margin_Z))
    except DisturbanceTooLargeError as e:
        row.update(exists=False, scale=e.largest_scale, why=str(e).replace("\n", " "))
    except RefgovError as e:  # no fixed point, unstable gains, ...
        row.update(exists=False, scale=float("nan"), why=f"{type(e).__name__}: {e}".replace("\n", " "))
    finally:
        robust_tilt.tilt_bounds = bounds
        robust_tilt.TILT_YAW_GAINS = TILT_YAW_GAINS
    if seen:
        row["eta"] = _thrust_terms(*seen[-1])
    row["seconds"] = time.perf_counter() - t0
    row["terms"] = next((m for m in reversed(row.get("said", [])) if "floor" in m or "lag" in m), "")
    return row


def line(row: dict) -> str:
    knobs = (f"p {row['p']:.3f} wn {row['wn']:.3f} zeta {row['zeta']:.3f} (k1 {row['k1']:.2f} k2 {row['k2']:.2f} "
             f"k3 {row['k3']:.3f}) rate {row['rate']:g} speed {row['speed']:g} floor {row['floor']:g} "
             f"spread {row['spread']:g} {row['lifting']} {row['angle']:g} deg {row['wind']:g} m/s")
    if row["exists"]:
        out = (f"EXISTS t* {row['t_star']} rows {row['rows_Z1']} / {row['rows_Z']} margin {row['margin']:.4f}")
    else:
        why = row["why"]
        named = re.search(r"constraint '([^']*)': p\(0\) = (\S+) and the tightening reaches (\S+) ", why)
        linear = re.search(r"a normalised row with bound (\S+) is tightened by (\S+) ", why)
        if named:
            stage = f"O_inf,Z {named.group(1)}: room {-float(named.group(2)):.4g}, tightening {named.group(3)}"
        elif linear:
            stage = f"O_inf,Z1 linear row: bound {linear.group(1)}, tightening {linear.group(2)}"
        else:
            stage = why[:200]
        out = f"none scale {row['scale']:.4f} [{stage}]"
    if row["yaw"] != (64.0, 16.0):
        knobs += f" yaw {row['yaw'][0]:g},{row['yaw'][1]:g} (design only)"
    eta = row.get("eta")
    terms = "" if eta is None else (
        f" | eta_down {eta['eta_down']:.3f} N = collective {eta['collective']:.3f} + torques {eta['additive']:.3f}"
        f" + yaw {eta['yaw']:.3f} (r' {eta['yaw_accel']:.2f}, psi {eta['psi']:.3f}, a_z {eta['az']:.2f}, v {eta['vx']:.2f})")
    lag = re.search(r"\(([0-9.]+) N per rotor\)", row.get("terms", ""))
    if lag:
        terms += f"; lag's share {lag.group(1)} N"
    return f"{knobs} | {out} | {row['seconds']:.1f} s{terms}"


def log(row: dict) -> None:
    text = line(row)
    print(text, flush=True)
    LOG.parent.mkdir(exist_ok=True)
    with LOG.open("a") as f:
        f.write(text + "\n")


def scaled(a: float) -> tuple[float, float, float]:
    """The paper's poles times ``a``."""
    return PAPER[0] * a, PAPER[1] * a, PAPER[2]


def stages() -> dict[str, list[dict]]:
    p0, wn0, z0 = scaled(0.894)
    out: dict[str, list[dict]] = {}
    # Coarse: the real pole and the pair's frequency apart, damping as the paper's.
    out["coarse"] = [dict(p=p0 * fp, wn=wn0 * fw, zeta=z0, rate=r)
                     for fp in (0.8, 1.0, 1.2) for fw in (0.95, 1.0, 1.05) for r in (60.0, 65.0)
                     if not (fp == 1.0 and fw == 1.0 and r == 65.0)]
    out["damping"] = [dict(p=p0, wn=wn0, zeta=z, rate=r) for z in (0.7, 0.8, 1.0) for r in (60.0, 65.0)]
    # The lower thrust row of O_inf,Z binds wherever O_inf,Z1 passes: lower floors (more room,
    # a larger speed-lag residual), slower speed rows (a smaller collective residual).
    out["floor"] = [dict(p=p0, wn=wn0, zeta=z0, rate=r, floor=f) for f in (0.1, 0.2, 0.3) for r in (45.0, 55.0, 65.0)]
    out["speed"] = [dict(p=pp, wn=ww, zeta=z0, rate=r, speed=v) for (pp, ww, _z) in (scaled(0.892), scaled(1.0))
                    for v in (2.0, 2.5) for r in (50.0, 60.0)]
    # Slower real poles let O_inf,Z1 through: O_inf,Z's lower thrust row there, at slower rates.
    out["slow"] = [dict(p=pp, wn=ww, zeta=z0, rate=r) for pp in (2.0, 2.5) for ww in (8.6, 9.1)
                   for r in (50.0, 55.0, 60.0)]
    out["damping"] = [dict(p=2.903, wn=9.110, zeta=z, rate=60.0) for z in (0.7, 0.8, 1.0, 1.2)]
    # Where O_inf,Z1 passes (p 2.9, wn 9.1, 60 deg/s): trade its slack for O's room, a lower
    # floor with a smaller lag-row spread (the command gap, so the residual, shrinks with it).
    out["trade"] = [dict(p=2.903, wn=9.110, zeta=z0, rate=60.0, floor=f, spread=sp)
                    for f in (0.3, 0.35) for sp in (0.005, 0.01, 0.02)]
    # Slower speed rows and rate limits shrink O's lower thrust row's needs most.
    out["speed2"] = [dict(p=pp, wn=ww, zeta=z0, rate=r, speed=v) for (pp, ww, _z) in (scaled(0.892), scaled(0.95))
                     for v in (1.0, 1.5, 2.0) for r in (40.0, 45.0, 50.0)]
    # Around the designs found (45 deg/s at 1.5 m/s): the larger envelopes next to them.
    out["refine"] = [dict(p=pp, wn=ww, zeta=z0, rate=r, speed=v) for (r, v) in ((45.0, 2.0), (50.0, 1.5))
                     for pp in (3.2, 3.62) for ww in (9.2, 9.57, 9.9)]
    # 45 deg/s at 2 m/s: O's lower row comes closest at p 3.62, wn 9.9, the rate disc at 0.95 (3.86, 10.19).
    out["refine2"] = [dict(p=pp, wn=ww, zeta=z0, rate=45.0, speed=2.0) for pp in (3.62, 3.75) for ww in (10.05, 10.2)]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("stage")
    ap.add_argument("--p", type=float)
    ap.add_argument("--wn", type=float)
    ap.add_argument("--zeta", type=float)
    ap.add_argument("--gains", default=None, metavar="K1,K2,K3", help="Eq. (18)'s gains themselves")
    ap.add_argument("--a", type=float, help="the paper's poles times a (instead of --p --wn --zeta)")
    ap.add_argument("--rate", type=float, default=65.0)
    ap.add_argument("--speed", type=float, default=3.0)
    ap.add_argument("--floor", type=float, default=0.4)
    ap.add_argument("--spread", type=float, default=0.02)
    ap.add_argument("--lifting", default="minimal")
    ap.add_argument("--angle", type=float, default=25.0)
    ap.add_argument("--wind", type=float, default=1.0)
    ap.add_argument("--yaw", default=None, help="k_psi,k_r: the yaw gains, for the design only")
    ap.add_argument("--shard", default="0/1", help="i/n: every n-th configuration from the i-th")
    args = ap.parse_args()
    if args.stage == "one":
        p, wn, zeta = scaled(args.a) if args.a is not None else (args.p, args.wn, args.zeta)
        k = None if args.gains is None else tuple(float(x) for x in args.gains.split(","))
        if k is not None:
            p, wn, zeta = poles(*k)
        log(design_one(p, wn, zeta, args.rate, args.speed, args.floor, args.spread, args.lifting, args.angle,
                       args.wind, None if args.yaw is None else tuple(float(x) for x in args.yaw.split(",")), k))
        return
    i, n = (int(x) for x in args.shard.split("/"))
    for config in stages()[args.stage][i::n]:
        log(design_one(**config))


if __name__ == "__main__":
    sys.exit(main())
