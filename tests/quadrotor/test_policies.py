"""The policies side by side on the quadrotor: make_policy, cg on governed flights, the clamp."""

from __future__ import annotations

import numpy as np
import pytest

from refgov.base.errors import ConfigError
from refgov.base.options import GovernorName, values
from refgov.quadrotor.clamp import ClampPolicy, acceleration_caps, clamp_correction
from refgov.quadrotor.control import reference_feedforward
from refgov.quadrotor.design import REFERENCE_INDEX
from refgov.quadrotor.governor import EnvelopeGovernor
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.flight.policies import GOVERNOR_NAMES, make_policy
from refgov.jobs.runs import run_scenario
from refgov.quadrotor.scenarios import get_scenario
from refgov.flight.simulation import NominalPolicy, simulate
from refgov.quadrotor.trajectories import Circle, FlatOutput

P = QuadrotorParameters()


@pytest.fixture(scope="module")
def paper_c_runs(default_design):  # noqa: ANN001, ANN201 - the rg and cg flights of paper-c
    spec = get_scenario("paper-c")
    trajectory, s0 = spec.trajectory(), spec.initial_state(P)
    flights = {}
    for name in ("rg", "cg"):
        policy = make_policy(name, default_design, P)
        flights[name] = (simulate(P, trajectory, s0, spec.duration, policy), policy)
    return flights


def test_every_name_builds_its_policy(default_design) -> None:  # noqa: ANN001
    assert GOVERNOR_NAMES == values(GovernorName) == ("rg", "cg", "linear-rg", "clamp", "none",
                                                        "erg", "cbf")
    trajectory = Circle(1.8, 2.0)
    labels = {name: make_policy(name, default_design, P, trajectory=trajectory).label
              for name in GOVERNOR_NAMES}
    assert labels == {"rg": "rg-exact", "cg": "cg", "linear-rg": "linear-rg-exact",
                      "clamp": "clamp", "none": "none", "erg": "erg", "cbf": "cbf"}
    assert isinstance(make_policy("none", None, P), NominalPolicy)
    assert make_policy("linear-rg", default_design, P).governor.basis.degree == 1
    with pytest.raises(ConfigError, match="'governor' must be one of"):
        make_policy("mpc", default_design, P)
    with pytest.raises(ConfigError, match="trajectory"):
        make_policy("clamp", default_design, P)
    with pytest.raises(ConfigError, match="needs the set design"):
        make_policy("cg", None, P)
    with pytest.raises(ConfigError, match="another vehicle"):
        make_policy("rg", default_design, P.replace(m=0.7))
    with pytest.raises(ConfigError, match="'eta' is for governor 'erg'"):
        make_policy("rg", default_design, P, eta=0.1)
    with pytest.raises(ConfigError, match="'alpha' is for governor 'cbf'"):
        make_policy("erg", None, P, alpha=1.0)
    assert make_policy("erg", None, P, eta=0.2).eta == 0.2
    assert make_policy("cbf", None, P, alpha=3.0).alpha == 3.0


def test_cg_is_admissible_and_never_farther_than_rg_on_governed_states(paper_c_runs) -> None:  # noqa: ANN001
    """Replayed states of the paper's governed paper-c flight: every cg answer passes the paper's
    membership test and is no farther from v_nom than the paper's answer from the same v_prev."""
    result, rg_policy = paper_c_runs["rg"]
    cg = make_policy("cg", rg_policy.design, P).governor
    rg = rg_policy.governor
    closer = 0
    for k in range(1, result.samples, 4):
        x, v_prev, v_nom = result.s[k, 2:8], result.v[k - 1], result.v_nom[k]
        mine, paper = cg.step(x, v_prev, v_nom), rg.step(x, v_prev, v_nom)
        assert mine.admissible and cg.is_admissible(cg.compose(x, mine.v))
        d_mine, d_paper = np.linalg.norm(mine.v - v_nom), np.linalg.norm(paper.v - v_nom)
        assert d_mine <= d_paper + 1e-12
        closer += int(d_mine < d_paper - 1e-3)
    assert closer > 100  # on this flight the segment is rarely the best direction


def test_cg_flight_is_recursively_feasible_and_tracks_closer(paper_c_runs) -> None:  # noqa: ANN001
    result, policy = paper_c_runs["cg"]
    governor = policy.governor
    beta = P.decay_factor
    for k in range(1, result.samples):
        x = result.s[k, 2:8]
        assert governor.is_admissible(governor.compose(x, beta * result.v[k - 1]))
        assert governor.is_admissible(governor.compose(x, result.v[k]))
    summary = result.summary_metrics()
    assert summary["violations"] == 0 and policy.inadmissible_steps == 0
    assert governor.uncertified_steps == 0 and governor.certification_failures == 0
    rg = paper_c_runs["rg"][0].summary_metrics()
    assert summary["final_mean_radius_m"] > rg["final_mean_radius_m"] + 0.05
    assert summary["rms_tracking_error_last_5s_m"] < rg["rms_tracking_error_last_5s_m"] - 0.05


def _capped_feedforward(flat: FlatOutput) -> np.ndarray:
    """Eqs. (22), (30) of a trajectory whose acceleration is sat(a), through the project's own
    feedforward: what the clamp's correction must equal (times k1)."""
    caps = acceleration_caps(P)
    capped = np.abs(flat.d2) >= caps
    return reference_feedforward(P, FlatOutput(
        flat.pos, flat.d1, np.clip(flat.d2, -caps, caps),
        np.where(capped, 0.0, flat.d3), np.where(capped, 0.0, flat.d4)))


def test_clamp_removes_exactly_the_acceleration_feedforward_beyond_the_cap() -> None:
    t = np.linspace(0.0, 6.0, 601)
    for circle in (Circle(1.8, 2.0), Circle(1.0, 2.5, center=(0.5, -0.3))):
        flat = circle.flat(t)
        correction, ratio = clamp_correction(P, flat.d2, flat.d3, flat.d4)
        expected = (reference_feedforward(P, flat) - _capped_feedforward(flat)) / P.k1
        np.testing.assert_allclose(correction, expected, rtol=1e-12, atol=1e-12)
        assert np.any(ratio < 1.0) and np.all((ratio < 1.0) == np.any(np.abs(flat.d2) >= acceleration_caps(P), axis=1))
    slow = Circle(1.8, 1.0).flat(t)  # 1.8 m/s^2 < g tan(25 deg) = 4.57 m/s^2: nothing capped
    correction, ratio = clamp_correction(P, slow.d2, slow.d3, slow.d4)
    assert np.all(correction == 0.0) and np.all(ratio == 1.0)
    np.testing.assert_allclose(acceleration_caps(P), P.g * np.tan(np.radians(25.0)), rtol=1e-12)


def test_clamp_policy_applies_the_correction_in_flight() -> None:
    spec = get_scenario("paper-c")
    trajectory = spec.trajectory()
    policy = ClampPolicy(P, trajectory)
    result = simulate(P, trajectory, spec.initial_state(P), 4.0, policy)
    flat = trajectory.flat(result.t)
    correction, ratio = clamp_correction(P, flat.d2, flat.d3, flat.d4)
    np.testing.assert_allclose(result.v, result.v_nom - correction, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(result.kappa, ratio)
    assert result.governor == "clamp"


@pytest.mark.slow
def test_clamp_on_the_nonlinear_plant_breaks_the_envelope() -> None:
    run = run_scenario("paper-c", P, plant="nonlinear", governor="clamp", with_ungoverned=False)
    assert run.summary["governor"] == "clamp" and run.summary["violations"] > 1000
    assert run.summary["max_tilt_deg"] > 40.0


def test_run_scenario_names_the_policy_and_its_set(default_design) -> None:  # noqa: ANN001
    run = run_scenario("paper-b", P, design=default_design, governor="linear-rg",
                       with_ungoverned=False)
    assert run.summary["governor"] == "linear-rg-exact" and run.summary["violations"] == 0
    assert run.summary["lifting"] == "none" and run.summary["set_rows"] < default_design.Z.rows
    # linear-rg is more conservative on thrust: its lowest rotor thrust stays above the
    # bilinear terms' interval, which the lifted governor may use
    rg = run_scenario("paper-b", P, design=default_design, with_ungoverned=False)
    assert run.summary["min_rotor_thrust_N"] > rg.summary["min_rotor_thrust_N"] + 0.01
    none = run_scenario("paper-b", P, governor="none")
    assert none.summary["governor"] == "none" and none.summary["rg_step_us_median"] is None


def test_envelope_governor_takes_a_given_governor(default_design) -> None:  # noqa: ANN001
    from refgov.core.governors.command import CommandGovernor

    command = CommandGovernor.from_set(default_design.Z)
    policy = EnvelopeGovernor(default_design, governor=command, label="mine")
    assert policy.governor is command and policy.label == "mine"
    v0 = policy.reset(0.0, np.zeros(8), np.array([0.5, -0.2]))
    np.testing.assert_array_equal(v0, [0.5, -0.2])
    assert REFERENCE_INDEX == (3, 7)
