"""The robust 3-D design under horizontal wind against brute force: the flow and the reach, the
robust invariance of O_inf,Z1 by LP, long random and vertex wind sequences from random and
boundary points, the envelope between samples on the exact continuous flow, the wind on the 3-D
design plant, the cache, the selection by the command line, and winds too large."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

from refgov.base.errors import ConfigError, DisturbanceTooLargeError
from refgov.cli import main
from refgov.core.sets.lp import maximise_each
from refgov.core.systems import zoh_discretise
from refgov.flight.plants.design_3d import DesignPlant3D
from refgov.flight.wind import make_wind
from refgov.jobs.runs import run_scenario
from refgov.quadrotor import robust
from refgov.quadrotor.design_3d import (
    design_system_3d,
    plant_closed_loop_3d,
    rotor_thrusts_3d,
    thrust_band_polynomials,
)
from refgov.quadrotor.design_3d_sets import compute_design_3d, design_3d_cache_key, design_envelope_3d
from refgov.quadrotor.disturbance import DisturbanceSpec
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.robust_3d import (
    SMOOTH_3D,
    design_flow_3d,
    derivative_bounds_3d,
    intra_sample_map_3d,
    linear_rows_3d,
    reach_3d,
    wind_bounds_3d,
)
from refgov.quadrotor.thrust import design_thrust_bounds

#: A small instance: a fast decay and a long sample (t* about 20), one instant a period.
P = dataclasses.replace(QuadrotorParameters(), beta=0.7, Ts=0.03, tilt_max=math.radians(30.0))
P_TOML = "beta = 0.7\nTs = 0.03\ntilt_max_deg = 30.0\n"
SPEC = DisturbanceSpec(wind_max=(1.0, 1.0), intersample_points=1)
HELIX_TOML = P_TOML + ('\n[trajectory]\nkind = "helix"\nradius = 1.8\nrate = 1.0\n'
                       'climb_rate_mps = 1.0\nramp_duration = 1.0\n\n[scenario]\nduration = 4.0\n'
                       '\n[disturbance]\nwind_max = [1.0, 1.0]\nintersample_points = 1\n')


@pytest.fixture(scope="module")
def robust_design(cache_dir: Path):  # noqa: ANN201 - Design3D
    return design_envelope_3d(P, cache=cache_dir, disturbance=SPEC)


@pytest.fixture(scope="module")
def nominal_design(cache_dir: Path):  # noqa: ANN201 - Design3D
    return design_envelope_3d(P, cache=cache_dir)


def _reach() -> object:
    return reach_3d(P, wind_bounds_3d(P, SPEC.wind_max), P.Ts)


def _inside(design, Z: np.ndarray) -> np.ndarray:  # noqa: ANN001
    return design.Z.contains(Z) & design.Z1.contains(Z)


def _points(design, rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001
    """Random points of O (uniform directions, uniform scale up to the boundary) and the
    boundary points on the same rays (bisection to 1e-9 of the ray's length)."""
    D = rng.standard_normal((count, 12))
    D[:, 9] *= 0.3  # w: the set is flat there
    lo, hi = np.zeros(count), np.full(count, 8.0)
    for _ in range(48):
        mid = 0.5 * (lo + hi)
        ok = _inside(design, mid[:, None] * D)
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    boundary = (lo * (1 - 1e-9))[:, None] * D
    return rng.uniform(0.0, 1.0, count)[:, None] * boundary, boundary


# ---------------------------------------------------------------------------- the model
def test_the_flow_is_the_design_model_and_the_reach_is_the_planar_one() -> None:
    F = design_flow_3d(P)
    A = design_system_3d(P).copy()
    for i in (3, 7, 11):  # inside a period the references are held; the decay acts at the samples
        A[i, i] = 1.0
    np.testing.assert_allclose(intra_sample_map_3d(P, P.Ts), A, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(F[:8, :8], robust._design_flow(P))
    W = _reach()
    planar = robust._reach(P, wind_bounds_3d(P, SPEC.wind_max), P.Ts)
    np.testing.assert_array_equal(W.generators[:8], planar.generators)
    assert not np.any(W.generators[8:])  # the vertical channel does not see the wind


def test_the_reach_holds_every_piecewise_constant_wind() -> None:
    """``int e^(F (Ts - s)) E w(s) ds`` for winds at the vertices switching inside the period
    (exact ZOH pieces) lies in the reach: its support in random directions is not exceeded."""
    rng = np.random.default_rng(3)
    F = design_flow_3d(P)
    E = np.zeros((12, 2))
    E[0, 0], E[4, 1] = P.d_x, P.d_y
    W = _reach()
    pieces = 12
    Phi, Gam = zoh_discretise(F, E, P.Ts / pieces)
    directions = rng.standard_normal((40, 12))
    support = W.support(directions)
    for _ in range(60):
        x = np.zeros(12)
        for _k in range(pieces):
            x = Phi @ x + Gam @ (rng.choice([-1.0, 1.0], 2) * np.array(SPEC.wind_max))
        assert np.all(directions @ x <= support + 1e-12)


# ---------------------------------------------------------------------------- the sets
def test_the_robust_linear_set_is_robustly_invariant_by_lp(robust_design, nominal_design) -> None:  # noqa: ANN001
    """``max_(z in R) H_i A z + h_W(H_i) <= h_i`` for every row of ``R`` (one LP each), and
    ``R`` lies inside the raw rows; the nominal ``O_inf,Z1`` is not robustly invariant."""
    H, h = robust_design.Z1.H, robust_design.Z1.h
    A = design_system_3d(P)
    best = np.array([r.value for r in maximise_each(H @ A, H, h)])
    assert np.all(best + _reach().support(H) <= h + 1e-9)
    Hn, hn = linear_rows_3d(P, SPEC.rate_max)
    assert np.all(np.array([r.value for r in maximise_each(Hn, H, h)]) <= hn + 1e-9)
    N, n = nominal_design.Z1.H, nominal_design.Z1.h
    nominal = np.array([r.value for r in maximise_each(N @ A, N, n)])
    assert np.max(nominal + _reach().support(N) - n) > 1e-3


def test_wind_sequences_from_random_and_boundary_points_stay_inside(robust_design) -> None:  # noqa: ANN001
    """300 steps of ``z+ = A z + w`` with ``w`` random points and random corners of the reach,
    from random points of O and from points on its boundary: every state stays in O."""
    rng = np.random.default_rng(11)
    A = design_system_3d(P)
    W = _reach()
    inner, boundary = _points(robust_design, rng, 20)
    assert np.all(_inside(robust_design, inner)) and np.all(_inside(robust_design, boundary))
    H, h = robust_design.Z1.H, robust_design.Z1.h
    G = W.generators
    for kind, Z in (("random", inner), ("vertex", boundary), ("greedy", boundary)):
        for _ in range(300):
            k = G.shape[1]
            if kind == "random":
                u = rng.uniform(-1, 1, (len(Z), k))
            elif kind == "vertex":
                u = rng.choice([-1.0, 1.0], (len(Z), k))
            else:  # the corner that pushes each state's most active row of O_inf,Z1 outward
                active = np.argmax(Z @ A.T @ H.T - h, axis=1)
                u = np.sign(H[active] @ G)
            Z = Z @ A.T + u @ G.T
            assert np.all(_inside(robust_design, Z)), kind


def test_the_nominal_set_is_not_robust(nominal_design) -> None:  # noqa: ANN001
    """The check above can fail: from boundary points of the nominal O, vertex winds leave it."""
    rng = np.random.default_rng(11)
    A = design_system_3d(P)
    W = _reach()
    _, Z = _points(nominal_design, rng, 40)
    left = False
    for _ in range(20):
        Z = Z @ A.T + rng.choice([-1.0, 1.0], (len(Z), W.generators.shape[1])) @ W.generators.T
        left = left or not np.all(_inside(nominal_design, Z))
    assert left


def _fly_periods(design, bounds, seed: int = 5):  # noqa: ANN001, ANN202
    """From 40 boundary points of ``design``'s O, the exact flow of ``z' = F z + E w`` over one
    period, the wind at random vertices switching once inside it (30 exact ZOH pieces): the
    largest excess of the linear rows and of the rotor band, and (with the tube's ``bounds``)
    the largest ``|z|`` as a fraction of its bound and the largest inter-sample rise of a thrust
    or a row as a fraction of its margin, checking ``|z'|``, ``|z''|`` and the margins."""
    rng = np.random.default_rng(seed)
    F = design_flow_3d(P)
    E = np.zeros((12, 2))
    E[0, 0], E[4, 1] = P.d_x, P.d_y
    pieces = 30
    h = P.Ts / pieces
    Phi = expm(F * h)
    Gam = zoh_discretise(F, E, h)[1]
    H, hb = linear_rows_3d(P, SPEC.rate_max)
    T_lo, T_hi = design_thrust_bounds(P)
    _, z = _points(design, rng, 40)
    count = len(z)
    switch = rng.integers(0, pieces, count)
    winds = rng.choice([-1.0, 1.0], (2, count, 2)) * np.array(SPEC.wind_max)
    worst_row, worst_T, used, rates, thrusts, rows = -np.inf, -np.inf, 0.0, [], [], []
    for k in range(pieces + 1):
        T = rotor_thrusts_3d(P, z)
        thrusts.append(T)
        rows.append(z @ H.T)
        worst_row = max(worst_row, float(np.max(z @ H.T - hb)))
        worst_T = max(worst_T, float(np.max(np.concatenate([T - T_hi, T_lo - T]))))
        w = np.where((k < switch)[:, None], winds[0], winds[1])
        rate = z @ F.T + w @ E.T
        rates.append(rate)
        if bounds is not None:
            used = max(used, float(np.max(np.abs(z) / np.maximum(bounds.values, 1e-300))))
            assert np.all(np.abs(rate) <= bounds.rates * (1 + 1e-9) + 1e-12)
        z = z @ Phi.T + w @ Gam.T
    if bounds is not None:
        curv = np.abs(np.diff(np.array(rates), axis=0)) / h
        smooth = list(SMOOTH_3D)
        assert np.all(curv[..., smooth] <= bounds.curvature[smooth] * (1 + 1e-6) + 1e-9)
        # the margins themselves: inside the period a thrust or a row exceeds the larger (falls
        # below the smaller) of its two ends by at most its margin
        reached = 0.0
        for values, margin in ((np.array(thrusts), bounds.thrust),
                               (np.array(rows), np.array([bounds.row_margin(c) for c in H]))):
            ends = np.maximum(values[0], values[-1])
            over = np.max(values, axis=0) - ends
            under = np.minimum(values[0], values[-1]) - np.min(values, axis=0)
            assert np.all(over <= margin + 1e-12) and np.all(under <= margin + 1e-12)
            reached = max(reached, float(np.max(np.maximum(over, under) / np.maximum(margin, 1e-300))))
        used = (used, reached)
    return worst_row, worst_T, used


def test_the_envelope_holds_between_samples_on_the_exact_flow(robust_design, nominal_design) -> None:  # noqa: ANN001
    """The linear rows (cones, rates, linear thrust rows) and every rotor thrust hold at every
    point of the exact flow from boundary points of O in vertex winds, and ``|z|``, ``|z'|``,
    ``|z''|`` stay within the tube's bounds; from the nominal O the same flights leave them."""
    bounds = derivative_bounds_3d(P, wind_bounds_3d(P, SPEC.wind_max), robust_design.Z1.polyhedron, P.Ts)
    worst_row, worst_T, (used, reached) = _fly_periods(robust_design, bounds)
    assert worst_row <= 1e-9 and worst_T <= 1e-9 and used <= 1.0 + 1e-9
    # reached in part, not vacuous (the margins are conservative: 0.4 % of one is used here)
    assert used > 0.05 and reached > 1e-3, (used, reached)
    worst_row, worst_T, _ = _fly_periods(nominal_design, None)
    assert max(worst_row, worst_T) > 1e-3


def test_the_band_polynomials_take_a_tightened_band() -> None:
    """The band option changes the bound only: the default band gives the same polynomial."""
    lo, hi = design_thrust_bounds(P)
    a = thrust_band_polynomials(P, "exact")
    b = thrust_band_polynomials(P, "exact", band=(np.full(4, lo), np.full(4, hi)))
    np.testing.assert_array_equal(a.coefficients, b.coefficients)
    c = thrust_band_polynomials(P, "exact", band=(lo + 0.1, hi - 0.1))
    z = np.zeros(12)
    # q <= 0 is the row: a tighter band raises q at hover, ceiling (0) and floor (4) alike
    assert c(z)[0] > a(z)[0] + 1e-6 and c(z)[4] > a(z)[4] + 1e-6


def test_a_wind_too_large_is_typed_with_the_largest_scale() -> None:
    with pytest.raises(DisturbanceTooLargeError, match=r"m/s or less would pass") as info:
        compute_design_3d(P, disturbance=DisturbanceSpec(wind_max=(40.0, 40.0)))
    assert 0.0 < info.value.largest_scale < 1.0


def test_a_mismatch_and_the_exact_floor_are_refused_for_the_robust_3d_design() -> None:
    # RotorPy's mismatch is not covered; the rigid body's ("nonlinear") is the rigid-body 3-D
    # design (tests/quadrotor/test_mismatch_3d.py), which refuses a sampled inner loop.
    with pytest.raises(ConfigError, match="horizontal wind"):
        compute_design_3d(P, disturbance=DisturbanceSpec(wind_max=(1.0, 1.0), model_mismatch="rotorpy"))
    with pytest.raises(ConfigError, match="continuous 3-D inner loop"):
        compute_design_3d(P, disturbance=DisturbanceSpec(model_mismatch="nonlinear", inner_loop="tilt",
                                                         inner_rate_hz=1000.0))
    with pytest.raises(ConfigError, match="linear thrust floor"):
        compute_design_3d(P, disturbance=SPEC, floor="exact")


def test_the_cache_keeps_the_robust_design_apart(robust_design, nominal_design, cache_dir: Path) -> None:  # noqa: ANN001
    again = design_envelope_3d(P, cache=cache_dir, disturbance=SPEC)
    assert again.from_cache and again.Z.digest() == robust_design.Z.digest()
    # The margins but their timing: another test worker may have computed the same entry.
    def untimed(margins: dict) -> dict:
        return {k: v for k, v in margins.items() if k != "seconds"}

    assert again.robust.spec == SPEC
    assert untimed(again.robust.margins) == untimed(robust_design.robust.margins)
    assert again.summary()["disturbance"]["spec"]["wind_max"] == [1.0, 1.0]
    assert design_3d_cache_key(P, "minimal") == design_3d_cache_key(P, "minimal", "linear", None)
    assert design_3d_cache_key(P, "minimal", "linear", SPEC) != design_3d_cache_key(P, "minimal")
    assert nominal_design.robust is None and nominal_design.Z.digest() != robust_design.Z.digest()


# ---------------------------------------------------------------------------- flights
def test_the_3d_design_plant_flies_the_wind_as_drag_on_the_air_relative_velocity() -> None:
    """One step in a constant wind is the exact ZOH of ``s' = F s + G v + E w`` with ``E`` the
    drag on ``v_x``, ``v_y`` only; the thrusts are the model's at the state (no wind term)."""
    wind = make_wind("constant:1.5,-0.5", duration=1.0, sample_time=P.Ts)
    plant = DesignPlant3D(P, wind=wind)
    rng = np.random.default_rng(2)
    s0 = rng.standard_normal(12) * 0.1
    v = np.array([0.3, -0.2, 0.5])
    plant.reset(s0)
    s1 = plant.advance(v, P.Ts).copy()
    F, G = plant_closed_loop_3d(P)
    E = np.zeros((12, 2))
    E[2, 0], E[5, 1] = P.d_x, P.d_y
    Phi, Gam = zoh_discretise(F, np.hstack([G, E]), P.Ts)
    np.testing.assert_allclose(s1, Phi @ s0 + Gam @ np.concatenate([v, [1.5, -0.5]]), rtol=1e-12, atol=1e-14)
    still = DesignPlant3D(P)
    still.reset(s0)
    np.testing.assert_allclose(still.advance(v, P.Ts)[8:], s1[8:], rtol=0, atol=1e-14)  # no vertical effect
    record = plant.record(np.array([s0, s1]), np.array([v, v]))
    assert record.max_wind_mps == pytest.approx(1.5, rel=0, abs=1e-12)


@pytest.mark.parametrize("wind", ["constant:1,-1", "steps:1"])
def test_governed_helices_in_wind_keep_the_envelope(robust_design, nominal_design, wind: str) -> None:  # noqa: ANN001
    """The helix on the 3-D design plant governed by the robust 3-D sets in wind at the bound (a
    constant vertex, steps between the vertices): no violating sample, none between samples, no
    step outside the set; the nominal 3-D sets in the same wind leave the envelope."""
    duration = 20.0
    flown = make_wind(wind, seed=1, duration=duration, sample_time=P.Ts, vertices=True) \
        if wind.startswith("steps") else wind
    s = run_scenario("helix", P, design=robust_design, wind=flown, with_ungoverned=False).summary
    assert s["violations"] == 0 and s["max_intersample_violation"] == 0.0 and s["inadmissible_steps"] == 0
    assert s["design"] == "robust" and s["design_dimension"] == 3
    assert s["max_wind_mps"] == pytest.approx(1.0, rel=0, abs=1e-12)
    nominal = run_scenario("helix", P, design=nominal_design, wind=flown, with_ungoverned=False).summary
    assert nominal["violations"] > 0 and nominal["design"] == "nominal"


def test_simulate_flies_the_robust_3d_design_for_a_disturbance_table(robust_design, tmp_path: Path) -> None:  # noqa: ANN001
    config = tmp_path / "c.toml"
    config.write_text(HELIX_TOML, encoding="utf-8")
    out = tmp_path / "out"
    assert main(["simulate", "custom", "--config", str(config), "--lifting", "minimal",
                 "--wind", "sine:1,3", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["design"] == "robust" and summary["design_dimension"] == 3
    assert summary["design_disturbance"]["wind_max"] == [1.0, 1.0]
    assert summary["set_rows"] == robust_design.Z.H.shape[0] and summary["violations"] == 0
    assert summary["inadmissible_steps"] == 0


def test_simulate_refuses_a_mismatch_on_the_3d_design_in_one_line(tmp_path: Path,
                                                                   capsys: pytest.CaptureFixture[str]) -> None:
    config = tmp_path / "c.toml"
    config.write_text(HELIX_TOML.replace("intersample_points = 1\n",
                                         "intersample_points = 1\nmodel_mismatch = \"rotorpy\"\n"),
                      encoding="utf-8")
    out = tmp_path / "out"
    assert main(["simulate", "custom", "--config", str(config), "--lifting", "minimal", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "horizontal wind on the 3-D design model" in err[0], err
    assert not out.exists()


def test_export_c_writes_the_robust_3d_governor(robust_design, tmp_path: Path) -> None:  # noqa: ANN001
    config = tmp_path / "c.toml"
    config.write_text(HELIX_TOML, encoding="utf-8")
    out = tmp_path / "export"
    assert main(["export", "c", "--config", str(config), "--lifting", "minimal", "--precision",
                 "float64", "--out", str(out)]) == 0
    manifest = json.loads((out / "manifest.json").read_text(encoding="utf-8"))
    assert manifest["dimension"] == 3 and manifest["rows"] == robust_design.Z.H.shape[0]
    assert manifest["set_digest"] == robust_design.Z.digest()
    design = manifest["design"]
    assert design["kind"] == "robust" and design["disturbance"]["wind_max"] == [1.0, 1.0]
