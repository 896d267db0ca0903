"""The price over non-uniform pole placements of the velocity loop (Eq. 18) of the 1 kHz /
2 m/s / 25 deg tilt design: which placement tracks the fastest circle.

Eq. (18)'s closed loop is ``s^3 + k3 s^2 + k2 s + k1`` (the paper's roots about -4.0 and
-10 +- 4.1j). Here its roots are placed as a real pole ``-p`` and a pair of natural frequency
``wn`` and damping ``zeta`` (``zeta >= 1``: the pair made real, ``-wn (zeta +- sqrt(zeta^2 - 1))``),
so ``k3 = p + 2 zeta wn``, ``k2 = wn^2 + 2 zeta wn p``, ``k1 = p wn^2``; crossed with the rate
limit, the speed rows and the position gain ``k_p`` (all inputs of the design's derivation:
QuadrotorParameters and DisturbanceSpec). Every configuration is designed (no cache) and flown by
the compiled rigid body at 1 kHz on R = 1.8 m from rest in still air at the given rates
(research/issue-23/sampled_price.py's :func:`largest_tracked`, refgov.jobs.robustness's test of
"tracked"); a design that does not exist is logged with its scale. One JSON line per
configuration is appended to research/issue-23/logs/pole_price.txt.

Run: ``PYTHONPATH=src python research/issue-23/pole_price.py GRID [--workers 2]``, GRID one of
:data:`GRIDS`'s names.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

HERE = Path(__file__).resolve().parent
LOG = HERE / "logs" / "pole_price.txt"
sys.path.insert(0, str(HERE))

RATES = (1.3, 1.35, 1.4)
RATES_UP = (1.35, 1.4, 1.45, 1.5)
PAPER = (4.0, math.sqrt(467.0 / 4.0), 10.0 / math.sqrt(467.0 / 4.0))  # (p, wn, zeta) of the paper's roots


def gains(p: float, wn: float, zeta: float) -> tuple[float, float, float]:
    """``(k1, k2, k3)`` of ``(s + p)(s^2 + 2 zeta wn s + wn^2)``."""
    return p * wn * wn, wn * wn + 2.0 * zeta * wn * p, p + 2.0 * zeta * wn


def _grid(**axes) -> list[dict]:  # noqa: ANN003
    keys = list(axes)
    return [dict(zip(keys, vals)) for vals in itertools.product(*(axes[k] for k in keys))]


def _real(slow: tuple[float, ...], fast: tuple[float, ...], **rest) -> list[dict]:  # noqa: ANN003
    """Three real roots: ``-p`` and the pair ``-r1, -r2`` as ``(wn, zeta) = (sqrt(r1 r2),
    (r1 + r2) / (2 wn))``, over the slow pairs ``p <= r1`` of ``slow`` and ``r2`` in ``fast``."""
    out = []
    for p, r1 in itertools.combinations_with_replacement(slow, 2):
        for r2 in fast:
            wn = math.sqrt(r1 * r2)
            for extra in _grid(**rest):
                out.append({"p": p, "wn": round(wn, 6), "zeta": round((r1 + r2) / (2.0 * wn), 6), **extra})
    return out


#: Named sweeps: each a list of configurations (p, wn, zeta, rate_max_deg_s, speed_max_mps, k_p).
GRIDS = {
    # coarse: the three root parameters apart, the example's rate limit, speed rows and k_p
    "coarse": _grid(p=(2.0, 2.8, 3.6, 4.5), wn=(6.0, 7.56, 9.0), zeta=(0.7, 0.925, 1.2, 1.6),
                    rate=(75.0,), speed=(3.0,), kp=(2.0,)),
    # the coarse grid's best are two slow real roots near 3-4.5 and a fast one near 20-26
    "real": _real((2.8, 3.2, 3.6, 4.2), (22.0, 30.0), rate=(75.0,), speed=(3.0,), kp=(2.0,))
    + _grid(p=(3.6,), wn=(9.0,), zeta=(1.6,), rate=(85.0,), speed=(3.0,), kp=(2.0,))
    + _grid(p=(3.6,), wn=(9.0,), zeta=(1.6,), rate=(75.0,), speed=(3.5,), kp=(2.0,)),
    # the speed rows bind for the real roots (3.5 m/s: 1.4 tracked): their bound, and neighbours
    "speed": _grid(p=(3.6,), wn=(9.0,), zeta=(1.6,), rate=(75.0,), speed=(3.2, 3.35, 3.5, 3.7), kp=(2.0,),
                   rates=(RATES_UP,))
    + _real((3.2, 3.6), (22.0, 30.0), rate=(75.0,), speed=(3.5,), kp=(2.0,), rates=(RATES_UP,))[1:],
    # around the best (-3.2, -3.2, -30 at 3.5 m/s): its speed rows, and its roots moved
    "near": _real((3.2,), (30.0,), rate=(75.0,), speed=(3.3, 3.7), kp=(2.0,), rates=(RATES_UP,))
    + _real((3.0,), (30.0,), rate=(75.0,), speed=(3.5,), kp=(2.0,), rates=(RATES_UP,))
    + _real((3.2,), (26.0, 34.0), rate=(75.0,), speed=(3.5,), kp=(2.0,), rates=(RATES_UP,)),
    # -3, -3, -30 at 3.5 m/s tracks 1.5: its speed rows, and its slow roots moved
    "near3": _real((3.0,), (30.0,), rate=(75.0,), speed=(3.3, 3.7), kp=(2.0,), rates=(RATES_UP,))
    + _real((2.8,), (30.0,), rate=(75.0,), speed=(3.5,), kp=(2.0,), rates=(RATES_UP,)),
}


def run_one(cfg: dict) -> dict:
    """Design and fly one configuration; its log record."""
    from refgov.base.errors import DisturbanceTooLargeError, RefgovError
    from refgov.quadrotor.disturbance import DisturbanceSpec
    from refgov.quadrotor.parameters import QuadrotorParameters
    from sampled_price import largest_tracked

    k1, k2, k3 = gains(cfg["p"], cfg["wn"], cfg["zeta"])
    rec = {**cfg, "k1": round(k1, 6), "k2": round(k2, 6), "k3": round(k3, 6)}
    t0 = time.time()
    try:
        params = dataclasses.replace(QuadrotorParameters(), k1=k1, k2=k2, k3=k3, k_p=cfg["kp"])
        spec = DisturbanceSpec(wind_max=(2.0, 2.0), model_mismatch="nonlinear", inner_loop="tilt",
                               rate_max_deg_s=cfg["rate"], speed_max_mps=cfg["speed"], inner_rate_hz=1000.0)
        best, rows, _, design_s = largest_tracked(params, spec, cfg.get("rates", RATES))
        rec.update(largest_tracked=best, rms_m={str(r["rate"]): r["rms_m"] for r in rows},
                   design_s=round(design_s, 1))
    except DisturbanceTooLargeError as exc:
        rec.update(largest_tracked=None, no_design_scale=round(exc.largest_scale, 4),
                   why=str(exc).split(". ")[0][:160])
    except RefgovError as exc:
        rec.update(largest_tracked=None, error=str(exc)[:200])
    rec["seconds"] = round(time.time() - t0, 1)
    return rec


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("grid", choices=sorted(GRIDS))
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    LOG.parent.mkdir(exist_ok=True)
    with ProcessPoolExecutor(args.workers) as pool, LOG.open("a") as log:
        for rec in pool.map(run_one, GRIDS[args.grid]):
            rec = {"grid": args.grid, **rec}
            log.write(json.dumps(rec) + "\n")
            log.flush()
            print(json.dumps(rec), flush=True)


if __name__ == "__main__":
    main()
