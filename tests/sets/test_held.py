"""A law sampled and held (refgov.core.sets.held) against brute force: the flow against the
sampled loop integrated hold by hold, and the disturbance's reach against random, bang-bang and
best disturbances (constant and sawtooth bounds), integrated exactly on a fine grid."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

from refgov.base.errors import ConfigError
from refgov.core.sets import held_disturbance, held_flow, sampled_disturbance

# A chain v' = g theta - d v, theta' = q, q' = u(x_j) (the law held), as the design model's axes.
A_CL = np.array([[-0.4, 9.81, 0.0], [0.0, 0.0, 1.0], [-60.0, -900.0, -55.0]])
A_H = np.zeros((3, 3))
A_H[2] = A_CL[2]
A_C = A_CL - A_H
E = np.eye(3)
DBAR = np.array([1.5, 0.0, 4.0])
PERIOD = 0.002


def _simulate(x0: np.ndarray, tau: float, period: float) -> np.ndarray:
    """The sampled loop itself: solve_ivp over each hold with the law's input frozen."""
    x, t = np.array(x0, dtype=float), 0.0
    while t < tau - 1e-15:
        end = min(tau, t + period)
        frozen = A_H @ x
        x = solve_ivp(lambda _s, y: A_C @ y + frozen, (t, end), x, rtol=1e-12, atol=1e-14).y[:, -1]
        t = end
    return x


@pytest.mark.parametrize("tau", [0.01, 0.0073, 0.0])
def test_held_flow_is_the_sampled_loop(tau: float) -> None:
    rng = np.random.default_rng(3)
    M = held_flow(A_C, A_H, PERIOD, tau)
    for _ in range(5):
        x0 = rng.standard_normal(3)
        np.testing.assert_allclose(M @ x0, _simulate(x0, tau, PERIOD), rtol=1e-8, atol=1e-10)


def test_held_flow_composes_at_samples_and_is_not_the_continuous_loop() -> None:
    whole, part = held_flow(A_C, A_H, PERIOD, 3 * PERIOD), held_flow(A_C, A_H, PERIOD, 0.0013)
    np.testing.assert_allclose(held_flow(A_C, A_H, PERIOD, 3 * PERIOD + 0.0013), part @ whole,
                               rtol=1e-12, atol=1e-13)
    # Continuous in tau across a sample (the hold's end equals the next hold's start).
    np.testing.assert_allclose(held_flow(A_C, A_H, PERIOD, 2 * PERIOD * (1 - 1e-12)),
                               held_flow(A_C, A_H, PERIOD, 2 * PERIOD), rtol=1e-9, atol=1e-10)
    cont = scipy.linalg.expm((A_C + A_H) * 0.01)
    gap = np.max(np.abs(held_flow(A_C, A_H, PERIOD, 0.01) - cont)) / np.max(np.abs(cont))
    assert gap > 1e-3  # holding the law is not the continuous loop at this rate
    np.testing.assert_allclose(held_flow(A_C, A_H, 1e-6, 0.01), cont, rtol=1e-4, atol=1e-6)


def _held_responses(tau: float, period: float, steps_per_hold: int, values: np.ndarray) -> np.ndarray:
    """End states from 0 under piecewise-constant d (trials, steps, m), each substep exact."""
    n, m = E.shape
    h = period / steps_per_hold
    big = np.zeros((2 * n + m, 2 * n + m))
    big[:n, :n], big[:n, n:2 * n], big[:n, 2 * n:] = A_C, A_H, E
    Phi = scipy.linalg.expm(big * h)
    ends = np.empty((values.shape[0], n))
    steps = values.shape[1]
    for t in range(values.shape[0]):
        x, xj = np.zeros(n), np.zeros(n)
        for k in range(steps):
            if k % steps_per_hold == 0:
                xj = x.copy()
            y = Phi @ np.concatenate([x, xj, values[t, k]])
            x = y[:n]
        ends[t] = x
    return ends


def _kernels(tau: float, period: float, mids: np.ndarray) -> np.ndarray:
    """d x(tau) / d(impulse at s) for each s: the hold's flow to its end, then the held flow."""
    n = A_C.shape[0]
    G = np.zeros((2 * n, 2 * n))
    G[:n, :n], G[:n, n:] = A_C, A_H
    out = []
    for s in mids:
        end = min(tau, (np.floor(s / period) + 1) * period)
        inside = scipy.linalg.expm(G * (end - s))[:n, :n] @ E
        out.append(held_flow(A_C, A_H, period, tau - end) @ inside)
    return np.array(out)  # (steps, n, m)


@pytest.mark.parametrize("sawtooth", [False, True])
def test_the_held_reach_contains_every_disturbance_and_is_tight(sawtooth: bool) -> None:
    tau, per_hold = 0.01, 40
    Z = held_disturbance(A_C, A_H, E, DBAR, PERIOD, tau, sawtooth=sawtooth)
    steps = int(round(tau / PERIOD)) * per_hold
    h = PERIOD / per_hold
    mids = (np.arange(steps) + 0.5) * h
    # The profile at each substep's midpoint (the sawtooth restarts at each hold).
    phi = (np.mod(mids, PERIOD) / PERIOD) if sawtooth else np.ones(steps)
    rng = np.random.default_rng(11 + sawtooth)
    trials = 30
    u = rng.uniform(-1, 1, size=(trials, steps, 3))
    values = np.where(np.arange(trials)[:, None, None] % 2 == 1, np.sign(u), u) * DBAR * phi[None, :, None]
    ends = _held_responses(tau, PERIOD, per_hold, values)
    directions = rng.standard_normal((40, 3))
    support = Z.support(directions)
    assert np.all(directions @ ends.T <= support[:, None] + 1e-12)
    kernels = _kernels(tau, PERIOD, mids)
    best_values = np.sign(np.einsum("ci,kil->ckl", directions, kernels)) * DBAR * phi[None, :, None]
    best = np.einsum("ci,ci->c", directions, _held_responses(tau, PERIOD, per_hold, best_values))
    assert np.all(best <= support + 1e-9)
    ratios = support / best
    assert np.median(ratios) < 1.03 and np.max(ratios) < 1.06, ratios


def test_a_sawtooth_is_used_and_a_full_constant_disturbance_leaves_it() -> None:
    tau, per_hold = 0.01, 40
    saw = held_disturbance(A_C, A_H, E, DBAR, PERIOD, tau, sawtooth=True)
    flat = held_disturbance(A_C, A_H, E, DBAR, PERIOD, tau)
    rng = np.random.default_rng(5)
    directions = rng.standard_normal((40, 3))
    assert np.all(saw.support(directions) <= 0.7 * flat.support(directions))
    steps = int(round(tau / PERIOD)) * per_hold
    mids = (np.arange(steps) + 0.5) * PERIOD / per_hold
    kernels = _kernels(tau, PERIOD, mids)
    best = np.sign(np.einsum("ci,kil->ckl", directions, kernels)) * DBAR
    ends = np.einsum("ci,ci->c", directions, _held_responses(tau, PERIOD, per_hold, best))
    assert np.all(ends > saw.support(directions))


def test_without_a_held_part_it_is_the_sampled_disturbance() -> None:
    A = A_C + A_H
    Z = held_disturbance(A, np.zeros((3, 3)), E, DBAR, PERIOD, 0.01)
    ref = sampled_disturbance(A, E, DBAR, 0.01)
    directions = np.random.default_rng(2).standard_normal((30, 3))
    np.testing.assert_allclose(Z.support(directions), ref.support(directions), rtol=0.02)
    assert held_disturbance(A_C, A_H, E, DBAR, PERIOD, 0.0).n_generators == 0


@pytest.mark.parametrize("call, match", [
    (lambda: held_flow(A_C, np.zeros((2, 2)), PERIOD, 0.01), "A_h"),
    (lambda: held_flow(A_C, A_H, 0.0, 0.01), "period"),
    (lambda: held_flow(A_C, A_H, PERIOD, -1.0), "tau"),
    (lambda: held_flow(A_C * np.nan, A_H, PERIOD, 0.01), "finite"),
    (lambda: held_disturbance(A_C, A_H, np.eye(2), 1.0, PERIOD, 0.01), "rows"),
    (lambda: held_disturbance(A_C, A_H, E, DBAR, PERIOD, 0.01, pieces=0), "pieces"),
    (lambda: held_disturbance(A_C, A_H, E, -DBAR, PERIOD, 0.01), ">= 0"),
])
def test_bad_input_is_a_config_error(call, match: str) -> None:  # noqa: ANN001
    with pytest.raises(ConfigError, match=match):
        call()
