"""crazyflow's rotor law against the design's thrust lag (``model_mismatch = "crazyflow"``): the
residual's bound on sampled states of the law, each term needed, the nominal lag's choice, the
lagged loop's gains, the constant part of the held reach, and a vehicle that is not crazyflow's
refused in one line."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from refgov.base.errors import ConfigError
from refgov.cli import main
from refgov.flight.crazyflie import lagged_gains
from refgov.quadrotor import crazyflow_rotors as cr
from refgov.quadrotor.config import read_config
from refgov.quadrotor.closed_loop import lagged_closed_loop_matrices
from refgov.quadrotor.disturbance import DisturbanceSpec
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.robust_model import DisturbanceBounds, _reach
from refgov.quadrotor.robust_tilt import compute_tilt_design

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
MODEL = cr.CF2X_L250
LO, HI = cr.THRUST_FLOOR * MODEL.hover_thrust, MODEL.thrust_max


def _guarantee() -> QuadrotorParameters:
    return read_config(EXAMPLES / "crazyflie-guarantee.toml").params


def _samples(gap: float, n: int = 40_000, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Commands and speeds (RPM) with thrusts in [LO, HI] and |T(c) - T(w)| <= gap; a fifth of
    them at the thrust range's ends and at the gap's ends (where the bounds are reached)."""
    rng = np.random.default_rng(seed)
    T = rng.uniform(LO, HI, n)
    Tc = np.clip(T + rng.uniform(-gap, gap, n), LO, HI)
    k = n // 5
    T[:k] = rng.choice([LO, HI], k)
    Tc[:k] = np.clip(T[:k] + rng.choice([-gap, gap], k), LO, HI)
    w = np.array([MODEL.speed(x) for x in T])
    c = np.array([MODEL.speed(x) for x in Tc])
    return c, w


def _residual(c: np.ndarray, w: np.ndarray, tau: float) -> np.ndarray:
    """``T' - (T_c - T) / tau`` of crazyflow's law, ``T' = T_w(w) w'`` (chain rule, exact)."""
    k0, k1, k2 = MODEL.rpm2thrust
    return (k1 + 2 * k2 * w) * cr.rotor_rate(MODEL, c, w) - (MODEL.thrust(c) - MODEL.thrust(w)) / tau


@pytest.mark.parametrize("gap", [0.002, 0.02, 0.08])
def test_the_residual_of_crazyflows_law_stays_within_its_bound(gap: float) -> None:
    tau = cr.nominal_tau(MODEL, LO, HI)
    c, w = _samples(gap)
    r = _residual(c, w, tau)
    lo, hi = cr.thrust_rate_residual(MODEL, tau, LO, HI, gap)
    scale = max(hi, -lo)
    assert np.all(r >= lo - 1e-12 * scale) and np.all(r <= hi + 1e-12 * scale)
    # Not vacuous: the samples reach 0.90-0.9997 of the lower end, 0.57-0.97 of the upper one.
    assert r.min() <= 0.85 * lo and r.max() >= 0.5 * hi


def test_each_term_of_the_bound_is_needed() -> None:
    tau = cr.nominal_tau(MODEL, LO, HI)
    gap = 0.08
    c, w = _samples(gap)
    r = _residual(c, w, tau)
    lo, hi = cr.thrust_rate_residual(MODEL, tau, LO, HI, gap)
    assert np.all(r >= lo) and np.all(r <= hi)
    inv = 1 / tau
    (ul, uh), (dl, dh) = cr.lag_rates(MODEL, LO, HI)
    # Without the speed-against-thrust term (-lam k2 (c - w)^2) the lower end is passed.
    assert r.min() < min(0.0, (ul - inv) * gap, -(dh - inv) * gap) - 1e-9
    # With the rates linearised at hover (0.136 s up, 0.106 s down) instead of bounded over the
    # thrust range, both ends are passed.
    a1, _, _, d2 = MODEL.rotor_dyn_coef
    at_hover = 2 * d2 * MODEL.speed(MODEL.hover_thrust)
    assert r.min() < min(0.0, (a1 - inv) * gap, -(at_hover - inv) * gap)
    assert r.max() > max(0.0, (inv - at_hover) * gap, (a1 - inv) * gap)


def test_the_nominal_lag_minimises_the_asymmetry() -> None:
    tau = cr.nominal_tau(MODEL, LO, HI)
    (ul, uh), (dl, dh) = cr.lag_rates(MODEL, LO, HI)
    assert tau == pytest.approx(2 / (min(ul, dl) + max(uh, dh)), rel=1e-15)
    gap = 1e-6  # the quadratic term negligible

    def size(t: float) -> float:
        lo, hi = cr.thrust_rate_residual(MODEL, t, LO, HI, gap)
        return max(-lo, hi)

    assert size(tau) == pytest.approx(gap * (max(uh, dh) - min(ul, dl)) / 2, rel=1e-6)
    assert size(0.97 * tau) > size(tau) and size(1.03 * tau) > size(tau)
    # crazyflow's own time constants: spin-up 1/a1 at every speed, spin-down 1/(2 d2 w).
    assert 1 / ul == pytest.approx(0.13595, rel=1e-4) and 1 / (2 * MODEL.rotor_dyn_coef[3] * MODEL.speed(HI)) == pytest.approx(1 / dh)


def test_the_lagged_gains_place_the_four_poles() -> None:
    params = _guarantee()
    gains = lagged_gains(params.tau_m, params.d_x)
    assert (params.k1, params.k2, params.k3) == (gains["k1"], gains["k2"], gains["k3"])
    sigma = (params.d_x + 1 / params.tau_m) / 4
    for A in lagged_closed_loop_matrices(params, params.tau_m)[::2]:
        np.testing.assert_allclose(np.poly(A), np.poly([-sigma] * 4), rtol=1e-9, atol=1e-9)
    # The example's gains (the paper's poles halved) leave the lagged loop lightly damped.
    base = QuadrotorParameters.from_toml(EXAMPLES / "crazyflie.toml")
    poles = np.linalg.eigvals(lagged_closed_loop_matrices(base, params.tau_m)[0])
    assert max(abs(p.imag) / abs(p) for p in poles) > 0.9


def test_the_held_reach_adds_a_constant_part_to_the_sawtooth() -> None:
    params = _guarantee()
    tau, h = params.tau_m, 0.002
    total = np.array([0.0, 0.0, 3.0, 50.0])
    saw = DisturbanceBounds(total, total, 0.0, 0.0, held_period=h)
    const = DisturbanceBounds(total, total, 0.0, 0.0, held_period=h, steady=(total, total))
    half = DisturbanceBounds(total, total, 0.0, 0.0, held_period=h, steady=(total / 2, total / 2))
    width = [np.abs(_reach(params, b, params.Ts, tau).generators).sum(axis=1) for b in (saw, half, const)]
    moved = [0, 1, 2, 8]  # v_x, t_x, t_x', a_lon: what the rate and lag channels reach
    assert np.all(width[0][moved] < width[1][moved]) and np.all(width[1][moved] < width[2][moved])
    # The sawtooth (0 at each of the loop's samples) reaches about half of a constant bound's.
    assert 1.6 < width[2][8] / width[0][8] < 2.4


def test_a_vehicle_that_is_not_crazyflows_is_refused() -> None:
    spec = DisturbanceSpec(model_mismatch="crazyflow")
    assert (spec.inner_loop, spec.inner_rate_hz) == ("tilt", 500.0)
    with pytest.raises(ConfigError, match=r"^model_mismatch = \"crazyflow\" is for crazyflow's cf2x_L250, and this "
                                          r"vehicle is not it: m = 0\.61 \(crazyflow's 0\.0328\); "):
        compute_tilt_design(QuadrotorParameters(layout="x", tau_m=0.1), spec)
    with pytest.raises(ConfigError, match="needs the vehicle's tau_m"):
        compute_tilt_design(QuadrotorParameters.from_toml(EXAMPLES / "crazyflie.toml"), spec)
    assert cr.crazyflow_vehicle_mismatch(_guarantee()) == []


def test_the_cli_refuses_it_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = tmp_path / "paper.toml"
    config.write_text('layout = "x"\ntau_m = 0.1\n\n[disturbance]\nmodel_mismatch = "crazyflow"\n')
    assert main(["design", "--config", str(config), "--no-cache", "--out", str(tmp_path / "o")]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith("refgov: error: model_mismatch = \"crazyflow\" is for crazyflow's cf2x_L250")
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_the_rates_are_affine_in_the_speeds() -> None:
    """lam = a1 + a2 (c + w): its range over a box of speeds is at the box's ends (exact)."""
    rng = np.random.default_rng(5)
    w = rng.uniform(MODEL.speed(LO), MODEL.speed(HI), (2, 5000))
    c, x = w.max(axis=0), w.min(axis=0)
    a1, a2, d1, d2 = MODEL.rotor_dyn_coef
    down = cr.rotor_rate(MODEL, x, c) / (x - c)  # spinning down from c to x
    (_, _), (dl, dh) = cr.lag_rates(MODEL, LO, HI)
    assert np.all(down >= dl * (1 - 1e-12)) and np.all(down <= dh * (1 + 1e-12))
    assert math.isclose(float(np.max(cr.rotor_rate(MODEL, c, x) / (c - x))), a1 + a2 * 0, rel_tol=1e-12)
