"""The campaign's faster paths give the numbers of the plain ones, bit for bit.

- ``flight_metrics`` reduces each of a flight's sample arrays once (``metrics._envelope_maxima``)
  instead of forming the per-sample envelope excess: against the per-sample reductions written
  out here (what ``flight_metrics`` computed before), on any thrusts and angles, inside and
  outside the envelope, with and without a tilt limit, with a NaN.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from refgov.base.constants import VIOLATION_TOL
from refgov.flight import metrics
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import envelope_excess, tilt_angle

P = QuadrotorParameters()
TILTED = P.replace(tilt_max_deg=22.0)


def _per_sample(params: QuadrotorParameters, T: np.ndarray, theta: np.ndarray, phi: np.ndarray) -> dict:
    """The reductions over the per-sample excess and its parts."""
    excess = envelope_excess(params, T, theta, phi)
    tilt = tilt_angle(theta, phi)
    return {
        "T_min": float(np.min(T)), "T_max": float(np.max(T)),
        "abs_theta": float(np.max(np.abs(theta))), "abs_phi": float(np.max(np.abs(phi))),
        "tilt": float(np.max(tilt)), "neg_T": float(np.max(-T)),
        "T_over": float(np.max(T - params.T_max)), "T_margin": float(np.min(params.T_max - T)),
        "theta_over": float(np.max(np.abs(theta) - params.theta_max)),
        "phi_over": float(np.max(np.abs(phi) - params.phi_max)),
        "tilt_over": -math.inf if params.tilt_max is None else float(np.max(tilt - params.tilt_max)),
        "excess": float(np.max(excess)),
        "violations": int(np.count_nonzero(np.maximum(excess, 0.0) > VIOLATION_TOL)),
    }


def _same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or (a == b and math.copysign(1.0, a) == math.copysign(1.0, b))


@pytest.mark.parametrize("params", [P, TILTED], ids=["box", "tilt"])
@pytest.mark.parametrize("case", ["inside", "thrust", "angle", "nan"])
@pytest.mark.parametrize("seed", range(4))
def test_flight_maxima_are_the_per_sample_reductions(params: QuadrotorParameters, case: str, seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 200 + 37 * seed
    T = rng.uniform(0.1, 0.9, (n, 4)) * params.T_max
    theta = rng.uniform(-0.6, 0.6, n) * params.theta_max
    phi = rng.uniform(-0.6, 0.6, n) * params.phi_max
    if case == "thrust":  # a few samples beyond each bound, one just inside the tolerance
        T[rng.integers(0, n, 3), 1] = params.T_max * 1.05
        T[rng.integers(0, n, 2), 3] = -0.2
        T[5, 0] = params.T_max + 0.5 * VIOLATION_TOL
    elif case == "angle":
        theta[rng.integers(0, n, 4)] = -1.02 * params.theta_max
        phi[7] = 0.9 * params.phi_max
        theta[7] = 0.9 * params.theta_max  # inside the box, outside a 22 deg tilt
    elif case == "nan":
        (T if seed % 2 else theta)[(n // 2, 2) if seed % 2 else n // 2] = np.nan
    got = metrics._envelope_maxima(params, T, theta, phi)
    want = _per_sample(params, T, theta, phi)
    for key, value in want.items():
        assert _same(float(got[key]), float(value)), (key, got[key], value)
    if case in ("thrust", "angle"):
        assert want["violations"] > 0  # the count path is taken
    if case == "inside":
        assert want["violations"] == 0 and want["excess"] < 0.0


def test_the_last_chunks_shrink_so_the_workers_finish_together() -> None:
    """Default sizes: full chunks while there is work for every worker, then at most
    ceil(remaining / (2 workers)) flights a chunk down to one; every flight once, in order. A
    given chunk size is kept exactly, and so is the old plan without a worker count."""
    from refgov.jobs.campaign import CampaignSpec
    from refgov.jobs.campaign.engine import CHUNK_SIZES, _chunks

    flights = CampaignSpec.from_mapping({"count": 150, "seed": 1, "duration_s": 1.0,
                                         "plants": ["design", "nonlinear"]}).flights()
    chunks = _chunks(flights, None, 2)
    assert sorted(f.id for c in chunks for f in c) == sorted(f.id for f in flights)
    for plant in ("design", "nonlinear"):
        own = [c for c in chunks if c[0].plant == plant]
        assert all(f.plant == plant for c in own for f in c)
        assert [f.id for c in own for f in c] == [f.id for f in flights if f.plant == plant]
        sizes, left = [len(c) for c in own], sum(len(c) for c in own)
        for n in sizes:
            assert n == min(CHUNK_SIZES[plant], max(1, math.ceil(left / 4)))
            left -= n
        assert sizes[0] == CHUNK_SIZES[plant] and sizes[-1] == 1 and sizes == sorted(sizes, reverse=True)
    assert {len(c) for c in _chunks(flights, 5, 2)} == {5}
    fixed = [c for c in _chunks(flights, None) if c[0].plant == "design"]
    assert {len(c) for c in fixed[:-1]} == {CHUNK_SIZES["design"]}


def test_the_rk4_loop_reuses_only_an_equal_derivative() -> None:
    """The compiled rigid-body loop takes a step's k1 from the previous step's end derivative
    (computed for the dense output) only where it is the same function of the same arguments
    (the same piece's thrust, the same wind point): the loop's states are, bit for bit, those
    of RK4 written out here with every k1 evaluated, in a wind, over three samples."""
    pytest.importorskip("numba")
    from refgov.flight import compiled as fast
    from refgov.flight.plants.nonlinear import InnerLoop, engine_to_native, native_to_engine
    from refgov.jobs.runs import scenario_wind
    from refgov.quadrotor.control import reference_feedforward, reference_state_gains
    from refgov.quadrotor.model import MONOMIALS
    from refgov.quadrotor.scenarios import get_scenario
    from refgov.quadrotor.thrust import mixing_matrix

    k = fast.kernels()
    p, Ts, N = P, P.Ts, 3
    sc = get_scenario("paper-c")
    trajectory, s0 = sc.trajectory(), sc.initial_state(P)
    wind = scenario_wind("dryden:0.8", 3, N * Ts, p)
    flown = fast.fly_nonlinear(p, trajectory, s0, N * Ts, None, wind=wind)

    loop = InnerLoop(p)
    n_inner, n_rk = int(round(Ts * fast.NONLINEAR_INNER_RATE_HZ)), 2
    h = Ts / (n_inner * n_rk)
    settings = np.array([1.0 if loop.thrust_law == "eq10" else 0.0, 1.0 if loop.rate_feedback == "euler" else 0.0,
                         loop.z_ref, loop.k_z, loop.k_vz, loop.k_psi, loop.k_r])
    body = np.array([p.m, p.g, p.d_x, p.d_y, p.J_xx, p.J_yy, p.J_zz])
    M = mixing_matrix(p)
    Minv = np.linalg.inv(M)
    C, exponents = np.ascontiguousarray(loop._wrench), np.ascontiguousarray(MONOMIALS, dtype=np.int64)
    A, B = np.ascontiguousarray(p.A), np.ascontiguousarray(p.B)
    W = np.ascontiguousarray(wind.velocity(np.arange(2 * N * n_inner * n_rk + 1) * (0.5 * h)), dtype=float)
    ff = np.ascontiguousarray(reference_feedforward(p, trajectory.flat(np.arange(N) * Ts)) / p.k1)
    Gs = np.ascontiguousarray(reference_state_gains(p) / p.k1)
    X = engine_to_native(s0, loop.z_ref)
    v = Gs @ flown.s[0] + ff[0]
    R, z = np.empty((3, 3)), np.empty(8)

    def f(X: np.ndarray, Wa: np.ndarray, n: int) -> np.ndarray:
        out = np.empty(12)
        k.rigid_body_rhs(X, Wa, W[n, 0], W[n, 1], body, A, B, R, out)
        return out

    for kk in range(N):
        np.testing.assert_array_equal(flown.record.native_states[kk], X)
        if kk > 0:
            k._nominal(Gs, ff[kk], flown.s[kk], v)
        for piece in range(n_inner):
            Wc, Tc, Wa = np.empty(4), np.empty(4), np.empty(4)
            k.inner_wrench(X, v, C, exponents, settings, body, R, z, Wc)
            k._matvec4(Minv, Wc, Tc)
            k._matvec4(M, np.minimum(np.maximum(Tc, 0.0), p.T_max), Wa)
            for step in range(n_rk):
                n = (kk * n_inner + piece) * n_rk + step
                k1 = f(X, Wa, 2 * n)
                k2 = f(X + 0.5 * h * k1, Wa, 2 * n + 1)
                k3 = f(X + 0.5 * h * k2, Wa, 2 * n + 1)
                k4 = f(X + h * k3, Wa, 2 * n + 2)
                X = X + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    np.testing.assert_array_equal(flown.s_end, native_to_engine(X))
