"""Issue 25 item 2, route (a): what lifting the product (g + a_z) theta would cost.

Route (a) keeps the pitch as a state with ``v_x' = (g + a_z) theta - d_x v_x``. Made linear by
feedback, its chain is route (b)'s (``mu_x = g theta_b``), and its pitch is
``theta_a = theta_b / (1 + w)``. The torque ``J theta_a''`` is then rational, and the thrust
rows are polynomial only once multiplied by ``(1 + w)^3``:

    (1 + w)^3 T_i = (m g / 4)(1 + w)^4 + (J / 2l)-shares of
                    N = theta''(1 + w)^2 - 2 theta' w' (1 + w) - theta w'' (1 + w) + 2 theta w'^2

(``theta''``, ``w''`` linear in ``z`` through the closed loop, small-angle collective
``g (1 + w)``; the same for roll). This script builds those degree-4 polynomials exactly over the
12-coordinate design state. It reports their minimal lift (the monomials reachable under the
dynamics), the time to build the lifted dynamics, and how far a MOAS gets in a time budget.

    PYTHONPATH=src python research/issue-25/route_a_lift.py [budget_seconds]
"""

from __future__ import annotations

import multiprocessing as mp
import sys
import time

import numpy as np

from refgov.core.lifting import lifted_dynamics, minimal_basis
from refgov.core.monomials import box_constraint_rows
from refgov.core.polynomials import polynomial_constraint_rows, polynomial_from_terms
from refgov.core.sets.moas import maximal_admissible_set
from refgov.quadrotor.design_3d import design_system_3d, linear_constraint_rows_3d, plant_closed_loop_3d
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import mixing_matrix

N = 12
P = QuadrotorParameters()


def var(j: int) -> dict:
    return {tuple(int(i == j) for i in range(N)): 1.0}


def const(c: float) -> dict:
    return {(0,) * N: float(c)}


def add(*ps: dict) -> dict:
    out: dict = {}
    for p in ps:
        for k, v in p.items():
            out[k] = out.get(k, 0.0) + v
    return {k: v for k, v in out.items() if v != 0.0}


def mul(a: dict, b: dict) -> dict:
    out: dict = {}
    for ka, va in a.items():
        for kb, vb in b.items():
            k = tuple(x + y for x, y in zip(ka, kb))
            out[k] = out.get(k, 0.0) + va * vb
    return {k: v for k, v in out.items() if v != 0.0}


def scale(a: dict, c: float) -> dict:
    return {k: c * v for k, v in a.items()}


def linear(row: dict[int, float]) -> dict:
    return add(*[scale(var(j), c) for j, c in row.items()])


def route_a_rows():
    F, G = plant_closed_loop_3d(P)
    # design coordinates: lon chain [0, 1, 2] (+ v_lon 3), lat [4, 5, 6] (+ 7), vertical [8, 9, 10] (+ 11)
    s_to_z = {2: 0, 3: 1, 4: 2, 5: 4, 6: 5, 7: 6, 9: 8, 10: 9, 11: 10}

    def derivative(s_row: int) -> dict:
        row = {s_to_z[i]: F[s_row, i] for i in s_to_z if F[s_row, i] != 0.0}
        for ref, z_ref in ((0, 3), (1, 7), (2, 11)):
            if G[s_row, ref] != 0.0:
                row[z_ref] = G[s_row, ref]
        return linear(row)

    one_w = add(const(1.0), var(9))
    wd, wdd = var(10), derivative(11)

    def numerator(angle: int, rate: int, rate_row: int) -> dict:  # (1 + w)^3 times angle_a''
        th, thd, thdd = var(angle), var(rate), derivative(rate_row)
        return add(mul(thdd, mul(one_w, one_w)), scale(mul(mul(thd, wd), one_w), -2.0),
                   scale(mul(mul(th, wdd), one_w), -1.0), scale(mul(th, mul(wd, wd)), 2.0))

    n_pitch = numerator(1, 2, 4)
    n_roll = numerator(5, 6, 7)
    inverse = np.linalg.inv(mixing_matrix(P))
    cube = mul(one_w, mul(one_w, one_w))
    upper, lower = [], []
    for i in range(4):
        collective = scale(mul(cube, one_w), inverse[i, 0] * P.m * P.g)
        torque = add(scale(n_roll, inverse[i, 1] * P.J_xx), scale(n_pitch, inverse[i, 2] * P.J_yy))
        Ti3 = add(collective, torque)  # (1 + w)^3 T_i
        upper.append(add(Ti3, scale(cube, -P.T_max)))  # <= 0
        lower.append(scale(Ti3, -1.0))  # <= 0
    return polynomial_from_terms(N, upper + lower)


def _moas(Phi, H, h, out):
    start = time.perf_counter()
    result = maximal_admissible_set(Phi, H, h)
    out.put((time.perf_counter() - start, result.t_star, result.polyhedron.H.shape[0]))


def main() -> None:
    budget = float(sys.argv[1]) if len(sys.argv) > 1 else 120.0
    poly = route_a_rows()
    degrees = poly.exponents.sum(axis=1)
    print(f"route (a) thrust rows: 8 polynomials of degree {degrees.max()}, {poly.exponents.shape[0]} monomials")
    A = design_system_3d(P)
    start = time.perf_counter()
    seeds = np.vstack([np.eye(N, dtype=int), poly.exponents[degrees > 0]])
    basis = minimal_basis(A, seeds)
    print(f"minimal lift: {basis.size} coordinates (by degree: "
          f"{np.bincount(basis.degrees, minlength=5)[1:].tolist()}), {time.perf_counter() - start:.2f} s")
    start = time.perf_counter()
    Phi = lifted_dynamics(A, basis)
    print(f"lifted dynamics {Phi.shape}: {time.perf_counter() - start:.2f} s")
    # the thrust rows (p(z) <= 0, p(0) < 0), route (b)'s linear rows and the box rows over route
    # (b)'s O_inf,Z1 (a stand-in for route (a)'s own: the same angles, a looser thrust)
    H_T, h_T = polynomial_constraint_rows(poly.coefficients, poly.exponents, -np.inf, 0.0, basis)
    H1, h1 = linear_constraint_rows_3d(P)
    z1 = maximal_admissible_set(A, H1, h1).polyhedron
    H_box, h_box, _, _ = box_constraint_rows(basis, *z1.coordinate_bounds())
    H1_lifted = np.zeros((H1.shape[0], basis.size))
    for j in range(N):
        H1_lifted[:, basis.index(tuple(int(i == j) for i in range(N)))] = H1[:, j]
    H, h = np.vstack([H_T, H1_lifted, H_box]), np.concatenate([h_T, h1, h_box])
    print(f"rows before the MOAS: {H.shape[0]} (thrust {H_T.shape[0]}), all h > 0: {bool(np.all(h > 0))}")
    out: mp.Queue = mp.Queue()
    proc = mp.Process(target=_moas, args=(Phi, H, h, out))
    proc.start()
    proc.join(budget)
    if proc.is_alive():
        proc.terminate()
        proc.join()
        print(f"MOAS of the lift: not finished in {budget:.0f} s")
    else:
        try:
            seconds, t_star, rows = out.get(timeout=1.0)
            print(f"MOAS of the lift: {seconds:.1f} s, t* {t_star}, {rows} rows")
        except Exception as exc:  # noqa: BLE001 - research script: say what happened
            print(f"MOAS of the lift failed: exit code {proc.exitcode} ({exc})")


if __name__ == "__main__":
    main()
