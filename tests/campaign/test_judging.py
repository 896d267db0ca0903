"""The compiled judging between samples (refgov.flight._compiled_judging) gives NumPy's numbers.

The reference is :func:`refgov.quadrotor.thrust.envelope_excess` on the dense output of
:meth:`SimulationResult.intersample` (what ``metrics`` judges without the compiled path); the
compiled maximum sums in another order, so the two agree to round-off, held to
:data:`EXCESS_RTOL` / :data:`EXCESS_ATOL`.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("numba")

from refgov.flight import metrics  # noqa: E402
from refgov.flight import _compiled_judging as _judging  # noqa: E402
from refgov.flight import compiled as fast  # noqa: E402
from refgov.jobs.campaign import CampaignSpec  # noqa: E402
from refgov.jobs.campaign import flight as campaign_flight  # noqa: E402
from refgov.base.errors import ConfigError  # noqa: E402
from refgov.core.lifting import evaluate_polynomial  # noqa: E402
from refgov.flight.plants.design import DesignPlant  # noqa: E402
from refgov.quadrotor.governor import EnvelopeGovernor  # noqa: E402
from refgov.quadrotor.parameters import QuadrotorParameters  # noqa: E402
from refgov.quadrotor.thrust import envelope_excess  # noqa: E402
from refgov.jobs.runs import scenario_wind  # noqa: E402
from refgov.quadrotor.scenarios import get_scenario  # noqa: E402
from refgov.flight.simulation import simulate  # noqa: E402
from refgov.flight.wind import WindSpec, make_wind  # noqa: E402

P = QuadrotorParameters()
#: Bound on the compiled maximum against NumPy's (measured: 2e-16 at most).
EXCESS_RTOL = 1e-12
EXCESS_ATOL = 1e-12
POINTS = metrics.INTERSAMPLE_POINTS
WINDS = [None, "constant:1.5,-0.5", "sine:1.0,3.0", "steps:1.0", "dryden:0.8"]


def _numpy_excess(result, points: int = POINTS) -> float:  # noqa: ANN001
    """The reference: NumPy's envelope excess over the dense output, its maximum."""
    _, states = result.intersample(points)
    thrusts = result.intersample_thrusts(points)
    return float(np.max(envelope_excess(result.params, thrusts, states[..., 3], states[..., 6])))


def _assert_same_excess(fused: float, reference: float) -> None:
    assert fused == pytest.approx(reference, rel=EXCESS_RTOL, abs=EXCESS_ATOL)


def _fly(fly, scenario: str, duration: float, governor, wind: str | None):  # noqa: ANN001, ANN202
    sc = get_scenario(scenario)
    if governor is not None:
        governor.governor.reset_cache()
    return fly(P, sc.trajectory(), sc.initial_state(P), duration, governor,
               wind=scenario_wind(wind, 3, duration, P))


def _judged_by_the_fused_path(result) -> float:  # noqa: ANN001
    """``flight_metrics``' inter-sample excess, checking that it came from the record's own."""
    fused, calls = result.record.intersample_excess, []
    assert fused is not None

    def spy(frac: np.ndarray) -> float:
        calls.append(frac)
        return fused(frac)

    result.record.intersample_excess = spy
    try:
        value = metrics.flight_metrics(result)["max_intersample_excess"]
    finally:
        result.record.intersample_excess = fused
    assert len(calls) == 1
    np.testing.assert_array_equal(calls[0], np.arange(1, POINTS + 1) / (POINTS + 1))
    return value


@pytest.mark.parametrize("governed", [False, True])
@pytest.mark.parametrize("wind", WINDS)
def test_design_flight_judged_compiled_is_judged_by_numpy(default_design, governed: bool,  # noqa: ANN001
                                                          wind: str | None) -> None:
    """paper-c, 20 s: ungoverned it leaves the envelope (positive excess); governed in still air it
    touches the boundary at the samples and leaves it only between them."""
    result = _fly(fast.fly_design, "paper-c", 20.0, EnvelopeGovernor(default_design) if governed else None,
                  wind)
    reference = _numpy_excess(result)
    fused = _judged_by_the_fused_path(result)
    _assert_same_excess(fused, reference)
    at_samples = float(np.max(envelope_excess(P, result.thrusts, result.s[:, 3], result.s[:, 6])))
    if not governed:
        assert reference > 0.5  # well outside the envelope
    elif wind is None:
        assert at_samples < 1e-12 < 1e-5 < reference  # the maximum lies strictly between samples


def test_simulate_and_the_plant_keep_the_numpy_judging() -> None:
    """The readable path stays the reference: only the compiled flights bring their own."""
    sc = get_scenario("paper-c")
    plant = DesignPlant(P)
    result = simulate(P, sc.trajectory(), sc.initial_state(P), 1.0, None, plant=plant)
    assert result.record.intersample_excess is None
    compiled = fast.fly_design(P, sc.trajectory(), sc.initial_state(P), 1.0)
    assert compiled.record.intersample_excess is not None
    assert metrics.flight_metrics(result)["max_intersample_excess"] == pytest.approx(
        metrics.flight_metrics(compiled)["max_intersample_excess"], rel=EXCESS_RTOL, abs=EXCESS_ATOL)


#: Another vehicle: the 'x' layout, every aerodynamic coefficient nonzero (a13, a23 put the
#: quadratic monomials into the torques), heavier, other drag.
OTHER = P.replace(layout="x", m=0.9, d_x=0.4, d_y=0.7,
                  A_aero=((0.01, -0.02, 0.03), (0.02, 0.01, -0.01), (0.005, 0.01, 0.02)),
                  B_aero=((0.003, 0.001, 0.0), (-0.001, 0.002, 0.0), (0.0, 0.0, 0.001)))


#: A tilt limit below the box's corners: the tilt part of the excess is judged too.
TILTED = P.replace(tilt_max_deg=22.0)


@pytest.mark.parametrize("params", [P, OTHER, TILTED], ids=["default", "x-aero", "tilt"])
@pytest.mark.parametrize("windy", [False, True])
@pytest.mark.parametrize(("samples", "points"), [(1, 1), (50, 3), (128, 10), (300, 7), (256, 17)])
def test_fused_excess_on_any_states_vehicle_and_grid(params: QuadrotorParameters, windy: bool,
                                                     samples: int, points: int) -> None:
    """Random states and references (not a flight), any number of samples (shorter than a block,
    whole blocks, a short last block) and points per interval: the design plant's own dense
    output judged by NumPy."""
    rng = np.random.default_rng(samples * 31 + points)
    scale = np.array([1.0, 1.0, 1.5, 0.3, 1.0, 1.5, 0.3, 1.0])
    S = rng.normal(0.0, 1.0, (samples, 8)) * scale
    V = rng.normal(0.0, 1.5, (samples, 2))
    wind = make_wind(WindSpec.parse("dryden:1.0"), seed=5, duration=samples * params.Ts,
                     sample_time=params.Ts) if windy else None
    plant = DesignPlant(params, wind=wind)
    record = plant.record(S, V)
    frac = metrics.intersample_fractions(points)
    states, thrusts = record.intersample(frac)
    reference = float(np.max(envelope_excess(params, thrusts, states[..., 3], states[..., 6])))
    fused = fast._design_intersample_excess(plant, S, V, record.wind)(frac)
    _assert_same_excess(fused, reference)
    if windy:  # the wind's term is in both: without it the maximum is another number
        still = fast._design_intersample_excess(plant, S, V, np.zeros_like(record.wind))(frac)
        assert still != pytest.approx(reference, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("params", [P, TILTED], ids=["default", "tilt"])
@pytest.mark.parametrize("wind", [None, "dryden:0.8"])
@pytest.mark.parametrize(("scenario", "duration"), [("paper-c", 0.01), ("paper-c", 1.28), ("square", 2.55)])
def test_the_design_loop_judges_as_it_flies(default_design, params: QuadrotorParameters,  # noqa: ANN001
                                            wind: str | None, scenario: str, duration: float) -> None:
    """The loop judges each block of intervals as it flies it: the same number, bit for bit, as
    one pass over the finished flight; other fractions still judge the flight afterwards. One
    sample, whole blocks (128 intervals), and a short last block holding the worst interval
    (the ungoverned square with a tilt limit: its interval 254 of 255)."""
    governor = EnvelopeGovernor(default_design) if params is P else None
    sc = get_scenario(scenario)
    result = fast.fly_design(params, sc.trajectory(), sc.initial_state(params), duration, governor,
                             wind=scenario_wind(wind, 3, duration, params))
    frac = metrics.intersample_fractions(POINTS)
    plant = DesignPlant(params, wind=scenario_wind(wind, 3, duration, params))
    one_pass = fast._design_intersample_excess(plant, result.s, result.v, result.record.wind)(frac)
    in_loop = result.record.intersample_excess(frac)
    assert math.isfinite(in_loop) and in_loop == one_pass  # the same bits
    other = metrics.intersample_fractions(3)
    states, thrusts = result.record.intersample(other)
    _assert_same_excess(result.record.intersample_excess(other),
                        float(np.max(envelope_excess(params, thrusts, states[..., 3], states[..., 6]))))


def test_a_nan_state_makes_the_fused_maximum_nan_as_numpy() -> None:
    rng = np.random.default_rng(8)
    S, V = rng.normal(0.0, 0.2, (200, 8)), rng.normal(0.0, 0.5, (200, 2))
    S[150, 4] = np.nan
    plant = DesignPlant(P)
    frac = metrics.intersample_fractions(POINTS)
    states, thrusts = plant.record(S, V).intersample(frac)
    assert math.isnan(float(np.max(envelope_excess(P, thrusts, states[..., 3], states[..., 6]))))
    assert math.isnan(fast._design_intersample_excess(plant, S, V, None)(frac))


def test_kernel_evaluates_any_polynomial_and_linear_map() -> None:
    """The kernel alone, on arrays no vehicle gives: powers 2 and 3, a constant, a product of
    three, outputs beyond the design state, a wind term on two of them, a dense M^-1."""
    rng = np.random.default_rng(11)
    N, n_sub, n_u, n_out = 140, 4, 4, 10
    L = rng.normal(0.0, 0.4, (8 + n_u, n_out, n_sub))
    S, U = rng.normal(0.0, 1.0, (N, 8)), rng.normal(0.0, 1.0, (N, n_u))
    exponents = np.array([[0] * 8, [2, 0, 0, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0, 3, 0, 0],
                          [1, 0, 1, 0, 0, 0, 0, 1], [0, 0, 0, 1, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0, 1, 0]])
    C = rng.normal(0.0, 1.0, (4, exponents.shape[0]))
    C[2, 3] = 0.0  # a zero coefficient is skipped
    Minv = rng.normal(0.0, 1.0, (4, 4))
    wind_out, wind_q = np.array([1, 9]), rng.normal(0.0, 1.0, (2, N))
    o_theta, o_phi = 1, 8

    Y = np.einsum("bon,kb->kno", L, np.hstack([S, U]))  # (N, n_sub, n_out)
    wrench = evaluate_polynomial(C, exponents, Y[..., :8])
    wrench[..., 0] += np.einsum("wk,knw->kn", wind_q, Y[..., wind_out])
    tilt = np.arccos(np.clip(np.cos(Y[..., o_theta]) * np.cos(Y[..., o_phi]), -1.0, 1.0))
    nonzero = exponents != 0
    # no tilt limit, the thrusts decide; then a tilt limit of 0.05 rad and thrusts scaled down
    # by 1e-6 (M^-1 so scaled) and a box of 50 rad, the tilt decides
    for scale, limits in ((1.0, (2.0, 0.4, 0.5, math.inf)), (1e-6, (2.0, 50.0, 50.0, 0.05))):
        T = wrench @ (scale * Minv).T
        parts = [np.max(-T, axis=-1), np.max(T - limits[0], axis=-1),
                 np.abs(Y[..., o_theta]) - limits[1], np.abs(Y[..., o_phi]) - limits[2]]
        box = float(np.max(parts))
        reference = max(box, float(np.max(tilt - limits[3])))
        fused = _judging.design_intersample_excess(
            L, S, U, C, np.concatenate([[0], np.cumsum(nonzero.sum(axis=1))]).astype(np.int64),
            np.nonzero(nonzero)[1].astype(np.int64), exponents[nonzero].astype(np.int64), scale * Minv,
            wind_out, wind_q, o_theta, o_phi, *limits)
        _assert_same_excess(fused, reference)
        assert (reference > box + 1e-3) == (limits[3] < math.inf)


@pytest.mark.parametrize(("governed", "wind"), [(False, None), (True, None), (True, "dryden:0.8")])
def test_nonlinear_flight_judged_compiled_is_judged_by_numpy(default_design, governed: bool,  # noqa: ANN001
                                                             wind: str | None) -> None:
    """The compiled rigid-body flight keeps its dense output; the compiled maximum over it is
    NumPy's (the same arithmetic: bit for bit here, held to the same bound)."""
    result = _fly(fast.fly_nonlinear, "paper-c", 4.0, EnvelopeGovernor(default_design) if governed else None,
                  wind)
    reference = _numpy_excess(result)
    _assert_same_excess(_judged_by_the_fused_path(result), reference)
    if not governed:
        assert reference > 0.5
    with pytest.raises(ConfigError, match="dense output at 10 points"):
        result.record.intersample_excess(metrics.intersample_fractions(5))  # as intersample(5)


def test_flight_rows_are_the_same_with_and_without_the_compiled_judging(
        default_design, monkeypatch: pytest.MonkeyPatch) -> None:  # noqa: ANN001
    """Whole campaign rows, both plants, governed and not, in every kind of wind: every column
    but the times is the same; the inter-sample excess to the bound above."""
    spec = CampaignSpec.from_mapping({
        "count": 5, "seed": 3, "duration_s": 4.0, "plants": ["design", "nonlinear"],
        "designs": ["nominal", "none"], "implementation": "compiled",
        "wind": {"kinds": ["none", "constant", "sine", "steps", "dryden"]},
    })
    flights = spec.flights()
    fly, fused_flights = campaign_flight.fly, []

    def fly_fused(flight, design):  # noqa: ANN001, ANN202
        result, policy = fly(flight, design)
        fused_flights.append(result.record.intersample_excess is not None)
        return result, policy

    def fly_numpy(flight, design):  # noqa: ANN001, ANN202
        result, policy = fly(flight, design)
        result.record.intersample_excess = None
        return result, policy

    monkeypatch.setattr(campaign_flight, "fly", fly_fused)
    fused_rows = [campaign_flight.flight_row(f, default_design) for f in flights]
    monkeypatch.setattr(campaign_flight, "fly", fly_numpy)
    numpy_rows = [campaign_flight.flight_row(f, default_design) for f in flights]

    assert len(fused_flights) == len(flights) == 20 and all(fused_flights)
    assert all(row["error"] == "" and row["refused"] == 0.0 for row in fused_rows)
    assert {row["plant"] for row in fused_rows} == {"design", "nonlinear"}
    assert {row["governor"] for row in fused_rows} == {"rg-exact", "none"}
    assert max(row["max_intersample_excess"] for row in fused_rows) > 0.1  # some leave the envelope
    for fused_row, numpy_row in zip(fused_rows, numpy_rows):
        assert fused_row.keys() == numpy_row.keys()
        for key, value in numpy_row.items():
            if key in ("task_seconds", "wall_seconds"):
                continue
            if key in ("max_intersample_excess", "max_intersample_violation"):
                assert fused_row[key] == pytest.approx(value, rel=EXCESS_RTOL, abs=EXCESS_ATOL), key
            elif isinstance(value, float) and math.isnan(value):
                assert math.isnan(fused_row[key]), key
            else:
                assert fused_row[key] == value, key
