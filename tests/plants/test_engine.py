"""The plant hook of the engine: protocol, factory, the design plant's fast path, the summary."""

from __future__ import annotations

import numpy as np
import pytest

from refgov.base.constants import VIOLATION_TOL
from refgov.base.errors import ConfigError, RefgovError
from refgov.flight.plants import PLANTS, DesignPlant, NonlinearPlant, Plant, make_plant
from refgov.quadrotor.thrust import envelope_violation, rotor_thrusts
from refgov.quadrotor.scenarios import get_scenario
from refgov.flight.simulation import simulate

from plants_helpers import PARAMS


class _Delegating:
    """The design plant behind the protocol only: no ``validated_output``, so the engine checks
    every state it returns, as it does for any plant."""

    name = "design-via-protocol"

    def __init__(self) -> None:
        self._inner = DesignPlant(PARAMS)

    def reset(self, s0: np.ndarray) -> np.ndarray:
        return self._inner.reset(s0)

    def advance(self, v: np.ndarray, Ts: float) -> np.ndarray:
        return self._inner.advance(v, Ts)

    def record(self, S: np.ndarray, V: np.ndarray):  # noqa: ANN201
        return self._inner.record(S, V)


def _paper_b(**kw):  # noqa: ANN202
    sc = get_scenario("paper-b")
    return simulate(PARAMS, sc.trajectory(), sc.initial_state(PARAMS), 2.0, scenario="paper-b", **kw)


def test_make_plant_names_and_errors() -> None:
    assert PLANTS == ("design", "nonlinear", "rotorpy", "crazyflow")
    assert isinstance(make_plant("design", PARAMS), DesignPlant)
    assert isinstance(make_plant("nonlinear", PARAMS, inner_rate_hz=1000), NonlinearPlant)
    for plant in (make_plant("design", PARAMS), make_plant("nonlinear", PARAMS), _Delegating()):
        assert isinstance(plant, Plant)
    with pytest.raises(ConfigError, match="'plant' must be one of design, nonlinear, rotorpy, crazyflow"):
        make_plant("gazebo", PARAMS)
    with pytest.raises(ConfigError, match="no options"):
        make_plant("design", PARAMS, inner_rate_hz=1000)
    with pytest.raises(ConfigError, match="Bad option"):
        make_plant("nonlinear", PARAMS, no_such_option=1)
    with pytest.raises(ConfigError, match="inner_rate_hz"):
        make_plant("nonlinear", PARAMS, inner_rate_hz=250)  # 2.5 inner samples per 10 ms
    with pytest.raises(ConfigError, match="thrust_law"):
        make_plant("nonlinear", PARAMS, thrust_law="magic")
    with pytest.raises(ConfigError, match="rate_feedback"):
        make_plant("nonlinear", PARAMS, rate_feedback="optical")


def test_the_design_plant_is_the_default_and_any_plant_goes_through_the_protocol() -> None:
    default = _paper_b()
    same = _paper_b(plant=make_plant("design", PARAMS))
    generic = _paper_b(plant=_Delegating())
    assert default.plant == same.plant == "design" and generic.plant == "design-via-protocol"
    # One loop for every plant: the same states and thrusts, bit for bit.
    for r in (same, generic):
        np.testing.assert_array_equal(r.s, default.s)
        np.testing.assert_array_equal(r.thrusts, default.thrusts)
        np.testing.assert_array_equal(r.intersample(4)[1], default.intersample(4)[1])
    assert default.applied_thrusts is None and default.native_states is None
    # The design plant's record: Eq. (34) at the samples and at the exact inter-sample states.
    np.testing.assert_allclose(default.thrusts, rotor_thrusts(PARAMS, default.s, default.v), rtol=0, atol=0)
    Phi, Gam = DesignPlant(PARAMS).transition(PARAMS.Ts / 5)
    np.testing.assert_allclose(default.intersample(4)[1][:, 0], default.s @ Phi.T + default.v @ Gam.T,
                               rtol=0, atol=1e-12)
    assert generic.summary_metrics()["max_intersample_violation"] == default.summary_metrics()[
        "max_intersample_violation"
    ]


def test_summary_has_plant_and_the_intersample_excursion() -> None:
    r = _paper_b()
    m = r.summary_metrics()
    assert m["plant"] == "design"
    inter = r.intersample_violation(10)
    assert m["max_intersample_violation"] == pytest.approx(float(inter.max()), rel=0, abs=0)
    # Ungoverned paper-b leaves the envelope between samples too (negative thrust at start-up).
    assert m["max_intersample_violation"] > 0.1
    # The inter-sample thrusts are Eq. (34) at the exact inter-sample states.
    _, s = r.intersample(10)
    np.testing.assert_allclose(
        inter, envelope_violation(PARAMS, rotor_thrusts(PARAMS, s, r.v[:, None, :]), s[..., 3], s[..., 6]),
        rtol=0, atol=1e-15,
    )


def test_bad_plants_raise_clear_errors() -> None:
    class Broken:
        name = "broken"

        def reset(self, s0):  # noqa: ANN001, ANN202
            return s0

        def advance(self, v, Ts):  # noqa: ANN001, ANN202
            return np.full(8, np.nan)

    with pytest.raises(RefgovError, match="'broken' plant returned"):
        _paper_b(plant=Broken())
    with pytest.raises(ConfigError, match="reset"):
        _paper_b(plant=object())


def test_a_plant_without_a_flight_record_logs_the_model_thrusts() -> None:
    class Bare:
        name = "bare"

        def __init__(self) -> None:
            self._p = DesignPlant(PARAMS)

        def reset(self, s0):  # noqa: ANN001, ANN202
            return self._p.reset(s0)

        def advance(self, v, Ts):  # noqa: ANN001, ANN202
            return self._p.advance(v, Ts)

    r = _paper_b(plant=Bare())
    np.testing.assert_allclose(r.thrusts, rotor_thrusts(PARAMS, r.s, r.v), rtol=0, atol=0)
    assert r.summary_metrics()["max_intersample_violation"] is None
    assert r.summary_metrics()["violations"] == int(np.count_nonzero(r.constraint_violation() > VIOLATION_TOL))
