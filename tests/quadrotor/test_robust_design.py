"""The quadrotor's robust design against brute force: invariance under vertex disturbances,
flights under winds within the bound, the bounds between samples, W = 0, shrinking sets, and
bounds too large for any robust set."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from refgov.quadrotor.config import ScenarioOverrides
from refgov.base.errors import ConfigError, DisturbanceTooLargeError
from refgov.quadrotor.closed_loop import design_system
from refgov.quadrotor.design import design_envelope, linear_constraint_rows
from refgov.quadrotor.model import design_state
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.robust import (
    DisturbanceSpec,
    _design_flow,
    _linear_rows,
    _reach,
    _wind_bounds,
    compute_robust_design,
    design_bounds,
    intra_sample_map,
)
from refgov.jobs.runs import run_scenario
from refgov.core.sets import Zonotope, maximal_admissible_set, robust_maximal_admissible_set
from refgov.flight.wind import make_wind

PARAMS = QuadrotorParameters()
WIND2 = DisturbanceSpec(wind_max=(2.0, 2.0))


@pytest.fixture(scope="module")
def wind_design(cache_dir):
    return design_envelope(PARAMS, disturbance=WIND2, cache=cache_dir)


# ---------------------------------------------------------------------------- the spec
@pytest.mark.parametrize(
    ("table", "key"),
    [
        ({"wind_max": [-1.0, 2.0]}, "wind_max"),
        ({"wind_max": [float("nan"), 2.0]}, "wind_max"),
        ({"wind_max": [1.0]}, "wind_max"),
        ({"wind_max": "2,2"}, "wind_max"),
        ({"model_mismatch": "full"}, "model_mismatch"),
        ({"rate_max_deg_s": 0.0}, "rate_max_deg_s"),
        ({"intersample_points": 0}, "intersample_points"),
        ({"intersample_points": 2.5}, "intersample_points"),
        ({"coning_max": -0.1}, "coning_max"),
        ({"gusts": 3}, "gusts"),
    ],
)
def test_bad_disturbance_tables_name_the_key(table, key: str) -> None:
    with pytest.raises(ConfigError, match=key):
        DisturbanceSpec.from_mapping(table)


def test_spec_round_trip_and_fingerprint() -> None:
    spec = DisturbanceSpec(wind_max=(1.5, 0.5), model_mismatch="nonlinear", rate_max_deg_s=90.0,
                           coning_max=0.3)
    assert DisturbanceSpec.from_mapping(spec.to_dict()) == spec
    assert spec.fingerprint() != DisturbanceSpec(wind_max=(1.5, 0.5)).fingerprint()
    assert DisturbanceSpec().is_none and not WIND2.is_none


# ---------------------------------------------------------------------------- the sets
def test_zero_disturbance_gives_the_nominal_linear_set() -> None:
    """``W = 0``: the robust ``O_inf,Z1`` is the nominal MOAS of the same rows (pitch, roll,
    torques, body rates), compared as sets by LP."""
    spec = DisturbanceSpec()
    A = design_system(PARAMS)
    H, h = _linear_rows(PARAMS, spec.rate_max)
    robust = robust_maximal_admissible_set(A, H, h, np.eye(8), Zonotope(np.zeros(8), np.zeros((8, 0))))
    nominal = maximal_admissible_set(A, H, h)
    assert robust.polyhedron.same_set_as(nominal.polyhedron)
    # and the rate rows matter: without them the set is larger
    H1, h1 = linear_constraint_rows(PARAMS)
    assert maximal_admissible_set(A, H1, h1).polyhedron.contains_set(nominal.polyhedron)
    assert not nominal.polyhedron.contains_set(maximal_admissible_set(A, H1, h1).polyhedron)


def test_the_robust_linear_set_shrinks_as_the_wind_grows() -> None:
    A = design_system(PARAMS)
    H, h = _linear_rows(PARAMS, WIND2.rate_max)
    sets = []
    for w in (0.0, 1.0, 2.0, 3.0):
        spec = DisturbanceSpec(wind_max=(w, w))
        W = _reach(PARAMS, _wind_bounds(PARAMS, spec.wind_max), PARAMS.Ts)
        W = W if W is not None else Zonotope(np.zeros(8), np.zeros((8, 0)))
        sets.append(robust_maximal_admissible_set(A, H, h, np.eye(8), W))
    for bigger, smaller in zip(sets[:-1], sets[1:]):
        assert bigger.polyhedron.contains_set(smaller.polyhedron)
        assert not smaller.polyhedron.contains_set(bigger.polyhedron)
        assert smaller.worst_margin < bigger.worst_margin


def test_a_wind_too_large_is_reported_with_the_largest_scale() -> None:
    with pytest.raises(DisturbanceTooLargeError, match=r"wind_max = \[30, 30\]") as info:
        compute_robust_design(PARAMS, DisturbanceSpec(wind_max=(30.0, 30.0)))
    assert 0.0 < info.value.largest_scale < 1.0
    assert "m/s or less would pass" in str(info.value)


def _vertex_points(W: Zonotope, rng: np.random.Generator, count: int) -> np.ndarray:
    signs = rng.choice([-1.0, 1.0], size=(count, W.generators.shape[1]))
    return W.center + signs @ W.generators.T


def _governed_states(design, wind: str, seed: int = 0) -> np.ndarray:
    run = run_scenario("paper-c", PARAMS, design=design, wind=wind, seed=seed, with_ungoverned=False)
    r = run.result
    return design_state(r.s, r.v)


def test_robust_set_is_invariant_under_vertex_disturbances(wind_design) -> None:
    """From states of ``O`` (a governed flight's, most of them on the boundary since the
    governor is active) one step of the design model plus a vertex of the sampled disturbance
    set ``W`` (the exact sampled wind's outer bound) lands in ``O`` again, for every vertex
    drawn; so does a random point of ``W``."""
    rng = np.random.default_rng(5)
    Z = _governed_states(wind_design, "steps:2")
    O = wind_design.Z
    assert np.all(O.contains(Z))
    A = design_system(PARAMS)
    W = _reach(PARAMS, _wind_bounds(PARAMS, WIND2.wind_max), PARAMS.Ts)
    picks = Z[rng.choice(len(Z), 300, replace=False)]
    for z in picks:
        nxt = (A @ z)[None, :] + _vertex_points(W, rng, 20)
        assert np.all(O.contains(nxt))
        inner = W.center + rng.uniform(-1, 1, (20, W.generators.shape[1])) @ W.generators.T
        assert np.all(O.contains((A @ z)[None, :] + inner))


@pytest.mark.parametrize("wind", ["constant:2,-2", "sine:2,3", "steps:2", "dryden:1.0,0.5,-0.5"])
def test_governed_flights_keep_the_envelope_under_winds_within_the_bound(wind_design, wind: str) -> None:
    """paper-c on the design plant under each wind kind (Dryden clipped to the bound): no
    sample outside the envelope, none between samples, no inadmissible step."""
    flown = make_wind(wind, seed=3, duration=20.0, sample_time=PARAMS.Ts, clip=WIND2.wind_max) \
        if wind.startswith("dryden") else wind
    run = run_scenario("paper-c", PARAMS, design=wind_design, wind=flown, seed=3, with_ungoverned=False)
    s = run.summary
    assert s["violations"] == 0 and s["max_intersample_violation"] == 0.0
    assert s["inadmissible_steps"] == 0
    assert s["max_wind_mps"] <= 2.0 + 1e-12 and s["max_wind_mps"] > 0.3


def test_governed_flights_under_vertex_steps_keep_the_envelope(wind_design) -> None:
    for seed in range(3):
        flown = make_wind("steps:2", seed=seed, duration=20.0, sample_time=PARAMS.Ts, vertices=True)
        s = run_scenario("paper-c", PARAMS, design=wind_design, wind=flown, with_ungoverned=False).summary
        assert s["violations"] == 0 and s["inadmissible_steps"] == 0
        assert s["max_wind_mps"] == pytest.approx(2.0, rel=0, abs=1e-12)


def test_the_nominal_design_breaks_under_the_same_wind(default_design) -> None:
    """The check above can fail: the nominal sets leave the envelope under a steady 2 m/s."""
    s = run_scenario("paper-c", PARAMS, design=default_design, wind="constant:2,-2",
                     with_ungoverned=False).summary
    assert s["violations"] > 0


# ---------------------------------------------------------------------------- between samples
def test_derivative_bounds_hold_along_disturbed_trajectories(wind_design) -> None:
    """Integrate the design model from governed states of ``O`` over one period with random
    piecewise-constant channel disturbances at the bounds (signs switching inside the period):
    ``|z|``, ``|z'|`` never exceed the tube's bounds, nor do the finite-difference ``|z''|``
    of the smooth coordinates."""
    rng = np.random.default_rng(9)
    db = design_bounds(PARAMS, WIND2, wind_design.Z1.polyhedron, PARAMS.Ts / 2)
    d = db.derivatives
    F = _design_flow(PARAMS)
    dbar = np.zeros(8)
    dbar[[0, 1, 2]], dbar[[4, 5, 6]] = db.bounds.lon, db.bounds.lat
    Z = _governed_states(wind_design, "steps:2", seed=1)
    n_sub = 200
    h = PARAMS.Ts / n_sub
    worst_v, worst_r, worst_c = np.zeros(8), np.zeros(8), np.zeros(8)
    for z0 in Z[rng.choice(len(Z), 60, replace=False)]:
        switch = rng.integers(0, n_sub, 8)
        sign = rng.choice([-1.0, 1.0], (2, 8))
        z, rates = z0.copy(), []
        for k in range(n_sub):
            dist = dbar * np.where(k < switch, sign[0], sign[1])
            dist[[1, 2, 5, 6]] = 0.0  # the wind enters the velocity channels only
            rate = F @ z + dist
            rates.append(rate)
            worst_v = np.maximum(worst_v, np.abs(z))
            worst_r = np.maximum(worst_r, np.abs(rate))
            z = z + h * rate  # explicit Euler at 50 us: a fine reference
        rates = np.array(rates)
        curv = np.abs(np.diff(rates, axis=0)) / h
        worst_c = np.maximum(worst_c, curv.max(axis=0))
    assert np.all(worst_v <= d.values * (1 + 1e-9))
    assert np.all(worst_r <= d.rates * (1 + 1e-9))
    smooth = [1, 2, 5, 6]
    assert np.all(worst_c[smooth] <= d.curvature[smooth] * (1 + 1e-9))


def test_margins_shrink_with_more_instants() -> None:
    spec2 = DisturbanceSpec(wind_max=(1.0, 1.0), intersample_points=2)
    spec4 = dataclasses.replace(spec2, intersample_points=4)
    A = design_system(PARAMS)
    H, h = _linear_rows(PARAMS, spec2.rate_max)
    R = maximal_admissible_set(A, H, h).polyhedron
    m2 = design_bounds(PARAMS, spec2, R, PARAMS.Ts / 2).derivatives.margins()
    m4 = design_bounds(PARAMS, spec4, R, PARAMS.Ts / 4).derivatives.margins()
    assert m4["angle_rad"] == pytest.approx(m2["angle_rad"] / 4, rel=1e-9)
    assert np.all(m4["thrust_N"] < m2["thrust_N"])


def test_intra_sample_map_is_the_flow() -> None:
    """``M_tau`` composes (``M_a M_b = M_(a+b)``) and ``M_Ts`` is the design system with ``v``
    held (the reference's decay acts at the samples only)."""
    a, b = 0.003, 0.004
    np.testing.assert_allclose(intra_sample_map(PARAMS, a) @ intra_sample_map(PARAMS, b),
                               intra_sample_map(PARAMS, a + b), rtol=1e-10, atol=1e-12)
    A = design_system(PARAMS)
    M = intra_sample_map(PARAMS, PARAMS.Ts)
    keep = [0, 1, 2, 4, 5, 6]
    np.testing.assert_allclose(M[keep], A[keep], rtol=1e-10, atol=1e-12)


# ---------------------------------------------------------------------------- model mismatch
def test_the_mismatch_at_the_full_envelope_is_reported_too_large() -> None:
    """At the paper's 25 deg and 220 deg/s the derived mismatch is too large for a robust set;
    the error says what to change."""
    with pytest.raises(DisturbanceTooLargeError, match="lower theta_max/phi_max"):
        compute_robust_design(PARAMS, DisturbanceSpec(model_mismatch="nonlinear"))


MISMATCH_PARAMS = dataclasses.replace(PARAMS, theta_max=math.radians(15.0), phi_max=math.radians(15.0))
MISMATCH_SPEC = DisturbanceSpec(wind_max=(1.0, 1.0), model_mismatch="nonlinear", rate_max_deg_s=90.0)


@pytest.fixture(scope="module")
def mismatch_design(cache_dir):
    return design_envelope(MISMATCH_PARAMS, disturbance=MISMATCH_SPEC, cache=cache_dir)


SHORT = ScenarioOverrides(duration=10.0)  # the governor is active from the start on these


@pytest.mark.slow
@pytest.mark.parametrize(("scenario", "wind"), [("paper-c", "steps:1"), ("lemniscate", "sine:1,4")])
def test_the_mismatch_design_keeps_the_envelope_on_the_nonlinear_plant(
    mismatch_design, scenario: str, wind: str
) -> None:
    """The rigid body with its continuous inner loop, in wind: no sample and no instant between
    samples outside the 15 deg envelope, no inadmissible step, and the yaw the plant flew stays
    within the bound the design derived for it."""
    run = run_scenario(scenario, MISMATCH_PARAMS, design=mismatch_design, plant="nonlinear",
                       wind=wind, seed=2, with_ungoverned=False, overrides=SHORT)
    assert run.summary["governor_active_fraction"] > 0.3
    s = run.summary
    assert s["violations"] == 0 and s["max_intersample_violation"] == 0.0
    assert s["inadmissible_steps"] == 0
    region = mismatch_design.robust.bounds.sources["mismatch"]["region"]
    native = run.result.record.native_states
    assert np.max(np.abs(native[:, 8])) <= region["psi"]
    assert np.max(np.abs(native[:, 11])) <= region["r"]


@pytest.mark.slow
def test_the_nominal_design_breaks_on_the_nonlinear_plant(cache_dir) -> None:
    nominal = design_envelope(MISMATCH_PARAMS, cache=cache_dir)
    s = run_scenario("paper-c", MISMATCH_PARAMS, design=nominal, plant="nonlinear", wind="steps:1",
                     seed=2, with_ungoverned=False, overrides=SHORT).summary
    assert s["violations"] > 0
